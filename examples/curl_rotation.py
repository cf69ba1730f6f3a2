"""Rotate a non-convex part with a dynamic curl field and compare with eq. (15).

Run: ``python examples/curl_rotation.py``. Prints the predicted and the simulated angle.
"""

from __future__ import annotations

import math

from fieldassembly import Part, simulate
from fieldassembly.physics.closed_form import curl_beta_for_angle, rotation_angle
from fieldassembly.physics.fields import Curl, FadeOut


def main() -> dict:
    damping = 0.3
    part = Part([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], density=1.0, name="L")
    wanted = math.pi
    beta = curl_beta_for_angle(wanted, damping)          # paper: 1.651163 for k = 0.3
    start = part.pose_from_centroid((0.0, 0.0), 0.25)
    duration = math.pi / 2 + part.density / damping * math.log(1e10)
    traj = simulate(part, Curl(beta, center=(0.0, 0.0), profile=FadeOut()), start,
                    damping=damping, duration=duration)
    predicted = rotation_angle(beta, damping)            # eq. (15)
    simulated = float(traj.poses[-1, 2] - start.theta)
    print(f"part {part.name}: area {part.area:.4f}, I_z {part.inertia:.4f}, damping k = {damping}")
    print(f"curl magnitude beta = {beta:.6f}")
    print(f"predicted turn (eq. 15): {predicted:.10f} rad")
    print(f"simulated turn:          {simulated:.10f} rad")
    print(f"relative error:          {abs(simulated - predicted) / predicted:.2e}")
    return {"beta": beta, "predicted": predicted, "simulated": simulated}


if __name__ == "__main__":
    main()
