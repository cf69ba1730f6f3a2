"""Cost of the contact engine: µs per step, a typical final-push contact phase, and where the time goes.

Prints figures; asserts nothing. Run: ``python benchmarks/contact_engine.py``.

Geometry: the default example's final push, a 3 x 1 bar (P1) into a ``slot_block`` 4 wide, 3 high with a
slot 1.2 wide and 1.5 deep (P2), damping 0.3.
"""

from __future__ import annotations

import cProfile
import math
import pstats
import time

import numpy as np

from fieldassembly import Pose
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.physics.contact.engine import simulate_contact
from fieldassembly.physics.contact.records import classify_contact
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.fields.affine import Push
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.fields.regions import HalfPlane

BAR = make_shape("rectangle", width=3, height=1)
BLOCK = make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5)
DAMPING = 0.3


def seated_pair() -> np.ndarray:
    """P1 seated in P2's slot (touching its bottom), both at rest: the state where contact persists."""
    p2 = BLOCK.centroid_world(Pose(0, 0, 0))
    return np.array([0.0, 1.5, 0.0, 0.0, 0.0, 0.0, p2[0], p2[1], 0.0, 0.0, 0.0, 0.0])


def per_step(run_once, repeat: int = 5) -> tuple[float, int]:
    best, steps = math.inf, 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        run = run_once()
        best = min(best, time.perf_counter() - t0)
        steps = run.steps
    return 1e6 * best / steps, steps


def main() -> None:
    ended = Push(1.0, 0.0, profile=FadeOut(0.0, 1.0))
    fixed = ContactSettings(step=1e-3)
    print("µs per step, two dynamic bodies (P1 seated in P2), fixed step 1e-3, 2000 steps")
    cost, _ = per_step(lambda: simulate_contact([BAR, BLOCK], ended, seated_pair(), DAMPING, 2.0, 4.0,
                                                settings=fixed))
    run = simulate_contact([BAR, BLOCK], ended, seated_pair(), DAMPING, 2.0, 4.0, settings=fixed)
    points = len(run.contact_table) / run.steps
    print(f"  FadeOut push, profile ended, in contact:          {cost:6.1f}   ({points:.1f} contact points per step)")
    apart = seated_pair()
    apart[0] -= 10.0
    cost, _ = per_step(lambda: simulate_contact([BAR, BLOCK], ended, apart, DAMPING, 2.0, 4.0, settings=fixed))
    print(f"  FadeOut push, profile ended, apart (no contact):  {cost:6.1f}")
    active = Push(1.0, 0.0)
    cost, _ = per_step(lambda: simulate_contact([BAR, BLOCK], active, seated_pair(), DAMPING, 0.0, 2.0,
                                                settings=fixed))
    print(f"  push active, both parts wholly inside:            {cost:6.1f}")
    straddling = Push(1.0, 0.0).within(HalfPlane((1.0, 0.0), 0.5))
    cost, _ = per_step(lambda: simulate_contact([BAR, BLOCK], straddling, seated_pair(), DAMPING, 0.0, 2.0,
                                                settings=fixed))
    print(f"  push active, both parts straddling x = 0.5:       {cost:6.1f}")

    # the final push: P1 starts with its tip in the slot's mouth, a little off-axis and tilted, moving at 0.08,
    # and a FadeOut push sized to carry it just to the slot's bottom, where it arrives at low speed
    state = np.array([-1.62, 1.55, 0.03, 0.08, 0.0, 0.0])
    push = Push(0.75, 0.0, profile=FadeOut(0.0, 1.0))
    settings = ContactSettings(friction=0.3)

    def final_push():
        return simulate_contact([BAR], push, state, DAMPING, 0.0, 40.0, settings=settings,
                                static_parts=[(BLOCK, Pose(0, 0, 0))], settle_speed=1e-5)

    t0 = time.perf_counter()
    run = final_push()
    wall = time.perf_counter() - t0
    state_end = classify_contact(run)
    contact_steps = sum(1 for c in run.contacts if c)
    print("final push (bar into the slot from its mouth, FadeOut push 0.75, mu 0.3, stop when settled)")
    print(f"  {run.steps} steps ({contact_steps} with contact), {wall:.3f} s wall, "
          f"{1e6 * wall / run.steps:.1f} µs/step, stopped '{run.status}' at t = {run.times[-1]:.2f}")
    print(f"  first contact at t = {run.first_contact_time:.3f}, max penetration {run.max_penetration:.2e} "
          f"(slop {run.slop:.2e}), final {state_end.kind}")

    profile_summary("that final push", final_push)
    profile_summary("two dynamic bodies in contact, profile ended",
                    lambda: simulate_contact([BAR, BLOCK], ended, seated_pair(), DAMPING, 2.0, 4.0, settings=fixed))
    profile_summary("two dynamic bodies in contact, straddling push active",
                    lambda: simulate_contact([BAR, BLOCK], straddling, seated_pair(), DAMPING, 0.0, 2.0,
                                             settings=fixed))


def profile_summary(label: str, run_once) -> None:
    """Share of the run's time per part of the engine, from cProfile's cumulative times.

    Profiling slows the Python parts more than the C solver, so the shares lean towards Python.
    """
    profile = cProfile.Profile()
    profile.enable()
    run_once()
    profile.disable()
    cumulative: dict[str, float] = {}
    for (filename, _, name), (_, _, _, cumtime, _) in pstats.Stats(profile).stats.items():
        key = name if "fieldassembly" in filename or "pymunk" in filename else ""
        if "pymunk" in filename and name == "step":
            key = "Space.step"
        cumulative[key] = cumulative.get(key, 0.0) + cumtime
    total = cumulative["_run"]
    record = cumulative.get("ext_cpCollisionPostSolveFunc", 0.0)
    parts = {
        "pymunk Space.step, C solver only": cumulative["Space.step"] - record,
        "contact recording (post_solve callbacks)": record,
        "field wrench evaluation (fields.py)": cumulative.get("wrench_at", 0.0),
        "distance checks (shapely)": cumulative.get("gap", 0.0),
    }
    parts["engine loop: damping, positions, step rule"] = total - sum(parts.values())
    print(f"where the time goes, {label}")
    for name, seconds in parts.items():
        print(f"  {name:45s} {100 * seconds / total:5.1f} %")


if __name__ == "__main__":
    main()
