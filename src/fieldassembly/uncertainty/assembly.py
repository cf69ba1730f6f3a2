"""Section 4 applied to a plan: the uncertainty at the final push, its preimage and the guarantee.

Conventions: ``docs/conventions.md``. :func:`analyze_uncertainty` takes an assembly problem and its
plan, builds the model ``(r, phi, eps, mu)`` — given explicitly, or propagated from its sources
through the plan's own stages — then the C-space of the final horizontal push (P1 the robot, P2 the
obstacle at its assembled pose), the goal kernel, its preimage for the commanded push direction,
and the guarantee verdict for the disk of radius r about the nominal start of the final push.

:func:`verify_guarantee_by_simulation` is the full-physics check: it starts the final push of the
plan from poses sampled in the guaranteed disk (and orientations within ±phi) and requires every
run to end with P1's reference point in the goal region and no overlap on the way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from fieldassembly.fields import FadeOut
from fieldassembly.dynamics import simulate_many
from fieldassembly.errors import UncertaintyError
from fieldassembly.planning import AssemblyPlan, StageKind
from fieldassembly.problem import ROLES, AssemblyProblem, Role, worst_offset
from fieldassembly.uncertainty.backprojection import FinalPushAnalysis, analyze_final_push
from fieldassembly.uncertainty.cspace import CSpace, build_cspace
from fieldassembly.uncertainty.model import (
    PropagatedUncertainty,
    UncertaintyModel,
    UncertaintySources,
    propagate_uncertainty,
)

__all__ = ["SourceErrors", "UncertaintyReport", "sources_from_plan", "analyze_uncertainty", "analyze_section",
           "verify_guarantee_by_simulation", "final_push_start"]


@dataclass(frozen=True)
class SourceErrors:
    """Bounds on the sources of uncertainty (the ``uncertainty.sources`` keys of a scenario)."""

    sensing_error: float = 0.0
    beta_relative_error: float = 0.0
    gamma_relative_error: float = 0.0
    damping_relative_error: float = 0.0
    push_direction_error: float = 0.0


def final_push_start(problem: AssemblyProblem, plan: AssemblyPlan) -> np.ndarray:
    """Nominal world position of P1's centroid when the final horizontal push starts."""
    before = plan.stages[plan.final_push_index - 1]
    return problem.inserting.centroid_world(before.predicted_end[Role.INSERTING])


def sources_from_plan(problem: AssemblyProblem, plan: AssemblyPlan, errors: SourceErrors,
                      friction: float = 0.0) -> UncertaintySources:
    """The explicit numbers of :class:`UncertaintySources`, read off the plan's stages."""
    roles = ROLES
    ws = problem.workspace
    offsets = {role: worst_offset(problem.part(role), problem.sensed_theta(role),
                                  ws.half_bounds(problem.side_of(role)), ws.origin(problem.side_of(role)))
               for role in roles}
    m = plan.magnitudes
    rotation = plan.stage(StageKind.ROTATION)
    first = plan.stages.index(rotation)
    to_push = sum(s.duration for s in plan.stages[first:plan.final_push_index])
    rot_tau = rotation.fields[plan.inserting_side].parameters["tau"]
    push_tau = plan.final_push.fields[plan.inserting_side].parameters["tau"]
    c2 = problem.inserted.centroid_world(plan.targets[Role.INSERTED])
    lever = float(np.hypot(*(final_push_start(problem, plan) - c2)))
    return UncertaintySources(
        damping=plan.damping,
        density_inserting=problem.inserting.density,
        density_inserted=problem.inserted.density,
        initial_offset_inserting=offsets["inserting"],
        initial_offset_inserted=offsets["inserted"],
        centering_duration=plan.stage(StageKind.CENTERING).duration,
        curl_beta_inserting=m["beta_1"],
        curl_beta_inserted=m["beta_2"],
        rotation_duration=to_push,
        lever_arm=lever,
        radial_stiffness=max(m["beta_r1"], m["beta_r2"]),
        hold_radial_during_rotation=plan.settings.hold_during_rotation,
        rotation_profile=FadeOut(tau=rot_tau),
        push_profile=FadeOut(tau=push_tau),
        vertical_push_gamma=m.get("gamma_y", 0.0),
        sensing_error_inserting=errors.sensing_error,
        sensing_error_inserted=errors.sensing_error,
        beta_relative_error=errors.beta_relative_error,
        gamma_relative_error=errors.gamma_relative_error,
        damping_relative_error=errors.damping_relative_error,
        push_direction_error=errors.push_direction_error,
        friction=friction,
    )


@dataclass(frozen=True, eq=False)
class UncertaintyReport:
    """The section-4 analysis of a plan.

    Attributes
    ----------
    model : UncertaintyModel
        The ``(r, phi, eps, mu)`` used.
    propagated : PropagatedUncertainty or None
        The propagation from the sources, when sources were given.
    cspace : CSpace
    analysis : FinalPushAnalysis
    start : (2,) array
        Nominal start of the final push (P1's centroid, world frame).
    direction : float
        Commanded push direction (rad).
    """

    model: UncertaintyModel
    propagated: PropagatedUncertainty | None
    cspace: CSpace
    analysis: FinalPushAnalysis
    start: np.ndarray
    direction: float

    @property
    def guaranteed(self) -> bool:
        return self.analysis.guaranteed

    @property
    def preimage(self):
        bp = self.analysis.backprojection
        return None if bp is None else bp.preimage

    def to_dict(self) -> dict:
        g = self.analysis.guarantee
        cs = self.cspace
        out = {
            "model": {"position_uncertainty": self.model.position_uncertainty,
                      "orientation_uncertainty": self.model.orientation_uncertainty,
                      "velocity_uncertainty": self.model.velocity_uncertainty, "friction": self.model.friction},
            "start": self.start.tolist(),
            "direction": self.direction,
            "guaranteed": self.guaranteed,
            "reason": self.analysis.reason,
            "margin": None if g is None else g.margin,
            "crossed_first": None if g is None or g.crossed is None else
            {"kind": g.crossed.kind, "detail": g.crossed.detail},
            "size_difference_rate": cs.size_difference_rate,
            "classification": cs.classification,
            "goal_area": cs.goal_area,
            "part_area": cs.part_area,
            "c_obstacle_area": float(cs.c_obstacle.area),
            "goal_region_area": float(cs.goal_region.area),
            "goal_kernel_area": float(cs.goal_kernel.area),
            "preimage_area": None if self.preimage is None else float(self.preimage.area),
        }
        if self.propagated is not None:
            out["propagation"] = [
                {"source": c.source, "position": c.position, "orientation": c.orientation, "velocity": c.velocity}
                for c in self.propagated.contributions
            ]
        return out


def analyze_uncertainty(problem: AssemblyProblem, plan: AssemblyPlan, model: UncertaintyModel | None = None,
                        errors: SourceErrors | None = None, friction: float = 0.0,
                        goal_tolerance: float | None = None, precision_threshold: float = 0.2,
                        explicit: dict | None = None) -> UncertaintyReport:
    """Section 4.2 for a plan: model, C-space, preimage and the guarantee at the final push.

    Parameters
    ----------
    model : UncertaintyModel, optional
        Used as given when ``errors`` is None.
    errors : SourceErrors, optional
        Propagate ``(r, phi, eps)`` from these source bounds through the plan; any key in
        ``explicit`` (``position_uncertainty``, ``orientation_uncertainty``,
        ``velocity_uncertainty``) then overrides the propagated value.
    friction : float
        mu, used with propagated models.
    """
    propagated = None
    if errors is not None:
        propagated = propagate_uncertainty(sources_from_plan(problem, plan, errors, friction))
        values = {"position_uncertainty": propagated.model.position_uncertainty,
                  "orientation_uncertainty": propagated.model.orientation_uncertainty,
                  "velocity_uncertainty": propagated.model.velocity_uncertainty, "friction": friction}
        values.update({k: v for k, v in (explicit or {}).items() if v is not None})
        model = UncertaintyModel(**values)
    elif model is None:
        raise UncertaintyError("uncertainty: give a model (r, phi, eps) or the sources to propagate it from")
    start = final_push_start(problem, plan)
    push = plan.final_push.fields[plan.inserting_side].parameters
    cspace = build_cspace(problem.inserting, problem.inserted, plan.targets["inserted"],
                          problem.assembly.relative_pose, model, goal_tolerance=goal_tolerance,
                          precision_threshold=precision_threshold)
    analysis = analyze_final_push(cspace, push["angle"], start)
    return UncertaintyReport(model, propagated, cspace, analysis, start, float(push["angle"]))


def analyze_section(problem: AssemblyProblem, plan: AssemblyPlan, section: dict | None,
                    **overrides) -> UncertaintyReport:
    """Section 4 for a scenario's ``uncertainty`` section, given as plain data (``docs/scenario.md``).

    Keys given explicitly (``position_uncertainty``, ``orientation_uncertainty``,
    ``velocity_uncertainty``, ``friction``) are used as given, and values in ``overrides`` (the
    command line's; None means not given) win over the section's; the rest are propagated from
    ``sources`` when the section has them, else taken as 0.
    """
    section = dict(section or {})
    keys = ("position_uncertainty", "orientation_uncertainty", "velocity_uncertainty")
    explicit = {k: section.get(k) for k in keys}
    explicit.update({k: v for k, v in overrides.items() if k in explicit and v is not None})
    friction = overrides.get("friction")
    friction = section.get("friction", 0.0) if friction is None else friction
    common = dict(goal_tolerance=section.get("goal_tolerance"),
                  precision_threshold=section.get("precision_threshold", 0.2))
    if section.get("sources") is not None:
        return analyze_uncertainty(problem, plan, errors=SourceErrors(**section["sources"]), explicit=explicit,
                                   friction=friction, **common)
    model = UncertaintyModel(*(explicit[k] or 0.0 for k in keys), friction)
    return analyze_uncertainty(problem, plan, model, **common)


def verify_guarantee_by_simulation(problem: AssemblyProblem, plan: AssemblyPlan, report: UncertaintyReport,
                                   starts: int = 200, seed: int = 0, samples: int = 2000) -> dict:
    """Run the plan's final push from ``starts`` poses inside the guaranteed disk; count the successes.

    Each start puts P1's centroid uniformly in the disk of radius r about the nominal start and its
    angle uniformly within ±phi of the assembly angle; P2 sits at its assembled pose; the core
    simulator runs the final push stage. A run succeeds when P1's reference point reaches the goal
    region before the parts first overlap (or without any overlap). The execution has no
    part-part contact, so after reaching the goal a part may go on into P2 where a real contact
    would stop it (a flush fit with a start ahead of nominal); that is counted as ``overlapped``
    but not as a failure, matching the preimage's model in which the goal is reached and held.
    """
    rng = np.random.default_rng(seed)
    stage = plan.final_push
    field = stage.world_field()
    r = report.model.position_uncertainty
    phi = report.model.orientation_uncertainty
    theta = plan.targets["inserting"].theta
    goal = report.cspace.goal_region
    shapely.prepare(goal)
    times = np.linspace(0.0, stage.duration, samples)
    succeeded = reached = overlapped = 0
    for _ in range(starts):
        radius = r * math.sqrt(rng.uniform())
        angle = rng.uniform(0, 2 * math.pi)
        c = report.start + radius * np.array([math.cos(angle), math.sin(angle)])
        th = theta + rng.uniform(-phi, phi)
        run = simulate_many([problem.inserting, problem.inserted], field,
                            [problem.inserting.pose_from_centroid(c, th), plan.targets["inserted"]],
                            plan.damping, stage.duration)
        path = run.trajectories[0].state_at(times)[:, :2]
        inside = shapely.contains_xy(goal, path[:, 0], path[:, 1]) | \
            shapely.intersects_xy(goal.boundary, path[:, 0], path[:, 1])
        t_goal = times[np.argmax(inside)] if inside.any() else math.inf
        first = run.first_overlap
        reached += bool(inside.any())
        overlapped += first is not None
        succeeded += bool(inside.any()) and (first is None or first.first_time >= t_goal)
    return {"starts": starts, "succeeded": int(succeeded), "reached_goal": int(reached),
            "overlapped": int(overlapped)}
