"""Trials that start anywhere (``monte_carlo.initial_positions: anywhere``): separate, then the batch engine.

Conventions: ``docs/conventions.md``. A trial whose parts start one per half plane of ``x = 0`` runs the paper's
plan of its own half planes on the batch engine (:func:`~fieldassembly.studies.montecarlo.batch.run_batch`),
grouped with the trials of the same half planes. A trial that needs the part separation
(:func:`~fieldassembly.assembly.planning.needs_separation`) is planned from its own sensed start
(:mod:`fieldassembly.assembly.planning.separation`); a start the planner refuses fails with the cause
``separation refused``. Its separation stage runs on the per-trial engine with the problem's contact model, the
trial's radial gain and its damping; from where the stage leaves the parts (at rest: the stage ran to its settle
time, ``docs/strategies.md``) the trial joins the group of its half planes. The plan of a group is the paper's
plan of the nominal problem with the group's half planes, so a trial's plan after the separation is the plan it
would have had starting there.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.judge import FAILURE_CAUSES, FailureCause, assembly_errors_batch
from fieldassembly.assembly.planning import AssemblyPlan, FieldGains, PlannerSettings, needs_separation, plan_assembly
from fieldassembly.assembly.planning.plan import StageKind
from fieldassembly.assembly.planning.policy import FeedbackSettings
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role
from fieldassembly.studies.montecarlo.batch import BatchResult, run_batch
from fieldassembly.studies.montecarlo.sampling import TrialSet, trial_problem

__all__ = ["AnywhereResult", "run_anywhere"]


@dataclass(frozen=True, eq=False)
class AnywhereResult:
    """A block of ``anywhere`` trials: the batch result, and which trials needed a separation stage.

    Attributes
    ----------
    batch : BatchResult
        Every trial's outcome, in the block's order (a refused separation: cause ``separation refused``; a separation
        that left a part over its line or overlapped the parts: ``half-plane violation``, ``overlap``).
    separated : (N,) bool
        The trials that needed a separation stage.
    separation_time : (N,) float
        How long their separation stage lasted (0 for the others).
    """

    batch: BatchResult
    separated: np.ndarray
    separation_time: np.ndarray


def _group_plan(problem: AssemblyProblem, settings: PlannerSettings, start: AssemblyProblem, cache: dict):
    """The nominal problem with the half planes of ``start`` (its positions, the nominal angles), and its plan."""
    key = (start.side_of(Role.INSERTING), start.side_of(Role.INSERTED))
    if key not in cache:
        poses = {r: problem.part(r).pose_from_centroid(start.part(r).centroid_world(start.pose(r)), problem.pose(r).theta)
                 for r in ROLES}
        nominal = problem.with_changes(inserting_pose=poses[Role.INSERTING], inserted_pose=poses[Role.INSERTED])
        cache[key] = (nominal, plan_assembly(nominal, settings))
    return cache[key]


def _separate(trial: AssemblyProblem, settings: PlannerSettings, trials: TrialSet, row: int):
    """Plan a trial from its own start and run its separation stages: ``(end poses, duration, cause)``, the poses
    None and ``cause`` the failure's where the planner refused (``separation refused``) or the run left a part over a
    stage's line (``half-plane violation``) or overlapped the parts (``overlap``)."""
    plan = plan_assembly(trial, settings)
    stages = []
    for stage in plan.stages:
        if stage.kind != StageKind.SEPARATION:
            break
        stages.append(stage)
    if not plan.feasible or not stages:
        return None, 0.0, FailureCause.SEPARATION
    gains = FieldGains(trials.gain_radial[row], trials.gain_curl[row], trials.gain_push[row], trials.push_angle[row])
    stages = tuple(s.with_fields({side: kind.perturbed(gains) for side, kind in s.fields.items()}) for s in stages)
    duration = float(sum(s.duration for s in stages))
    result = execute(trial, replace(plan, stages=stages, damping=float(trials.damping[row])))
    if result.overlap:
        return None, duration, FailureCause.OVERLAP
    if result.violations or needs_separation(trial.with_changes(
            inserting_pose=result.final_poses[Role.INSERTING], inserted_pose=result.final_poses[Role.INSERTED])):
        return None, duration, FailureCause.HALF_PLANE_VIOLATION
    return result.final_poses, duration, None


def run_anywhere(problem: AssemblyProblem, settings: PlannerSettings, trials: TrialSet,
                 feedback: FeedbackSettings | None = None, seed: int = 0) -> AnywhereResult:
    """Simulate a block of ``anywhere`` trials (module docstring).

    Parameters
    ----------
    problem : AssemblyProblem
        The nominal problem (its contact model, damping, parts and targets' rule).
    settings : PlannerSettings
    trials : TrialSet
        Drawn with ``initial_positions: anywhere``.
    feedback : FeedbackSettings, optional
        Run the paper's plan closed loop after the separation.
    seed : int
        The run's seed (for the closed loop's sensings).
    """
    n = len(trials)
    separated = np.zeros(n, dtype=bool)
    separation_time = np.zeros(n)
    refused = np.zeros(n, dtype=bool)
    cause = np.full(n, -1)
    centroid = {r: trials.centroid[r].copy() for r in ROLES}
    theta = {r: trials.theta[r].copy() for r in ROLES}
    for row in range(n):
        trial = trial_problem(problem, trials, row)
        if not needs_separation(trial):
            continue
        separated[row] = True
        ends, separation_time[row], failure = _separate(trial, settings, trials, row)
        if ends is None:
            refused[row] = True
            cause[row] = FAILURE_CAUSES.index(failure.value)
            continue
        for r in ROLES:
            centroid[r][row] = problem.part(r).centroid_world(ends[r])
            theta[r][row] = ends[r].theta
    moved = replace(trials, centroid=centroid, theta=theta)
    cache: dict = {}
    groups: dict = {}
    for row in np.flatnonzero(~refused):
        nominal, plan = _group_plan(problem, settings, trial_problem(problem, moved, int(row)), cache)
        groups.setdefault(id(plan), (nominal, plan, []))[2].append(int(row))
    parts = [(np.asarray(rows), run_batch(nominal, plan, _durations(moved.take(np.asarray(rows)), plan, problem,
                                                                    settings, cache), feedback=feedback, seed=seed))
             for nominal, plan, rows in groups.values()]
    return AnywhereResult(_merge(problem, moved, parts, cause), separated, separation_time)


def _durations(trials: TrialSet, plan: AssemblyPlan, problem: AssemblyProblem, settings: PlannerSettings,
               cache: dict) -> TrialSet:
    """The trials with each stage's duration the group plan's plus the trial's jitter on the nominal plan's stage of
    the same index (drawn by :func:`draw_trials` for the nominal plan), never below a tenth of it."""
    nominal_plan = cache.setdefault("nominal", plan_assembly(problem, settings))
    nominal = np.array([s.duration for s in nominal_plan.stages])
    jitter = trials.durations - nominal
    planned = np.array([s.duration for s in plan.stages])
    columns = np.zeros((len(trials), len(planned)))
    m = min(len(planned), jitter.shape[1])
    columns[:, :m] = jitter[:, :m]
    return replace(trials, durations=np.maximum(planned + columns, 0.1 * planned))


def _merge(problem: AssemblyProblem, trials: TrialSet, parts: list, cause: np.ndarray) -> BatchResult:
    """One BatchResult in the block's order from the groups' results; the other trials fail where their separation
    left them, with their ``cause``."""
    n = len(trials)
    poses = {r: np.column_stack([trials.centroid[r], trials.theta[r]]) for r in ROLES}
    final = {r: np.array([problem.part(r).pose_from_centroid(poses[r][i, :2], poses[r][i, 2]).as_array()
                          for i in range(n)]).reshape(n, 3) for r in ROLES}
    errors = assembly_errors_batch(problem, final[Role.INSERTING], final[Role.INSERTED])
    out = dict(index=trials.index.copy(), final_poses=final, push_start=final[Role.INSERTING].copy(),
               success=np.zeros(n, dtype=bool),
               cause=cause.copy(),
               violated=cause == FAILURE_CAUSES.index(FailureCause.HALF_PLANE_VIOLATION.value),
               overlapped=cause == FAILURE_CAUSES.index(FailureCause.OVERLAP.value), overlap_area=np.zeros(n),
               exact=np.zeros(n, dtype=bool), contact=np.zeros(n, dtype=bool), pair=np.zeros(n, dtype=int),
               penetration=np.zeros(n), first_contact=np.full(n, np.nan), corrections=np.zeros(n, dtype=int),
               correction_time=np.zeros(n))
    error_names = ("position", "orientation", "inserted_position", "inserted_orientation")
    error_values = {name: getattr(errors, name).copy() for name in error_names}
    for rows, res in parts:
        for r in ROLES:
            out["final_poses"][r][rows] = res.final_poses[r]
        for name in ("push_start", "success", "cause", "violated", "overlapped", "overlap_area", "exact", "contact",
                     "pair", "penetration", "first_contact", "corrections", "correction_time"):
            out[name][rows] = getattr(res, name)
        for name in error_names:
            error_values[name][rows] = getattr(res.errors, name)
    return BatchResult(errors=replace(errors, **error_values), **out)
