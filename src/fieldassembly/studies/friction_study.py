"""The paper's three-stage sequence for one part under Coulomb friction, and how far it then misses.

Frames, units and symbols are in ``docs/conventions.md``. The sequence — radial centering, a
FadeOut curl, a FadeOut push (paper sections 1.3 and 3) — is designed for the frictionless part with
the planner's own per-part closed-form designs (:func:`fieldassembly.assembly.planning.design_centering`,
:func:`~fieldassembly.assembly.planning.design_rotation`, :func:`~fieldassembly.assembly.planning.design_push`), then
each stage is run with dry friction (:func:`fieldassembly.physics.friction.simulate_with_friction`) on its own
clock, handing over the end state. The paper (section 2.3) argues that Coulomb friction makes
potential fields stall short of their equilibrium; the errors below measure it per stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from fieldassembly.assembly.planning import design_centering, design_push, design_rotation
from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose, wrap_angle
from fieldassembly.physics.fields.base import Field
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.friction import CoulombFriction, FrictionSettings, radial_dead_zone, simulate_with_friction
from fieldassembly.validators import nonnegative, number

__all__ = [
    "SequenceStage",
    "three_stage_sequence",
    "FrictionStageErrors",
    "FrictionErrors",
    "errors_under_friction",
]


@dataclass(frozen=True)
class SequenceStage:
    """One stage of the sequence: a field applied for a duration on the stage's own clock (t = 0 at its start)."""

    name: str
    field: Field
    duration: float


def three_stage_sequence(part: Part, start_pose, target_pose, damping: float, *, center=(0.0, 0.0),
                         radial_beta: float = 1.0, tolerance: float = 1e-6) -> tuple[SequenceStage, ...]:
    """The paper's sequence for one part: radial centering, a FadeOut curl, a FadeOut push.

    Parameters
    ----------
    part : Part
    start_pose, target_pose : Pose or (x, y, theta)
        Where the part starts and where it should end.
    damping : float
        k > 0, used for the closed-form magnitudes (eqs. 15 and 17).
    center : (float, float)
        The radial and curl center o; the push then goes straight from o to the target centroid.
    radial_beta : float
        Radial stiffness.
    tolerance : float
        Frictionless residual (length or radians) each stage's duration is chosen to reach.

    Returns
    -------
    tuple of SequenceStage
        ``centering`` (Radial), ``rotation`` (Curl with FadeOut, beta from eq. 15 for the shortest
        turn), ``translation`` (Push with FadeOut, gamma from eq. 17), each on its own clock.
    """
    start = Pose.coerce(start_pose)
    target = Pose.coerce(target_pose)
    o = np.asarray(center, dtype=float)
    offset = float(np.hypot(*(part.centroid_world(start) - o)))
    centering = design_centering(part, max(offset, tolerance), tolerance, damping, radial_beta, o)
    profile = FadeOut()
    rotation = design_rotation(part, wrap_angle(target.theta - start.theta), tolerance, damping, profile, o)
    push = design_push(part, part.centroid_world(target) - o, tolerance, damping, profile)
    return (
        SequenceStage("centering", centering.field, centering.duration if offset > tolerance else 1.0),
        SequenceStage("rotation", rotation.field, rotation.duration),
        SequenceStage("translation", push.field, push.duration),
    )


@dataclass(frozen=True)
class FrictionStageErrors:
    """Errors after one stage relative to what the frictionless stage achieves.

    Attributes
    ----------
    name : str
    position_error : float
        Distance of the centroid from where it should be after this stage (length).
    orientation_error : float
        Signed angle error (radians).
    stuck : bool
        Whether the part ended the stage sticking.
    """

    name: str
    position_error: float
    orientation_error: float
    stuck: bool


@dataclass(frozen=True)
class FrictionErrors:
    """Final errors of the three-stage sequence for one friction coefficient.

    Attributes
    ----------
    mu : float
        Kinetic coefficient; the static one is ``static_ratio * mu``.
    stages : tuple of FrictionStageErrors
    position_error, orientation_error : float
        After the last stage.
    centering_dead_zone : float
        ``mu_s rho g / beta``, the closed-form bound on the centering error.
    """

    mu: float
    stages: tuple[FrictionStageErrors, ...]
    position_error: float
    orientation_error: float
    centering_dead_zone: float


def errors_under_friction(part: Part, start_pose, target_pose, mu_values: Sequence[float], *,
                          damping: float = 0.3, static_ratio: float = 1.0, gravity: float = 1.0,
                          center=(0.0, 0.0), radial_beta: float = 1.0,
                          settings: FrictionSettings | None = None) -> list[FrictionErrors]:
    """Final errors of the radial–curl–push sequence as a function of the friction coefficient.

    The sequence is planned for the frictionless part (:func:`three_stage_sequence`); each stage is
    then run with friction on its own clock, handing over the end state.

    Parameters
    ----------
    part : Part
    start_pose, target_pose : Pose or (x, y, theta)
    mu_values : sequence of float
        Kinetic coefficients to evaluate (>= 0).
    damping : float
        k > 0.
    static_ratio : float
        ``mu_s / mu_k`` (>= 1).
    gravity : float
        Normal acceleration g > 0.
    center, radial_beta
        As in :func:`three_stage_sequence`.

    Returns
    -------
    list of FrictionErrors
        One per coefficient, in order.
    """
    ratio = number(static_ratio, "static_ratio")
    if ratio < 1.0:
        raise InvalidFieldError(f"static_ratio: expected >= 1 (mu_s >= mu_k), got {static_ratio!r}")
    start = Pose.coerce(start_pose)
    target = Pose.coerce(target_pose)
    stages = three_stage_sequence(part, start, target, damping, center=center, radial_beta=radial_beta)
    o = np.asarray(center, dtype=float)
    goals = [(o, start.theta), (o, start.theta + wrap_angle(target.theta - start.theta)),
             (part.centroid_world(target), start.theta + wrap_angle(target.theta - start.theta))]
    out = []
    for mu in mu_values:
        mu = nonnegative(mu, "mu_values[]")
        friction = CoulombFriction(mu * ratio, mu, gravity)
        pose, vel = start, np.zeros(3)
        records = []
        for stage, (goal_c, goal_theta) in zip(stages, goals):
            traj = simulate_with_friction(part, stage.field, pose, damping, friction, stage.duration,
                                          velocity=vel, settings=settings)
            s = traj.final_state
            pose, vel = traj.final_pose, s[3:]
            records.append(FrictionStageErrors(stage.name, float(np.hypot(*(s[:2] - goal_c))),
                                               wrap_angle(s[2] - goal_theta), traj.stuck))
        out.append(FrictionErrors(mu, tuple(records), records[-1].position_error, records[-1].orientation_error,
                                  radial_dead_zone(friction, part.density, radial_beta)))
    return out
