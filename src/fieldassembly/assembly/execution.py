"""Running a plan on both parts with the exact engine, and checking what happened.

Conventions: ``docs/conventions.md``. Each stage is simulated with :func:`fieldassembly.simulate_many`
on its own clock (t = 0 at the stage start), starting from the previous stage's end state, pose and
velocity. Each half plane's field acts only on its half plane; a part over the dividing line gets
the exact partial resultants.

Monitored: half-plane violations — a part over the dividing line when the stage does not allow it
(:attr:`~fieldassembly.assembly.planning.StagePlan.crossing_after`) — located exactly by the integrator's
events; overlaps between the parts (first time and area); each stage's end state; and the final pose
errors of the assembly, judged by :func:`fieldassembly.assembly.judge.judge`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fieldassembly.assembly.judge import (
    CONTACT,
    NO_CONTACT,
    OPPOSING_CONTACT,
    AssemblyErrors,
    assembly_errors,
    contact_slop,
    judge,
)
from fieldassembly.assembly.planning import AssemblyPlan, StageKind, StagePlan
from fieldassembly.assembly.planning.policy import FeedbackSettings, PolicyRun
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role
from fieldassembly.errors import PlanningError
from fieldassembly.physics.contact.records import ContactPoint
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import (
    STATE_SIZE,
    IntegratorSettings,
    MultiTrajectory,
    pose_from_state,
    simulate_many,
)
from fieldassembly.physics.hybrid import HANDOVER_SLOPS, handover_margin
from fieldassembly.physics.hybrid import simulate_hybrid

__all__ = [
    "HalfPlaneViolation",
    "FirstOverlap",
    "ContactSummary",
    "StageResult",
    "ExecutionResult",
    "execute",
    "simulate_stage",
    "contact_settings_for",
    "final_contact_code",
    "line_depth_event",
]


@dataclass(frozen=True)
class HalfPlaneViolation:
    """A part over the dividing line when it must not be: when it started and how deep it went."""

    stage: str
    part: str
    first_time: float
    depth: float

    def to_dict(self) -> dict:
        return {"stage": self.stage, "part": str(self.part), "first_time": self.first_time, "depth": self.depth}


@dataclass(frozen=True)
class FirstOverlap:
    """The first overlap of the parts in a run: its stage, the time within the stage, the largest area."""

    stage: str
    time: float
    max_area: float

    def to_dict(self) -> dict:
        return {"stage": self.stage, "time": self.time, "max_area": self.max_area}


@dataclass(frozen=True, eq=False)
class ContactSummary:
    """The contacts of an execution with a contact model.

    Attributes
    ----------
    first_stage : str or None
        The stage of the first contact (None when the parts never touched).
    first_time : float or None
        Its time within that stage.
    max_penetration : float
        Deepest contact of the run (length).
    slop : float
        The contact engine's collision slop (length).
    pair : str
        The final state of the pair: ``free``, ``seated``, ``wedged`` or ``jammed``.
    final : tuple of ContactPoint
        The contacts at the end.
    impacts : tuple of ContactPoint
        The contact points that carried the largest impulses, with their times on their stage's clock.
    impact_stages : tuple of str
        The stage of each impact.
    engine_steps : int
        Steps the contact engine took.
    """

    first_stage: str | None
    first_time: float | None
    max_penetration: float
    slop: float
    pair: str
    final: tuple[ContactPoint, ...]
    impacts: tuple[ContactPoint, ...]
    impact_stages: tuple[str, ...]
    engine_steps: int

    def to_dict(self) -> dict:
        def point(p: ContactPoint) -> dict:
            return {"time": p.time, "point": p.point_world.tolist(), "normal": p.normal_world.tolist(),
                    "impulse": p.impulse, "depth": p.depth}

        return {"touched": self.first_stage is not None, "first_stage": self.first_stage,
                "first_time": self.first_time, "max_penetration": self.max_penetration, "slop": self.slop,
                "pair": self.pair, "engine_steps": self.engine_steps, "final": [point(p) for p in self.final],
                "impacts": [dict(point(p), stage=s) for p, s in zip(self.impacts, self.impact_stages)]}


@dataclass(frozen=True, eq=False)
class FeedbackSummary:
    """What the closed loop did in one run.

    Attributes
    ----------
    sensings : tuple of dict
        Each sensing: ``after`` (the stage), ``at`` (``end``, or ``checkpoint`` within it), ``correction`` (0: the
        plan's stage; k > 0: its k-th correction; k < 0: a correction before it), ``stage_index`` and ``time``
        (the stage among the run's stages and the time on its clock), and for each part its ``true`` pose and what
        the policy estimated from its sensings (``sensed``; centroid and angle) and how many frames that estimate
        averages (``averaged``: the frames of this sensing and of those since the part last moved).
    corrections : tuple of dict
        Each corrective stage run: ``name``, ``duration`` and its ``magnitudes``.
    correction_time : float
        The time the corrections took.
    total_time : float
        The run's total time, stages and corrections.
    """

    sensings: tuple
    corrections: tuple
    correction_time: float
    total_time: float
    correction_count: int = 0

    @classmethod
    def of(cls, policy: PolicyRun, results: list) -> "FeedbackSummary":
        sensings = tuple({"after": e["after"], "at": e["at"], "correction": e["correction"],
                          "stage_index": e.get("stage_index"), "time": e.get("time"),
                          "true": {str(r): np.asarray(v)[0].tolist() for r, v in e["true"].items()},
                          "sensed": {str(r): np.asarray(v)[0].tolist() for r, v in e["sensed"].items()},
                          "averaged": {str(r): int(np.asarray(v)[0]) for r, v in e["averaged"].items()}}
                         for e in policy.log if e["rows"][0])
        corrections = tuple({"name": r.name, "duration": r.duration, "magnitudes": r.magnitudes}
                            for r in results if r.correction)
        # the policy counts every correction of the trial (a trial handed over by the batch engine ran some
        # before this execution started)
        return cls(sensings, corrections, float(policy.correction_time[0]), float(sum(r.duration for r in results)),
                   int(policy.corrections[0]))

    def to_dict(self) -> dict:
        return {"sensings": list(self.sensings), "corrections": list(self.corrections),
                "correction_count": self.correction_count, "correction_time": self.correction_time,
                "total_time": self.total_time}


@dataclass(frozen=True, eq=False)
class StageResult:
    """One simulated stage: its trajectory, the end poses and velocities, and the stage that was run (``stage``:
    the plan's, or a closed loop's correction, ``correction`` True). ``duration`` is how long it ran on its clock:
    the plan's, or longer where a seated pair was followed until it had settled."""

    name: str
    duration: float
    trajectory: MultiTrajectory
    end_poses: dict
    end_velocities: dict
    violations: tuple[HalfPlaneViolation, ...]
    correction: bool = False
    magnitudes: dict | None = None
    stage: StagePlan | None = None


@dataclass(frozen=True, eq=False)
class ExecutionResult:
    """The outcome of running a plan.

    Attributes
    ----------
    stages : tuple of StageResult
    errors : AssemblyErrors
    success : bool
    failure : str or None
        A :class:`~fieldassembly.assembly.judge.FailureCause` value.
    overlap : FirstOverlap or None
    violations : tuple of HalfPlaneViolation
    warnings : tuple of str
    contact : ContactSummary or None
        With a contact model: the contacts, the deepest penetration and the pair's final state.
    """

    stages: tuple[StageResult, ...]
    errors: AssemblyErrors
    success: bool
    failure: str | None
    overlap: FirstOverlap | None
    violations: tuple[HalfPlaneViolation, ...]
    warnings: tuple[str, ...]
    contact: ContactSummary | None = None
    feedback: FeedbackSummary | None = None

    @property
    def final_poses(self) -> dict:
        return self.stages[-1].end_poses

    def to_dict(self) -> dict:
        return {
            "success": self.success,
            "failure": self.failure,
            "errors": self.errors.to_dict(),
            "overlap": None if self.overlap is None else self.overlap.to_dict(),
            "half_plane_violations": [v.to_dict() for v in self.violations],
            "contact": None if self.contact is None else self.contact.to_dict(),
            "feedback": None if self.feedback is None else self.feedback.to_dict(),
            "warnings": list(self.warnings),
            "stages": [
                {"name": s.name, "duration": s.duration,
                 "end_poses": {str(k): v.as_array().tolist() for k, v in s.end_poses.items()},
                 "end_velocities": {str(k): list(map(float, v)) for k, v in s.end_velocities.items()},
                 "steps": int(len(s.trajectory.times))}
                for s in self.stages
            ],
        }


def line_depth_event(problem: AssemblyProblem, role: Role, stage: StagePlan):
    """An integrator event: how far the part's shell reaches over the stage's dividing line, minus a slack.

    ``g(t, y) = max over shell vertices of sign (n · p - offset) - 1e-9 R`` for the part's state in the
    stacked vector ``y`` (sign +1 for a part in the stage's left half plane), positive once some vertex is
    over the line. The slack is relative to the part's radius R, so the test is scale-free.
    """
    part = problem.part(role)
    line, side = stage.line, stage.side_of(role)
    verts = part.vertices_local - part.centroid
    slack = 1e-9 * part.radius
    lo = STATE_SIZE * role.index

    def depth(t: float, y: np.ndarray) -> float:
        s = y[lo:lo + STATE_SIZE]
        c, sn = np.cos(s[2]), np.sin(s[2])
        points = np.stack([s[0] + c * verts[:, 0] - sn * verts[:, 1], s[1] + sn * verts[:, 0] + c * verts[:, 1]], -1)
        return float(line.depth(points, side)) - slack

    depth.direction = 1.0
    return depth


def _depths(problem: AssemblyProblem, role: Role, stage: StagePlan, traj: MultiTrajectory) -> np.ndarray:
    """The line depth (without the slack) at every recorded step."""
    part = problem.part(role)
    states = traj.trajectories[role.index].states
    verts = part.vertices_local - part.centroid
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    x = states[:, :1] + c[:, None] * verts[None, :, 0] - s[:, None] * verts[None, :, 1]
    y = states[:, 1:2] + s[:, None] * verts[None, :, 0] + c[:, None] * verts[None, :, 1]
    return stage.line.depth(np.stack([x, y], -1), stage.side_of(role))


def _violations(stage: StagePlan, traj: MultiTrajectory, problem: AssemblyProblem) -> list[HalfPlaneViolation]:
    """Half-plane violations of a stage, from the line-depth events and the recorded depths."""
    out = []
    for k, role in enumerate(ROLES):
        allow = stage.parts[role].crossing_after
        slack = 1e-9 * problem.part(role).radius
        depths = _depths(problem, role, stage, traj)
        times = traj.times
        bad = depths > slack
        starts = [float(t) for t in traj.t_events[k]]
        if bad[0]:
            starts.insert(0, float(times[0]))
        if allow is not None:
            bad &= times < allow
            starts = [t for t in starts if t < allow]
        if bad.any():
            # a crossing inside a contact-engine segment has no event: its first recorded step stands in
            starts.append(float(times[np.argmax(bad)]))
        if starts:
            deepest = float(depths[bad].max()) if bad.any() else slack
            out.append(HalfPlaneViolation(stage.name, str(role), min(starts), deepest))
    return out


def contact_settings_for(problem: AssemblyProblem) -> ContactSettings | None:
    """The problem's contact model with its slop no larger than a tenth of the position tolerance."""
    if problem.contact is None:
        return None
    fraction = contact_slop(problem) / min(problem.inserting.radius, problem.inserted.radius)
    if fraction == problem.contact.slop_fraction:
        return problem.contact
    return replace(problem.contact, slop_fraction=fraction)


def simulate_stage(problem: AssemblyProblem, stage: StagePlan, damping: float, poses: dict, velocities: dict,
                   settings: IntegratorSettings, events=(), t_start: float = 0.0) -> MultiTrajectory:
    """One stage on its own clock, from ``t_start`` to its end: the exact engine, or the hybrid one with the
    problem's contact model."""
    parts = [problem.part(r) for r in ROLES]
    common = dict(velocities=[velocities[r] for r in ROLES], settings=settings, events=events, t_start=t_start)
    contact = contact_settings_for(problem)
    duration = stage.duration - t_start
    if contact is None:
        return simulate_many(parts, stage.world_field(), [poses[r] for r in ROLES], damping, duration, **common)
    return simulate_hybrid(parts, stage.world_field(), [poses[r] for r in ROLES], damping, duration,
                           contact=contact, margin=contact_gap(problem), settle_drift=1e-2 * problem.tolerance.position,
                           settle_angle=1e-2 * problem.tolerance.orientation, **common)


def contact_gap(problem: AssemblyProblem) -> float:
    """Where the execution hands the parts to the contact engine: the distance between them (length).

    :data:`~fieldassembly.physics.hybrid.HANDOVER_SLOPS` collision slops (:func:`~fieldassembly.assembly.judge.contact_slop`),
    at most the hybrid engine's handover margin. The exact engines are exact up to contact, so the parts are
    handed over only as late as the contact engine needs to resolve the approach on its slop-sized steps; the
    batch engine hands its trials over at the same distance (:mod:`fieldassembly.studies.montecarlo.handover`),
    so that both continue from one state.
    """
    return min(handover_margin(problem.inserting, problem.inserted), HANDOVER_SLOPS * contact_slop(problem))


def _contact_summary(problem: AssemblyProblem, results: list[StageResult], pair: str) -> ContactSummary:
    first_stage = first_time = None
    impacts, stages, depth, steps, final = [], [], 0.0, 0, ()
    for result in results:
        report = result.trajectory.contact
        if report is None:
            continue
        steps += sum(r.steps for r in report.runs)
        depth = max(depth, report.max_penetration)
        if first_stage is None and report.first_contact_time is not None:
            first_stage, first_time = result.name, report.first_contact_time
        for p in report.largest_impacts():
            impacts.append(p)
            stages.append(result.name)
    last = results[-1].trajectory.contact
    if last is not None and last.final is not None:
        final = last.final.contacts
    order = np.argsort([-p.impulse for p in impacts])[:8]
    return ContactSummary(first_stage, first_time, depth, contact_slop(problem), pair, tuple(final),
                          tuple(impacts[i] for i in order), tuple(stages[i] for i in order), steps)


def final_contact_code(trajectory: MultiTrajectory) -> int:
    """:data:`~fieldassembly.assembly.judge.NO_CONTACT`, ``CONTACT`` or ``OPPOSING_CONTACT`` at the end of a run."""
    report = trajectory.contact
    if report is None or report.final is None or report.final.kind == "free":
        return NO_CONTACT
    return OPPOSING_CONTACT if report.final.opposing else CONTACT


def execute(problem: AssemblyProblem, plan: AssemblyPlan, settings: IntegratorSettings | None = None,
            initial_poses: dict | None = None, progress=None, start_stage: int = 0,
            initial_velocities: dict | None = None, start_time: float = 0.0,
            feedback: FeedbackSettings | None = None, policy: PolicyRun | None = None) -> ExecutionResult:
    """Run a plan from the problem's true initial poses.

    Parameters
    ----------
    problem : AssemblyProblem
        Its true initial poses are the starting state (unless ``initial_poses`` is given); with a
        contact model (``problem.contact``) contact between the parts is simulated
        (:func:`fieldassembly.physics.hybrid.simulate_hybrid`).
    plan : AssemblyPlan
    settings : IntegratorSettings, optional
        Defaults carry ``overlap_tolerance`` from the problem's tolerance.
    initial_poses : dict, optional
        ``{Role: pose}`` to start from instead.
    progress : callable, optional
        Called as ``progress(stage_index, stage_name)`` before each stage.
    start_stage : int
        Run the stages from this index on only, from ``initial_poses`` and ``initial_velocities`` (the
        batch engine hands a trial over this way when its parts near each other in the final push).
    initial_velocities : dict, optional
        ``{Role: (vx, vy, omega)}`` of the centroids at the start (default: at rest).
    start_time : float
        Where on the first stage's clock to start, in ``[0, duration)``.
    feedback : FeedbackSettings, optional
        Run the plan closed loop (:mod:`fieldassembly.assembly.planning.policy`): sense after the stages it
        names, each sensing's error drawn from ``default_rng([feedback.seed, 0, SENSING_STREAM])``, and correct.
    policy : PolicyRun, optional
        Go on with a policy already under way (one trial; the batch engine hands a closed-loop trial over
        this way): its pending stage is run from ``start_time``.

    Returns
    -------
    ExecutionResult
    """
    if isinstance(problem, AssemblyPlan) or not isinstance(plan, AssemblyPlan):
        raise PlanningError("execute: expected (problem, plan, settings) in that order "
                            f"(docs/conventions.md), got ({type(problem).__name__}, {type(plan).__name__})")
    settings = settings or IntegratorSettings(overlap_tolerance=problem.tolerance.overlap)
    poses = {Role(r): p for r, p in (initial_poses or {r: problem.pose(r) for r in ROLES}).items()}
    velocities = {r: np.zeros(3) for r in ROLES}
    if initial_velocities is not None:
        velocities.update({Role(r): np.asarray(v, dtype=float).reshape(3).copy() for r, v in initial_velocities.items()})
    if policy is None and feedback is not None:
        policy = PolicyRun(problem, plan, list(plan.stages), feedback,
                           feedback.draw_errors(plan, feedback.seed, [0]),
                           {r: np.array([problem.sensed_theta(r)]) for r in ROLES})
    runner = _StageRunner(problem, plan.damping, settings, poses, velocities, progress)
    if policy is not None:
        _run_policy(problem, policy, runner, float(start_time))
    else:
        if not 0 <= int(start_stage) < len(plan.stages):
            raise PlanningError(f"execute.start_stage: expected a stage index in [0, {len(plan.stages)}), got "
                                f"{start_stage!r}")
        first = plan.stages[int(start_stage)]
        if not 0.0 <= float(start_time) < first.duration:
            raise PlanningError(f"execute.start_time: expected a time in [0, {first.duration:.6g}) on the clock of "
                                f"stage {start_stage}, got {start_time!r}")
        for index, stage in enumerate(plan.stages[int(start_stage):]):
            runner.run(stage, float(start_time) if index == 0 else 0.0)
    return runner.result(plan, policy)


def _true_poses(problem: AssemblyProblem, poses: dict) -> dict:
    """``{Role: (1, 3)}`` centroid and angle of frame poses, as a policy senses them."""
    return {r: np.array([[*problem.part(r).centroid_world(poses[r]), poses[r].theta]]) for r in ROLES}


def _run_policy(problem: AssemblyProblem, policy: PolicyRun, runner: "_StageRunner", t_start: float) -> None:
    """Run a policy's stages for its one trial: at a stage's checkpoint the policy senses, and a trial it cuts there
    ends the stage at the checkpoint (the stage is run again to it, from the same state)."""
    def stamp(since: int, time: float | None) -> None:
        # the sensings just logged happened in the last stage run, at ``time`` on its clock (None: its end)
        index = len(runner.results) - 1
        for entry in policy.log[since:]:
            entry["stage_index"] = index
            entry["time"] = runner.results[index].duration if time is None and index >= 0 else time

    while (issued := policy.next_stage()) is not None:
        stage = issued.stage.take(0)
        checkpoint = stage.checkpoint if issued.correction == 0 else None
        if checkpoint is not None and t_start < checkpoint < float(stage.duration):
            start = runner.mark()
            runner.run(stage, t_start)
            there = runner.last_poses_at(checkpoint)
            logged = len(policy.log)
            if policy.checkpoint(issued, _true_poses(problem, there))[0]:
                runner.restore(start)
                runner.run(replace(stage, duration=checkpoint), t_start)
            stamp(logged, checkpoint)
        else:
            runner.run(stage, t_start)
        logged = len(policy.log)
        policy.observe(issued, _true_poses(problem, runner.poses))
        stamp(logged, None)
        t_start = 0.0


class _StageRunner:
    """Runs stages one after the other on the exact (or hybrid) engine and records what happened."""

    def __init__(self, problem, damping, settings, poses, velocities, progress):
        self.problem, self.damping, self.settings, self.progress = problem, damping, settings, progress
        self.poses, self.velocities = poses, velocities
        self.results: list[StageResult] = []
        self.violations: list[HalfPlaneViolation] = []
        self.overlap = None

    def mark(self) -> tuple:
        """The runner's state now, to :meth:`restore` (a stage cut at its checkpoint is run again)."""
        return (dict(self.poses), {r: v.copy() for r, v in self.velocities.items()}, len(self.results),
                len(self.violations), self.overlap)

    def restore(self, mark: tuple) -> None:
        poses, velocities, results, violations, overlap = mark
        self.poses, self.velocities, self.overlap = dict(poses), dict(velocities), overlap
        del self.results[results:]
        del self.violations[violations:]

    def last_poses_at(self, t: float) -> dict:
        """The frame poses at stage time ``t`` of the last stage run (its dense output)."""
        traj = self.results[-1].trajectory
        return {r: pose_from_state(self.problem.part(r), tr.state_at(t)) for r, tr in zip(ROLES, traj.trajectories)}

    def run(self, stage: StagePlan, t_start: float) -> dict:
        problem = self.problem
        if self.progress is not None:
            self.progress(len(self.results), stage.name)
        if float(stage.duration) <= t_start:
            if self.results or stage.kind == StageKind.CORRECTION:
                # a correction this trial does not need (the others of its batch do): nothing moves
                return self.poses
            # a plan stage resumed at its very end (the batch engine hands a trial over at its last sample): a
            # vanishing slice of it is run, so that the run has a stage and its end state on record
            stage = replace(stage, duration=t_start * (1.0 + 1e-12) + 1e-12)
        events = [line_depth_event(problem, r, stage) for r in ROLES]
        traj = simulate_stage(problem, stage, self.damping, self.poses, self.velocities, self.settings, events,
                              t_start)
        found = _violations(stage, traj, problem)
        self.violations.extend(found)
        if traj.overlapped and self.overlap is None:
            first = traj.first_overlap
            self.overlap = FirstOverlap(stage.name, first.first_time, first.max_area)
        end_states = [t.final_state for t in traj.trajectories]
        self.poses = {r: pose_from_state(problem.part(r), s) for r, s in zip(ROLES, end_states)}
        self.velocities = {r: s[3:].copy() for r, s in zip(ROLES, end_states)}
        # a seated pair still moving at the planned end is followed until it has settled (contact/seated.py): the
        # stage lasts until its trajectory ends
        duration = max(float(stage.duration), float(traj.times[-1]))
        self.results.append(StageResult(stage.name, duration, traj, dict(self.poses),
                                        {r: v.copy() for r, v in self.velocities.items()}, tuple(found),
                                        stage.kind == StageKind.CORRECTION,
                                        {k: float(np.asarray(v).reshape(-1)[0]) for k, v in stage.magnitudes.items()},
                                        stage))
        return self.poses

    def result(self, plan: AssemblyPlan, policy: PolicyRun | None) -> ExecutionResult:
        problem, results, violations = self.problem, self.results, self.violations
        warnings: list[str] = []
        if not plan.feasible:
            warnings.append(f"the plan is not feasible: {plan.reason}")
        errors = assembly_errors(problem, self.poses)
        penetration = max((r.trajectory.contact.max_penetration for r in results if r.trajectory.contact is not None),
                          default=0.0)
        verdict = judge(problem, bool(violations), self.overlap is not None, errors.position, errors.orientation,
                        penetration, final_contact_code(results[-1].trajectory) if results else NO_CONTACT,
                        errors.inserted_position)
        success = bool(verdict.success)
        contact = None if problem.contact is None else _contact_summary(problem, results, verdict.pair_state)
        if violations and success:
            warnings.append("a part crossed the dividing line but the assembly still succeeded")
        for v in violations:
            warnings.append(f"{v.part} part over the dividing line in stage '{v.stage}' from t = {v.first_time:.4g} "
                            f"(depth {v.depth:.3g})")
        loop = None if policy is None else FeedbackSummary.of(policy, results)
        return ExecutionResult(tuple(results), errors, success, verdict.failure, self.overlap, tuple(violations),
                               tuple(warnings), contact, loop)
