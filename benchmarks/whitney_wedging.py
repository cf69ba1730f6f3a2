"""Whitney's wedging condition against the contact engine: the tilt x mu grid, the boundary, the figures.

Prints figures; asserts nothing (issue 11, acceptance 1; the pass/fail check is
``tests/test_contact.py::test_whitney_wedging_region_is_reproduced``). Run::

    python benchmarks/whitney_wedging.py              # every section, 2 workers (~8 min on 2 cores)
    python benchmarks/whitney_wedging.py --quick      # sections 1, 2 and 6 (~1 min)

Geometry (docs/contact.md's prototype): a 3 x 1 peg (d = 1) and a fixed ``slot_block`` 4 wide, 3 high, with a
slot D = 1.1 wide and 2 deep (clearance 0.05 per side), damping k = 0.3, a push of 1 per unit area along
the slot (+x), pymunk's default solver, the engine's automatic step.

Prediction (Whitney 1982, "Quasi-static assembly of compliantly supported rigid parts", section
"Wedging"; exact planar form: two-contact force closure, Nguyen 1988). In two-point contact at tilt t,
the peg's lower side rests on the mouth corner B and its upper tip corner A on the opposite wall, at the
distance ``l = (D - d cos t) / sin t`` from B to the tip face. Wedging is possible iff the segment AB
lies inside both friction cones::

    mu > mu*(t) = max(l / d, |l cos t - d sin t| / D)        (small t: Whitney's l/D < mu, d ~ D)

Protocol ("swing", the test's): Whitney's sequence ends with the peg in one-point contact at B, turning
about B until A strikes the wall. The run starts at the instant of that impact (both contacts overlapped
by half the slop, the peg turning about B at omega = 0.3 rad per time unit) and lasts 0.4 time units.
The impact loads both contacts; a wedge is the squeeze it leaves behind.

Outcomes (the test's ``_wedge_outcome``): ``W`` wedged, at rest in opposing two-point contact with load
at A and B, short of the bottom, under the push; ``s`` slid in, moving inward along the slot faster than
a slop per time unit, or at the bottom; ``j`` anything else. A cell agrees when it is W where a wedge is
predicted and s where not; a ``j`` disagrees either way. Cells with ``|mu / mu* - 1| <= 0.1`` are near the
boundary and not counted (printed in lower case). A peg stuck where no wedge is predicted is jammed by the
push (rigid-body jamming, Whitney's other failure), which this classification counts as a wedge, so as a
disagreement; the normal impulses tell the two apart: a squeeze along AB puts them at A and B in the
ratio D/d = 1.1, a jam does not.

Sections
--------
1. The grid of the test (7 tilts x 7 frictions): predicted vs simulated per cell, agreement, run time.
2. The simulated boundary: per tilt, the critical mu found by bisection against mu*, for ending stuck
   and for ending squeezed along AB.
3. Holding and sliding to the end: the grid of section 1 run for 15 time units (docs/contact.md's duration).
4. An extended grid (tilts 0.06-0.35, mu up to 2) and the sensitivity of the agreement to the swing rate,
   the initial overlap, the push and the step (halved).
5. Other protocols, for contrast: the peg placed at rest in two-point contact (no impact), and a natural
   entry from outside the slot (prediction at the tilt of the first two-point contact).
6. The other figures of acceptance 1: restitution, energy, resting penetration, bit-identical repeats.
"""

from __future__ import annotations

import argparse
import math
import time
from multiprocessing import Pool

import numpy as np

from fieldassembly import Part, Pose
from fieldassembly.geometry.pose import rotation_matrix
from fieldassembly.geometry.shapes import make_shape
from fieldassembly.physics.contact.engine import simulate_contact
from fieldassembly.physics.contact.records import classify_contact
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import state_from_pose
from fieldassembly.physics.fields.affine import Push
from fieldassembly.physics.fields.profiles import FadeOut

PEG_L, PEG_D, SLOT_D, SLOT_DEPTH, BLOCK_H = 3.0, 1.0, 1.1, 2.0, 3.0
DAMPING = 0.3
PEG = make_shape("rectangle", width=PEG_L, height=PEG_D)
BLOCK = make_shape("slot_block", width=4, height=BLOCK_H, slot_width=SLOT_D, slot_depth=SLOT_DEPTH)
STATICS = [(BLOCK, Pose(0, 0, 0))]
B = np.array([0.0, BLOCK_H / 2 - SLOT_D / 2])      # the lower mouth corner
UPPER_WALL_Y = BLOCK_H / 2 + SLOT_D / 2
SLOP = ContactSettings().slop_fraction * PEG.radius  # the engine's collision slop for the peg
TILTS = (0.10, 0.12, 0.16, 0.20, 0.25, 0.30, 0.35)
FRICTIONS = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5)
BAND = 0.1


# ----------------------------------------------------------------------------------------------
# Prediction, protocols, outcome
# ----------------------------------------------------------------------------------------------


def insertion_depth(theta: float) -> float:
    """l: distance along the peg from B to the tip face in two-point contact, ``l sin t + d cos t = D``."""
    return (SLOT_D - PEG_D * math.cos(theta)) / math.sin(theta)


def wedging_friction(theta: float) -> float:
    """mu*(theta) = max(l/d, |l cos t - d sin t| / D): the line AB inside both friction cones (module docstring)."""
    l = insertion_depth(theta)
    return max(l / PEG_D, abs(l * math.cos(theta) - PEG_D * math.sin(theta)) / SLOT_D)


def two_point_pose(theta: float) -> Pose:
    """The peg's frame pose with its lower side on B and its upper tip corner on the upper wall."""
    origin = B - rotation_matrix(theta) @ np.array([PEG_L - insertion_depth(theta), 0.0])
    return Pose(origin[0], origin[1], theta)


def swing_state(theta: float, omega: float = 0.3, overlap: float = 0.5) -> np.ndarray:
    """The instant of impact: two-point pose, both contacts overlapped by ``overlap`` slops, turning about B."""
    pose = two_point_pose(theta)
    n_b = np.array([-math.sin(theta), math.cos(theta)])
    shift = np.linalg.solve(np.array([-n_b, [0.0, 1.0]]), [overlap * SLOP, overlap * SLOP])
    state = state_from_pose(PEG, Pose(pose.x + shift[0], pose.y + shift[1], theta))
    lever = state[:2] - B
    state[3:6] = [-omega * lever[1], omega * lever[0], omega]
    return state


def rest_state(theta: float) -> np.ndarray:
    """At rest in two-point contact, 1e-3 back along -x (the start of test_two_point_contact_of_a_peg_in_a_slot)."""
    pose = two_point_pose(theta)
    return state_from_pose(PEG, Pose(pose.x - 1e-3, pose.y, theta))


def entry_state(theta: float) -> np.ndarray:
    """Outside the slot at rest, tilted, its lower tip corner 0.05 before the mouth and 0.02 above B."""
    u = np.array([math.cos(theta), math.sin(theta)])
    origin = np.array([-0.05, B[1] + 0.02]) - PEG_L * u
    return state_from_pose(PEG, Pose(origin[0], origin[1], theta))


def simulate(state, mu: float, duration: float, gamma: float = 1.0, step_scale: float = 1.0):
    return simulate_contact([PEG], Push(gamma, 0.0), state, DAMPING, 0.0, duration,
                            settings=ContactSettings(friction=mu, step_scale=step_scale), static_parts=STATICS)


def normal_impulses(contacts) -> tuple[float, float]:
    at_a = sum(c.impulse for c in contacts if abs(c.point_world[1] - UPPER_WALL_Y) < 1e-3)
    at_b = sum(c.impulse for c in contacts if np.hypot(*(c.point_world - B)) < 1e-3)
    return at_a, at_b


def tip_x(run) -> float:
    return float(run.final_poses[0].to_world(np.array([[PEG_L, 0.0], [PEG_L, PEG_D]]))[:, 0].max())


def outcome(run, theta: float) -> dict:
    """Outcome W / s / j (module docstring) and the measured figures; theta is the two-point tilt."""
    state = classify_contact(run)
    at_a, at_b = normal_impulses(run.final_contact)
    tip = tip_x(run)
    if state.kind == "stuck" and state.opposing and at_a > 0 and at_b > 0 and tip < SLOT_DEPTH - 0.1:
        kind = "W"
    elif run.final_state[3] > run.slop or tip > SLOT_DEPTH - 1e-3:
        kind = "s"
    else:
        kind = "j"
    return dict(kind=kind, ratio=at_a / at_b if at_b > 0 else math.nan, penetration=run.max_penetration / run.slop,
                steps=run.steps, tilt_change=float(run.final_state[2]) - theta, tip=tip)


# ----------------------------------------------------------------------------------------------
# Cells (top-level so that the worker pool can pickle them)
# ----------------------------------------------------------------------------------------------


def swing_cell(args) -> dict:
    theta, mu, options = args
    t0 = time.perf_counter()
    run = simulate(swing_state(theta, options.get("omega", 0.3), options.get("overlap", 0.5)), mu,
                   options.get("duration", 0.4), options.get("gamma", 1.0), options.get("step_scale", 1.0))
    result = outcome(run, theta)
    result.update(theta=theta, mu=mu, reference=theta, wall=time.perf_counter() - t0)
    return result


def rest_cell(args) -> dict:
    theta, mu, _ = args
    t0 = time.perf_counter()
    run = simulate(rest_state(theta), mu, 0.4)
    result = outcome(run, theta)
    result.update(theta=theta, mu=mu, reference=theta, wall=time.perf_counter() - t0)
    return result


def entry_cell(args) -> dict:
    theta0, mu, _ = args
    t0 = time.perf_counter()
    run = simulate(entry_state(theta0), mu, 2.5)
    first = None
    for i, contacts in enumerate(run.contacts):
        at_a, at_b = normal_impulses(contacts)
        on_a = any(abs(c.point_world[1] - UPPER_WALL_Y) < 1e-3 for c in contacts)
        on_b = any(np.hypot(*(c.point_world - B)) < 1e-3 for c in contacts)
        if on_a and on_b:
            first = i
            break
    if first is None or run.times[-1] - run.times[first] < 0.4:
        return dict(theta=theta0, mu=mu, reference=None, kind="-", wall=time.perf_counter() - t0)
    theta2 = float(run.states[first, 2])
    result = outcome(run, theta2)
    result.update(theta=theta0, mu=mu, reference=theta2, wall=time.perf_counter() - t0,
                  omega=float(run.states[first - 1, 5]), speed=float(np.hypot(*run.states[first - 1, 3:5])))
    return result


def run_cells(pool, cell, tilts, frictions, options=None) -> tuple[list[dict], float]:
    t0 = time.perf_counter()
    results = pool.map(cell, [(t, m, options or {}) for t in tilts for m in frictions])
    return results, time.perf_counter() - t0


def agreement(results) -> dict:
    """Agreement away from the boundary, at each cell's reference tilt (the two-point contact's)."""
    agree = considered = 0
    misses = []
    for r in results:
        if r["reference"] is None:
            continue
        mu_star = wedging_friction(r["reference"])
        if abs(r["mu"] / mu_star - 1) <= BAND:
            continue
        considered += 1
        if r["kind"] == ("W" if r["mu"] > mu_star else "s"):
            agree += 1
        else:
            misses.append((r["theta"], r["mu"], r["kind"]))
    return dict(agree=agree, considered=considered, misses=misses)


def print_grid(results, tilts, frictions, label: str, wall: float) -> dict:
    by_cell = {(r["theta"], r["mu"]): r for r in results}
    print(f"{label}")
    print("  predicted / simulated per cell (W wedged, s slid in, j other; lower case: within "
          f"{BAND:.0%} of the boundary, not counted)")
    print("  tilt   mu*    " + "  ".join(f"mu={m:<4g}" for m in frictions))
    for t in tilts:
        cells = []
        reference = None
        for m in frictions:
            r = by_cell[(t, m)]
            if r["reference"] is None:
                cells.append("  n/a  ")
                continue
            reference = r["reference"]
            mu_star = wedging_friction(reference)
            pred, sim = ("W" if m > mu_star else "s"), r["kind"]
            near = abs(m / mu_star - 1) <= BAND
            text = f"{pred}/{sim}"
            text = text.lower() if near else text
            mark = " " if near or pred == sim else "x"
            cells.append(f"  {text}{mark}  ")
        head = f"  {t:.2f}  {wedging_friction(reference if reference is not None else t):.3f} "
        print(head + " ".join(cells))
    a = agreement(results)
    cpu = sum(r["wall"] for r in results)
    print(f"  agreement away from the boundary: {a['agree']}/{a['considered']} "
          f"({100 * a['agree'] / max(a['considered'], 1):.1f} %); misses {a['misses']}")
    wedged = [r for r in results if r["kind"] == "W"]
    inside = [r for r in wedged if r["mu"] > wedging_friction(r["reference"])]
    outside = [r for r in wedged if r["mu"] <= wedging_friction(r["reference"])]
    if inside:
        ratios = np.array([r["ratio"] for r in inside])
        change = max(abs(r["tilt_change"]) for r in inside)
        print(f"  W where predicted: normal impulses A/B {ratios.min():.4f}..{ratios.max():.4f} "
              f"(a squeeze along AB: D/d = {SLOT_D / PEG_D:.4f}), tilt kept to {change:.1e}")
    for r in outside:
        print(f"  W where not predicted (jammed): tilt {r['theta']:.2f}, mu {r['mu']:g}: normal impulses A/B "
              f"{r['ratio']:.4f}, tilt change {r['tilt_change']:+.1e}")
    print(f"  run time: {wall:.1f} s wall, {cpu:.1f} s in cells ({cpu / len(results):.2f} s per cell, "
          f"{sum(r.get('steps', 0) for r in results)} engine steps)")
    return a


# ----------------------------------------------------------------------------------------------
# Sections
# ----------------------------------------------------------------------------------------------


def section_grid(pool) -> None:
    results, wall = run_cells(pool, swing_cell, TILTS, FRICTIONS)
    print_grid(results, TILTS, FRICTIONS, "1. Swing into two-point contact (the test's protocol), 0.4 time units", wall)
    print(f"  largest penetration over all runs: {max(r['penetration'] for r in results):.3f} of the slop")
    for theta in (0.10, 0.15, 0.25):
        r = swing_cell((theta, 0.8, {}))
        print(f"  docs/contact.md's cells, mu = 0.8: tilt {theta:.2f}: l/d = {insertion_depth(theta) / PEG_D:.3f}, "
              f"l/D = {insertion_depth(theta) / SLOT_D:.3f}, predicted {'W' if 0.8 > wedging_friction(theta) else 's'}, "
              f"simulated {r['kind']}")


def is_squeeze(result: dict) -> bool:
    """Wedged with the normal impulses at A and B in the ratio D/d (to 1 %): a squeeze along AB."""
    return result["kind"] == "W" and abs(result["ratio"] / (SLOT_D / PEG_D) - 1) < 0.01


def critical_frictions(theta: float) -> tuple[float, float]:
    """Smallest mu (bisection on [0.2, 2]) at which the peg ends stuck, and at which it ends squeezed."""
    found = []
    for test in (lambda r: r["kind"] == "W", is_squeeze):
        lo, hi = 0.2, 2.0
        for _ in range(9):
            mid = 0.5 * (lo + hi)
            if test(swing_cell((theta, mid, {}))):
                hi = mid
            else:
                lo = mid
        found.append(0.5 * (lo + hi))
    return found[0], found[1]


def section_boundary(pool) -> None:
    t0 = time.perf_counter()
    found = pool.map(critical_frictions, TILTS)
    print("2. The simulated boundary (bisection on mu in [0.2, 2], 9 halvings: +-0.002): the smallest mu at which")
    print("   the peg ends stuck (W), and at which it ends squeezed (W with A/B = D/d to 1 %)")
    for theta, (stuck, squeezed) in zip(TILTS, found):
        mu_star = wedging_friction(theta)
        print(f"  tilt {theta:.2f}: Whitney mu* = {mu_star:.4f}; stuck from {stuck:.4f} ({100 * (stuck / mu_star - 1):+.1f} %), "
              f"squeezed from {squeezed:.4f} ({100 * (squeezed / mu_star - 1):+.1f} %)")
    print(f"  run time: {time.perf_counter() - t0:.1f} s wall")


def section_long(pool) -> None:
    results, wall = run_cells(pool, swing_cell, TILTS, FRICTIONS, dict(duration=15.0))
    print_grid(results, TILTS, FRICTIONS, "3. The same grid for 15 time units (docs/contact.md's duration)", wall)
    sliders = [r for r in results if r["kind"] == "s"]
    print(f"  slid in: {sum(r['tip'] > SLOT_DEPTH - 1e-3 for r in sliders)} of {len(sliders)} reached the "
          "bottom (tip within 1e-3 of it)")



def section_extended(pool) -> None:
    tilts = (0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.20, 0.25, 0.30, 0.35)
    frictions = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
    results, wall = run_cells(pool, swing_cell, tilts, frictions)
    print_grid(results, tilts, frictions, "4a. Extended grid, swing protocol", wall)
    print("4b. Sensitivity of the agreement on the grid of section 1")
    for label, options in (("swing rate 0.05 rad/time", dict(omega=0.05)), ("swing rate 1.0 rad/time", dict(omega=1.0)),
                           ("overlap 0.25 slop", dict(overlap=0.25)), ("overlap 0.9 slop", dict(overlap=0.9)),
                           ("push 0.3 per unit area", dict(gamma=0.3)), ("step halved", dict(step_scale=0.5))):
        results, wall = run_cells(pool, swing_cell, TILTS, FRICTIONS, options)
        a = agreement(results)
        print(f"  {label:26s} {a['agree']}/{a['considered']}, {wall:.1f} s wall; misses {a['misses']}")


def section_other_protocols(pool) -> None:
    results, wall = run_cells(pool, rest_cell, TILTS, FRICTIONS)
    print_grid(results, TILTS, FRICTIONS, "5a. At rest in two-point contact, pushed (no impact)", wall)
    tilts0 = (0.10, 0.12, 0.16, 0.20, 0.25, 0.30)
    frictions = (0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.5)
    results, wall = run_cells(pool, entry_cell, tilts0, frictions)
    print_grid(results, tilts0, frictions, "5b. Natural entry from outside at rest, pushed along the slot "
               "(rows: initial tilt; prediction and mu* at the tilt of the first two-point contact)", wall)
    arrived = [r for r in results if r["reference"] is not None]
    if arrived:
        print(f"  at the first two-point contact: tilt {min(r['reference'] for r in arrived):.3f}.."
              f"{max(r['reference'] for r in arrived):.3f}, speed {min(r['speed'] for r in arrived):.2f}.."
              f"{max(r['speed'] for r in arrived):.2f}, turn rate {min(r['omega'] for r in arrived):+.3f}.."
              f"{max(r['omega'] for r in arrived):+.3f} rad/time")


def section_acceptance() -> None:
    print("6. Other figures of acceptance 1")
    square = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    wall_part = Part([[0, 0], [0.5, 0], [0.5, 4], [0, 4]])
    walls = [(wall_part, Pose(2.0, -2.0, 0.0))]
    worst = 0.0
    for k in (0.0, 0.3):
        for e in (0.2, 0.5, 0.8, 1.0):
            for mu in (0.0, 0.3, 1.0):
                v0, gap = 0.5, 1.5
                run = simulate_contact([square], Push(0.0), [0, 0, 0, v0, 0, 0], k, 0.0, 9.0,
                                       settings=ContactSettings(restitution=e, friction=mu), static_parts=walls)
                a = k / square.density
                t_impact = -math.log(1 - gap * a / v0) / a if a else gap / v0
                after = np.flatnonzero(run.states[:, 3] < 0)[0]
                rebound = -run.states[after, 3] * math.exp(a * (run.times[after] - t_impact))
                worst = max(worst, abs(rebound / (v0 * math.exp(-a * t_impact)) / e - 1))
    print(f"  restitution, head-on on a wall, e in (0.2, 0.5, 0.8, 1), mu in (0, 0.3, 1), k in (0, 0.3): "
          f"largest relative error {worst:.1e}")
    rng = np.random.default_rng(7)
    bar = make_shape("rectangle", width=3, height=1)
    block = make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5)
    gain = -math.inf
    steps = 0
    for trial in range(18):
        e, mu = (0.0, 0.5, 1.0)[trial % 3], (0.0, 0.5, 1.0)[(trial // 3) % 3]
        state = [-1.8, 1.5 + rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05), 0.6, rng.uniform(-0.1, 0.1),
                 rng.uniform(-1, 1)]
        run = simulate_contact([bar], Push(0.0), state, 0.0, 0.0, 3.0, settings=ContactSettings(restitution=e, friction=mu),
                               static_parts=[(block, Pose(0, 0, 0))])
        ke = run.kinetic_energy
        hit = np.array([bool(c) for c in run.contacts])
        steps += int(hit.sum())
        gain = max(gain, float(((ke[1:] - ke[:-1])[hit[1:]]).max() / ke[0]))
    print(f"  energy: no field, no damping, bar into a slot, 18 random impacts ({steps} contact steps): "
          f"largest kinetic-energy change of a contact step {gain:+.1e} of the initial energy")
    for gamma in (0.3, 1.0, 3.0):
        run = simulate_contact([square], Push(gamma, 0.0), [1.4, 0, 0, 0, 0, 0], 0.3, 0.0, 10.0, static_parts=walls)
        rest = [c.depth for i in np.flatnonzero(run.times > 5.0) for c in run.contacts[i]]
        print(f"  resting contact, push {gamma}: penetration at rest <= {max(rest) / run.slop:.3f} of the slop, "
              f"over the run (impact included) <= {run.max_penetration / run.slop:.3f}")
    wedge = simulate(swing_state(0.25), 0.8, 0.4)
    print(f"  wedged peg (tilt 0.25, mu 0.8): penetration <= {wedge.max_penetration / wedge.slop:.3f} of the slop")
    again = simulate(swing_state(0.25), 0.8, 0.4)
    slide, slide_again = simulate(swing_state(0.25), 0.4, 0.4), simulate(swing_state(0.25), 0.4, 0.4)
    push = Push(1.3, 0.0, profile=FadeOut(0.0, 1.0))
    bar_state = [-1.62, 1.5, 0.03, 0.08, 0.0, 0.0]
    final = [simulate_contact([bar], push, bar_state, 0.3, 0.0, 4.0, settings=ContactSettings(friction=0.3),
                              static_parts=[(block, Pose(0, 0, 0))]) for _ in range(2)]
    same = [np.array_equal(x.states, y.states) and np.array_equal(x.contact_table, y.contact_table)
            for x, y in ((wedge, again), (slide, slide_again), tuple(final))]
    print(f"  repeated runs bit-identical (states and contact tables): wedge {same[0]}, slide {same[1]}, "
          f"default example's final push {same[2]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="sections 1, 2 and 6 only")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    start = time.perf_counter()
    with Pool(args.workers) as pool:
        section_grid(pool)
        section_boundary(pool)
        if not args.quick:
            section_long(pool)
            section_extended(pool)
            section_other_protocols(pool)
    section_acceptance()
    print(f"total run time {time.perf_counter() - start:.1f} s with {args.workers} workers")


if __name__ == "__main__":
    main()
