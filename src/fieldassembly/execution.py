"""Running a plan on both parts with the exact engine, and checking what happened.

Conventions: ``docs/conventions.md``. Each stage is simulated with :func:`fieldassembly.simulate_many`
on its own clock (t = 0 at the stage start), starting from the previous stage's end state, pose and
velocity. Each half plane's field acts only on its half plane; a part over the dividing line gets
the exact partial resultants.

Monitored: half-plane violations — a part over the dividing line when the stage does not allow it
(:attr:`~fieldassembly.planning.StagePlan.crossing_after`) — located exactly by the integrator's
events; overlaps between the parts (first time and area); each stage's end state; and the final pose
errors of the assembly, judged by :func:`fieldassembly.judge.judge`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fieldassembly.dynamics import STATE_SIZE, IntegratorSettings, MultiTrajectory, pose_from_state, simulate_many
from fieldassembly.errors import PlanningError
from fieldassembly.judge import AssemblyErrors, assembly_errors, judge
from fieldassembly.planning import AssemblyPlan, StagePlan
from fieldassembly.problem import ROLES, AssemblyProblem, Role

__all__ = [
    "HalfPlaneViolation",
    "FirstOverlap",
    "StageResult",
    "ExecutionResult",
    "execute",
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
class StageResult:
    """One simulated stage: its trajectory and the end poses and velocities."""

    name: str
    duration: float
    trajectory: MultiTrajectory
    end_poses: dict
    end_velocities: dict
    violations: tuple[HalfPlaneViolation, ...]


@dataclass(frozen=True, eq=False)
class ExecutionResult:
    """The outcome of running a plan.

    Attributes
    ----------
    stages : tuple of StageResult
    errors : AssemblyErrors
    success : bool
    failure : str or None
        A :class:`~fieldassembly.judge.FailureCause` value.
    overlap : FirstOverlap or None
    violations : tuple of HalfPlaneViolation
    warnings : tuple of str
    """

    stages: tuple[StageResult, ...]
    errors: AssemblyErrors
    success: bool
    failure: str | None
    overlap: FirstOverlap | None
    violations: tuple[HalfPlaneViolation, ...]
    warnings: tuple[str, ...]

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
            "warnings": list(self.warnings),
            "stages": [
                {"name": s.name, "duration": s.duration,
                 "end_poses": {str(k): v.as_array().tolist() for k, v in s.end_poses.items()},
                 "end_velocities": {str(k): list(map(float, v)) for k, v in s.end_velocities.items()},
                 "steps": int(len(s.trajectory.times))}
                for s in self.stages
            ],
        }


def line_depth_event(problem: AssemblyProblem, role: Role):
    """An integrator event: how far the part's shell reaches over the dividing line, minus a slack.

    ``g(t, y) = max over shell vertices of sign x - 1e-9 R`` for the part's state in the stacked
    vector ``y`` (sign +1 for a part that starts on the left), positive once some vertex is over
    the line. The slack is relative to the part's radius R, so the test is scale-free.
    """
    part = problem.part(role)
    sign = problem.side_of(role).sign
    verts = part.vertices_local - part.centroid
    slack = 1e-9 * part.radius
    lo = STATE_SIZE * role.index

    def depth(t: float, y: np.ndarray) -> float:
        s = y[lo:lo + STATE_SIZE]
        c, sn = np.cos(s[2]), np.sin(s[2])
        x = s[0] + c * verts[:, 0] - sn * verts[:, 1]
        return float((sign * x).max()) - slack

    depth.direction = 1.0
    return depth


def _depths(problem: AssemblyProblem, role: Role, traj: MultiTrajectory) -> np.ndarray:
    """The line depth (without the slack) at every recorded step."""
    part = problem.part(role)
    states = traj.trajectories[role.index].states
    verts = part.vertices_local - part.centroid
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    x = states[:, :1] + c[:, None] * verts[None, :, 0] - s[:, None] * verts[None, :, 1]
    return (problem.side_of(role).sign * x).max(axis=1)


def _violations(stage: StagePlan, traj: MultiTrajectory, problem: AssemblyProblem) -> list[HalfPlaneViolation]:
    """Half-plane violations of a stage, from the line-depth events and the recorded depths."""
    out = []
    for k, role in enumerate(ROLES):
        allow = stage.crossing_after if role is Role.INSERTING else None
        slack = 1e-9 * problem.part(role).radius
        depths = _depths(problem, role, traj)
        times = traj.times
        bad = depths > slack
        starts = [float(t) for t in traj.t_events[k]]
        if bad[0]:
            starts.insert(0, float(times[0]))
        if allow is not None:
            bad &= times < allow
            starts = [t for t in starts if t < allow]
        if starts:
            deepest = float(depths[bad].max()) if bad.any() else slack
            out.append(HalfPlaneViolation(stage.name, str(role), min(starts), deepest))
    return out


def execute(problem: AssemblyProblem, plan: AssemblyPlan, settings: IntegratorSettings | None = None,
            initial_poses: dict | None = None, progress=None) -> ExecutionResult:
    """Run a plan from the problem's true initial poses.

    Parameters
    ----------
    problem : AssemblyProblem
        Its true initial poses are the starting state (unless ``initial_poses`` is given).
    plan : AssemblyPlan
    settings : IntegratorSettings, optional
        Defaults carry ``overlap_tolerance`` from the problem's tolerance.
    initial_poses : dict, optional
        ``{Role: pose}`` to start from instead.
    progress : callable, optional
        Called as ``progress(stage_index, stage_name)`` before each stage.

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
    parts = [problem.part(r) for r in ROLES]
    events = [line_depth_event(problem, r) for r in ROLES]
    results = []
    overlap = None
    violations: list[HalfPlaneViolation] = []
    warnings: list[str] = []
    if not plan.feasible:
        warnings.append(f"the plan is not feasible: {plan.reason}")
    for index, stage in enumerate(plan.stages):
        if progress is not None:
            progress(index, stage.name)
        traj = simulate_many(parts, stage.world_field(), [poses[r] for r in ROLES], plan.damping, stage.duration,
                             velocities=[velocities[r] for r in ROLES], settings=settings, events=events)
        found = _violations(stage, traj, problem)
        violations.extend(found)
        if traj.overlapped and overlap is None:
            first = traj.first_overlap
            overlap = FirstOverlap(stage.name, first.first_time, first.max_area)
        end_states = [t.final_state for t in traj.trajectories]
        poses = {r: pose_from_state(p, s) for r, p, s in zip(ROLES, parts, end_states)}
        velocities = {r: s[3:].copy() for r, s in zip(ROLES, end_states)}
        results.append(StageResult(stage.name, stage.duration, traj, dict(poses),
                                   {r: v.copy() for r, v in velocities.items()}, tuple(found)))
    errors = assembly_errors(problem, poses)
    verdict = judge(problem, bool(violations), overlap is not None, errors.position, errors.orientation)
    success = bool(verdict.success)
    if violations and success:
        warnings.append("a part crossed the dividing line but the assembly still succeeded")
    for v in violations:
        warnings.append(f"{v.part} part over the dividing line in stage '{v.stage}' from t = {v.first_time:.4g} "
                        f"(depth {v.depth:.3g})")
    return ExecutionResult(tuple(results), errors, success, verdict.failure, overlap, tuple(violations),
                           tuple(warnings))
