"""Cost of one wrench evaluation (whole part and straddling) and of one simulated rotation stage.

Prints figures; asserts nothing. Run: ``python benchmarks/wrench_and_stage.py``.
"""

from __future__ import annotations

import math
import timeit

import numpy as np

from fieldassembly import Part, Pose, simulate
from fieldassembly.physics.closed_form import curl_beta_for_angle, rotation_angle
from fieldassembly.physics.fields.affine import Curl, Push
from fieldassembly.physics.fields.nonaffine import FunctionField
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.fields.regions import HalfPlane


def per_call(stmt, number: int) -> float:
    return min(timeit.repeat(stmt, number=number, repeat=5)) / number


def main() -> None:
    l_part = Part([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    gear = Part(np.array([[math.cos(a) * (1.0 + 0.3 * (i % 2)), math.sin(a) * (1.0 + 0.3 * (i % 2))]
                          for i, a in enumerate(np.linspace(0, 2 * math.pi, 40, endpoint=False))]))
    field = Curl(1.0, center=(0.0, 0.0))
    confined = field.within(HalfPlane((1.0, 0.0), 0.0))
    generic = FunctionField(lambda x, y, t: (-y, x), order=2)
    print("wrench evaluation (µs per call)")
    for name, part in (("L (6 vertices)", l_part), ("star (40 vertices)", gear)):
        inside = Pose(-6.0, 0.5, 0.3)
        straddle = part.pose_from_centroid((0.1, 0.2), 0.3)
        print(f"  {name:20s} whole part:  {1e6 * per_call(lambda: confined.wrench(part, inside, 0.0), 2000):8.1f}")
        print(f"  {name:20s} straddling:  {1e6 * per_call(lambda: confined.wrench(part, straddle, 0.0), 2000):8.1f}")
        print(f"  {name:20s} quadrature fallback, order 2: "
              f"{1e6 * per_call(lambda: generic.wrench(part, inside, 0.0), 500):8.1f}")
    k = 0.3
    beta = curl_beta_for_angle(math.pi, k)
    duration = math.pi / 2 + (1.0 / k) * math.log(1e10)
    start = l_part.pose_from_centroid((0.0, 0.0), 0.0)
    t = per_call(lambda: simulate(l_part, Curl(beta, profile=FadeOut()), start, damping=k, duration=duration), 5)
    traj = simulate(l_part, Curl(beta, profile=FadeOut()), start, damping=k, duration=duration)
    err = abs(traj.poses[-1, 2] - rotation_angle(beta, k)) / math.pi
    print(f"rotation stage (turn pi, k = {k}, {duration:.1f} time units): {1e3 * t:.1f} ms, "
          f"{len(traj.times)} steps, relative error {err:.1e}")
    push = Push(1.0, 0.0, profile=FadeOut()).within(HalfPlane((1.0, 0.0), 0.0))
    start = l_part.pose_from_centroid((-0.8, 0.0), 0.3)
    t = per_call(lambda: simulate(l_part, push, start, damping=k, duration=40.0), 5)
    traj = simulate(l_part, push, start, damping=k, duration=40.0)
    print(f"push across a region boundary (40 time units): {1e3 * t:.1f} ms, {len(traj.times)} steps, "
          f"{sum(e.kind == 'boundary' for e in traj.events)} boundary restarts")


if __name__ == "__main__":
    main()
