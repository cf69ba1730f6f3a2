"""Discrete actuator arrays against the continuous fields: convergence in the pitch h.

Prints, for a sequence of pitches h:

1. the curl rotation error |theta_array - beta (pi - 2)/(2k)| (eq. 15, docs/notes.md), worst over three
   placements of the grid, and the observed order;
2. the centering residual: distance from the radial center to where the array's exact force
   vanishes, worst over the same placements, and its order;
3. the pitch at which the three-stage assembly (radial centering, FadeOut curl, FadeOut push, from
   :func:`fieldassembly.studies.friction_study.three_stage_sequence`) run on arrays stops meeting the peg/slot
   clearance;
4. a Luntz–Messner–Choset case: an orientation stable in the continuous elliptic field that the
   array makes unstable.

Run from the repository root: ``python benchmarks/actuator_convergence.py`` (about a minute).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.geometry.shapes import reference_shapes
from fieldassembly.physics.actuators import ActuatorArray
from fieldassembly.physics.closed_form import rotation_angle
from fieldassembly.physics.dynamics import IntegratorSettings, simulate
from fieldassembly.physics.fields.affine import Curl, Elliptic, Radial
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.studies.friction_study import three_stage_sequence
from fieldassembly.studies.statics import equilibria

SETTINGS = IntegratorSettings(rtol=1e-10, atol=1e-12)
OFFSETS = [(0.013, 0.029), (0.37, 0.11), (0.21, 0.43)]
PITCHES = [0.4, 0.2, 0.1, 0.05, 0.025]


def orders(hs, errors) -> tuple[list[float], float]:
    pair = [math.log(errors[i] / errors[i + 1]) / math.log(hs[i] / hs[i + 1]) for i in range(len(hs) - 1)]
    fit = float(np.polyfit(np.log(hs), np.log(errors), 1)[0])
    return pair, fit


def curl_rotation_error(part: Part, h: float, theta0: float, damping: float = 0.3, beta: float = 1.0) -> float:
    exact = rotation_angle(beta, damping)
    worst = 0.0
    for center in OFFSETS:
        array = ActuatorArray(Curl(beta, center=center, profile=FadeOut()), h, (-3, 3, -3, 3))
        traj = simulate(part, array, part.pose_from_centroid(center, theta0), damping, math.pi / 2, settings=SETTINGS)
        s = traj.states[-1]
        # the field is off after the FadeOut: the remaining turn is omega rho / k exactly
        worst = max(worst, abs(s[2] + s[5] * part.density / damping - theta0 - exact))
    return worst


def centering_residual(part: Part, h: float, theta: float) -> float:
    worst = 0.0
    for center in OFFSETS:
        array = ActuatorArray(Radial(1.0, center=center), h, (-3, 3, -3, 3))

        def force(c):
            return array.wrench(part, part.pose_from_centroid(c, theta), 0.0).force_world

        sol = optimize.root(force, np.asarray(center), method="hybr", options={"xtol": 1e-14})
        worst = max(worst, float(np.linalg.norm(sol.x - np.asarray(center))))
    return worst


def run_assembly(part: Part, start: Pose, target: Pose, h: float | None, damping: float) -> tuple[float, float]:
    """Position and angle error of the three-stage sequence on an array of pitch h (None: continuous)."""
    pose, vel = start, np.zeros(3)
    for stage in three_stage_sequence(part, start, target, damping):
        fld = stage.field if h is None else ActuatorArray(stage.field, h, (-4.8, 4.8, -4.8, 4.8))
        traj = simulate(part, fld, pose, damping, stage.duration, velocity=vel, settings=IntegratorSettings(rtol=1e-9, atol=1e-11))
        pose, vel = traj.final_pose, traj.states[-1, 3:]
    err_pos = float(np.linalg.norm(part.centroid_world(pose) - part.centroid_world(target)))
    err_ang = abs(math.remainder(pose.theta - target.theta, 2 * math.pi))
    return err_pos, err_ang


def elliptic_stiffness(part: Part, array: ActuatorArray) -> float:
    """d(-torque)/dtheta at theta = 0 with the part at the array's translational equilibrium."""

    def torque(theta):
        def force(c):
            return array.wrench(part, part.pose_from_centroid(c, theta), 0.0).force_world

        c = optimize.root(force, np.zeros(2), method="hybr", options={"xtol": 1e-13}).x
        return array.wrench(part, part.pose_from_centroid(c, theta), 0.0).torque

    d = 1e-4
    return -(torque(d) - torque(-d)) / (2 * d)


def main() -> None:
    shapes = reference_shapes()
    print("1. Curl rotation error on an array (eq. 15: beta (pi-2)/(2k) = %.6f rad, k = 0.3)" % rotation_angle(1.0, 0.3))
    for name, theta0 in (("triangle", 0.0), ("L", 0.0), ("L", 0.3)):
        errors = [curl_rotation_error(shapes[name], h, theta0) for h in PITCHES]
        pair, fit = orders(PITCHES, errors)
        print(f"   {name:8s} theta0={theta0:.1f}: " + "  ".join(f"h={h:g}: {e:.2e}" for h, e in zip(PITCHES, errors)))
        print(f"   {'':8s} observed order pairwise {', '.join(f'{p:.2f}' for p in pair)}; least-squares fit {fit:.2f}")
    print()
    print("2. Centering residual |c* - o| of the array's radial field")
    for name, theta in (("triangle", 0.0), ("L", 0.3), ("peg", 0.3)):
        res = [centering_residual(shapes[name], h, theta) for h in PITCHES]
        pair, fit = orders(PITCHES, res)
        print(f"   {name:8s} theta={theta:.1f}: " + "  ".join(f"h={h:g}: {r:.2e}" for h, r in zip(PITCHES, res)))
        print(f"   {'':8s} observed order pairwise {', '.join(f'{p:.2f}' for p in pair)}; least-squares fit {fit:.2f}")
    print()
    peg, slot = shapes["peg"], shapes["slot_block"]
    tab = 0.4   # peg tab width (reference_shapes)
    gap = 0.42  # slot width (reference_shapes)
    tol_pos = (gap - tab) / 2
    tol_ang = tol_pos / 0.6  # the clearance over the tab length
    start, target = Pose(1.2, 0.9, 0.3), Pose(0.4, -0.3, 2.0)
    print(f"3. Three-stage assembly of the peg on arrays (k = 0.3); success: position error <= {tol_pos:g}, "
          f"angle error <= {tol_ang:.4f} rad")
    err = run_assembly(peg, start, target, None, 0.3)
    print(f"   continuous: position {err[0]:.2e}, angle {err[1]:.2e}")
    last_ok, first_bad = None, None
    for h in [0.6, 0.4, 0.3, 0.2, 0.15, 0.1, 0.075, 0.05]:
        e_pos, e_ang = run_assembly(peg, start, target, h, 0.3)
        ok = e_pos <= tol_pos and e_ang <= tol_ang
        print(f"   h={h:<6g} position {e_pos:.2e}  angle {e_ang:.2e}  {'ok' if ok else 'FAILS'}")
        if ok and last_ok is None:
            last_ok = h
        if not ok:
            first_bad = h
    print(f"   largest pitch that succeeds: {last_ok}; smallest that fails: {first_bad}")
    del slot
    print()
    rect = Part([[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]], name="bar 2x1")
    fld = Elliptic(1.0, 2.0)
    cont = [e for e in equilibria(rect, fld) if e.stability == "stable"][0]
    print("4. Luntz-Messner-Choset: the 2 x 1 bar in the elliptic field (-x, -2y); continuum stiffness at "
          f"theta = 0 is {cont.stiffness:.3f} (stable)")
    for h in [0.3, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5, 2.0]:
        row = []
        for frac, label in ((0.0, "center on a cell corner"), (0.5, "center on a cell center")):
            n = 8
            ext = (-(n + frac) * h, (n - frac) * h, -(n + frac) * h, (n - frac) * h)
            k = elliptic_stiffness(rect, ActuatorArray(fld, h, ext))
            row.append(f"{label}: {k:+.3f}{' UNSTABLE' if k < 0 else ''}")
        print(f"   h={h:<4g} " + "; ".join(row))
    array = ActuatorArray(fld, 1.2, (-3.0, 3.0, -3.0, 3.0))
    traj_c = simulate(rect, fld, (0, 0, 0.02), 1.0, 60.0, settings=SETTINGS)
    traj_a = simulate(rect, array, (0, 0, 0.02), 1.0, 60.0, settings=SETTINGS)
    print(f"   released at theta = 0.02: continuous field ends at {traj_c.states[-1, 2]:+.2e} rad, "
          f"array (h = 1.2, center on a cell center) ends at {traj_a.states[-1, 2]:+.4f} rad")


if __name__ == "__main__":
    main()
