"""Section 4 applied to a plan: the uncertainty at the final push, its preimage and the guarantee.

Conventions: ``docs/conventions.md``. :func:`analyze_uncertainty` takes an assembly problem and its
plan, builds the model ``(r, phi, eps, mu)`` — given explicitly, or propagated from its sources
through the plan's own stages — then the C-space of the final horizontal push (P1 the robot, P2 the
obstacle at its assembled pose), the goal kernel, its preimage for the commanded push direction,
and the guarantee verdict for the disk of radius r about the nominal start of the final push.

:func:`verify_guarantee_by_simulation` is the full-physics check: it starts the final push of the
plan from poses sampled in the guaranteed disk (orientations within ±phi, push directions within
±eps) and runs it as the execution does — with contact between the parts, the pair's friction set to
the model's mu — judging every run by the one success function of :mod:`fieldassembly.assembly.judge`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import AssemblyPlan, StageKind
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role, worst_offset
from fieldassembly.errors import UncertaintyError
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.studies.uncertainty.cspace import CSpace, build_cspace
from fieldassembly.studies.uncertainty.guarantee import FinalPushAnalysis, analyze_final_push
from fieldassembly.studies.uncertainty.model import (
    PropagatedUncertainty,
    UncertaintyModel,
    UncertaintySources,
    propagate_uncertainty,
)

__all__ = ["SourceErrors", "UncertaintyReport", "sources_from_plan", "analyze_uncertainty", "analyze_section",
           "verify_guarantee_by_simulation", "probe_starts", "guarantee_problem", "final_push_start"]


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
    # the fast strategy centres the parts in its rotation stage (planning.fast): the radial field acts through it
    centering = next((s for s in plan.stages if s.kind == StageKind.CENTERING), rotation)
    first = plan.stages.index(rotation)
    to_push = sum(s.duration for s in plan.stages[first:plan.final_push_index])
    rot_tau = rotation.acting(Role.INSERTING).tau
    push_tau = plan.final_push.acting(Role.INSERTING).tau
    c2 = problem.inserted.centroid_world(plan.targets[Role.INSERTED])
    lever = float(np.hypot(*(final_push_start(problem, plan) - c2)))
    return UncertaintySources(
        damping=plan.damping,
        density_inserting=problem.inserting.density,
        density_inserted=problem.inserted.density,
        initial_offset_inserting=offsets["inserting"],
        initial_offset_inserted=offsets["inserted"],
        centering_duration=centering.duration,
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
    push = plan.final_push.acting(Role.INSERTING)
    cspace = build_cspace(problem.inserting, problem.inserted, plan.targets["inserted"],
                          problem.assembly.relative_pose, model, goal_tolerance=goal_tolerance,
                          precision_threshold=precision_threshold)
    analysis = analyze_final_push(cspace, push.angle, start)
    return UncertaintyReport(model, propagated, cspace, analysis, start, float(push.angle))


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


def _final_push_trial(problem: AssemblyProblem, plan: AssemblyPlan, centroid, theta: float, turn: float):
    """Run the plan's final push from P1 at ``centroid``, ``theta`` (P2 at its assembled pose), the push
    direction turned by ``turn``; judged by :func:`fieldassembly.assembly.judge.judge` through ``execute``."""
    index = plan.final_push_index
    stage = plan.stages[index]
    if turn != 0.0:
        side = stage.side_of(Role.INSERTING)
        turned = stage.with_fields({side: stage.fields[side].turned(turn)})
        plan = replace(plan, stages=plan.stages[:index] + (turned,) + plan.stages[index + 1:])
    poses = {Role.INSERTING: problem.inserting.pose_from_centroid(np.asarray(centroid, dtype=float), theta),
             Role.INSERTED: plan.targets[Role.INSERTED]}
    return execute(problem, plan, initial_poses=poses, start_stage=index)


def guarantee_problem(problem: AssemblyProblem, report: UncertaintyReport) -> AssemblyProblem:
    """The problem with its contact model's pair friction set to the model's ``mu`` (the backprojection's)."""
    if problem.contact is None:
        return problem
    return problem.with_changes(contact=replace(problem.contact, friction=report.model.friction))


def verify_guarantee_by_simulation(problem: AssemblyProblem, plan: AssemblyPlan, report: UncertaintyReport,
                                   starts: int = 200, seed: int = 0, first: int = 0) -> dict:
    """Run the plan's final push from ``starts`` states inside the guaranteed disk; count the successes.

    Each start puts P1's centroid uniformly in the disk of radius r about the nominal start, its angle
    uniformly within ±phi of the assembly angle, and turns the push direction uniformly within ±eps
    (the velocity uncertainty); P2 sits at its assembled pose. The final push then runs as the
    execution runs it — with the problem's contact model (:mod:`fieldassembly.physics.hybrid`), whose pair
    friction is set to the model's ``mu``, so the compliant motion along P2 that the backprojection
    assumes is simulated — and each run is judged by the one success function
    (:func:`fieldassembly.assembly.judge.judge`): the final relative pose within the tolerance once the motion
    has settled, no penetration beyond the contact slop.

    Parameters
    ----------
    starts : int
        How many starts.
    seed : int
        The random generator's seed; start ``i`` is drawn from ``default_rng([seed, first + i])``, so
        that a run split into blocks (``first``) draws the same starts.
    first : int
        Index of the first start (for runs split across processes).

    Returns
    -------
    dict
        ``starts``, ``succeeded``, ``causes`` (failure cause -> count), ``pair_states`` (final state of
        the pair -> count), ``friction`` (the mu simulated), ``failed`` (the failed starts: centroid,
        angle, turn, cause).
    """
    checked = guarantee_problem(problem, report)
    r = report.model.position_uncertainty
    phi = report.model.orientation_uncertainty
    eps = report.model.velocity_uncertainty
    theta = plan.targets[Role.INSERTING].theta
    succeeded, causes, pairs, failed = 0, {}, {}, []
    for i in range(starts):
        rng = np.random.default_rng([seed, first + i])
        radius = r * math.sqrt(rng.uniform())
        angle = rng.uniform(0, 2 * math.pi)
        c = report.start + radius * np.array([math.cos(angle), math.sin(angle)])
        th = theta + rng.uniform(-phi, phi)
        turn = rng.uniform(-eps, eps)
        result = _final_push_trial(checked, plan, c, th, turn)
        pair = result.contact.pair if result.contact is not None else "free"
        pairs[pair] = pairs.get(pair, 0) + 1
        if result.success:
            succeeded += 1
        else:
            causes[result.failure] = causes.get(result.failure, 0) + 1
            failed.append({"centroid": c.tolist(), "theta": th, "turn": turn, "cause": result.failure})
    return {"starts": starts, "succeeded": succeeded, "causes": causes, "pair_states": pairs,
            "friction": None if checked.contact is None else checked.contact.friction, "failed": failed}


def probe_starts(problem: AssemblyProblem, plan: AssemblyPlan, report: UncertaintyReport, distance: float,
                 directions: int = 8) -> list[dict]:
    """The final push from starts ``distance`` away from the nominal one, in ``directions`` directions.

    With the nominal angle and push direction, each judged like :func:`verify_guarantee_by_simulation`;
    a distance well outside the preimage shows where the guarantee ends (issue 11, section 4).
    """
    checked = guarantee_problem(problem, report)
    theta = plan.targets[Role.INSERTING].theta
    out = []
    for k in range(directions):
        a = 2 * math.pi * k / directions
        c = report.start + distance * np.array([math.cos(a), math.sin(a)])
        result = _final_push_trial(checked, plan, c, theta, 0.0)
        preimage = report.preimage
        out.append({"direction": a, "centroid": c.tolist(), "success": bool(result.success),
                    "cause": result.failure,
                    "inside_preimage": preimage is not None and bool(preimage.contains(shapely.Point(c)))})
    return out
