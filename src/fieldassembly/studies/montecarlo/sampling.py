"""The uncertainty model of a Monte Carlo run, its per-trial draws, and per-trial plans.

Conventions: ``docs/conventions.md``. Each trial's random draws come from a generator seeded by
``(seed, trial index)`` alone, so any trial can be reproduced on its own, in any chunk, on any
worker.

Sources of variation (all optional):

* initial positions, uniform over each part's allowed region of its half plane (the box of
  centroid positions that keep the part, at its angle, inside its half plane of the workspace), or
  ``anywhere``: both parts uniform over the whole workspace (each part's box of the workspace at its
  angle), drawn again while the two parts overlap (:func:`draw_anywhere`);
* the true initial angles, fixed at the scenario's or uniform on (-pi, pi];
* orientation sensing error, Gaussian or bounded (uniform);
* relative errors on the radial, curl and push magnitudes: the fields apply ``(1 + e)`` times what
  the plan asks for;
* a relative error on the damping k: the surface has ``k (1 + e)`` while the plan assumes k;
* timing jitter on the stage switches: each stage lasts its planned duration plus a draw.

The planner sees only the sensed angles, so each trial's curl magnitudes (and the rotation
stage's duration) are recomputed from that trial's sensed angles with the closed-form inverse
(eq. 15); everything else is the nominal plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from fieldassembly.assembly.planning import AssemblyPlan, FieldGains, StagePlan
from fieldassembly.assembly.planning.kinds import ActuatedKind
from fieldassembly.assembly.planning.policy import FeedbackSettings, PolicyRun
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role, allowed_centroids
from fieldassembly.errors import MonteCarloError

__all__ = [
    "ErrorModel",
    "MonteCarloSpec",
    "TrialSet",
    "draw_trials",
    "trial_stages",
    "trial_policy",
    "trial_plan",
    "trial_problem",
    "actuated_plan",
    "draw_anywhere",
    "INITIAL_POSITIONS",
    "ANYWHERE_DRAWS",
]

INITIAL_POSITIONS = ("uniform", "nominal", "anywhere")
"""The values of ``monte_carlo.initial_positions`` (``docs/scenario.md``)."""

ANYWHERE_DRAWS = 1000
"""How many times an ``anywhere`` trial draws its two positions before it gives up on a start without overlap."""


@dataclass(frozen=True)
class ErrorModel:
    """A zero-mean error: ``distribution`` is ``"gaussian"`` (scale = sigma) or ``"bounded"`` (uniform on ±scale)."""

    scale: float = 0.0
    distribution: str = "gaussian"

    def __post_init__(self) -> None:
        if self.distribution not in ("gaussian", "bounded"):
            raise MonteCarloError(f"distribution: expected 'gaussian' or 'bounded', got {self.distribution!r}")
        if not math.isfinite(self.scale) or self.scale < 0:
            raise MonteCarloError(f"scale: expected a finite number >= 0, got {self.scale!r}")

    def draw(self, rng: np.random.Generator, size=None):
        if self.distribution == "gaussian":
            return self.scale * rng.standard_normal(size)
        return self.scale * rng.uniform(-1.0, 1.0, size)


@dataclass(frozen=True)
class MonteCarloSpec:
    """All settings of a sweep's uncertainty model; see ``docs/scenario.md`` (``monte_carlo:``)."""

    trials: int = 1000
    seed: int = 0
    chunk_size: int = 500
    initial_positions: str = "uniform"
    initial_orientations: str = "fixed"
    sensing_error: ErrorModel = field(default_factory=ErrorModel)
    radial_error: ErrorModel = field(default_factory=ErrorModel)
    curl_error: ErrorModel = field(default_factory=ErrorModel)
    push_error: ErrorModel = field(default_factory=ErrorModel)
    damping_error: ErrorModel = field(default_factory=ErrorModel)
    timing_jitter: ErrorModel = field(default_factory=ErrorModel)
    actuator_pitch: float | None = None
    push_direction_error: ErrorModel = field(default_factory=ErrorModel)

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise MonteCarloError(f"monte_carlo.trials: expected an integer >= 1, got {self.trials!r}")
        if self.chunk_size < 1:
            raise MonteCarloError(f"monte_carlo.chunk_size: expected an integer >= 1, got {self.chunk_size!r}")
        if self.initial_positions not in INITIAL_POSITIONS:
            raise MonteCarloError(f"monte_carlo.initial_positions: expected one of {', '.join(INITIAL_POSITIONS)}, "
                                  f"got {self.initial_positions!r}")
        if self.initial_orientations not in ("fixed", "uniform"):
            raise MonteCarloError(f"monte_carlo.initial_orientations: expected 'fixed' or 'uniform', "
                                f"got {self.initial_orientations!r}")
        if self.actuator_pitch is not None and not (math.isfinite(self.actuator_pitch) and self.actuator_pitch > 0):
            raise MonteCarloError(f"monte_carlo.actuator_pitch: expected a number > 0, got {self.actuator_pitch!r}")
        if self.actuator_pitch is not None and self.initial_positions == "anywhere":
            raise MonteCarloError("monte_carlo.initial_positions: anywhere runs on ideal fields only; expected no "
                                  f"actuator_pitch with it, got {self.actuator_pitch!r}")

    @classmethod
    def from_section(cls, section: dict) -> "MonteCarloSpec":
        """The spec of a scenario's ``monte_carlo`` section, given as plain data (``docs/montecarlo.md``)."""
        fe = section.get("field_error", {})
        dist = fe.get("distribution", "gaussian")

        def error(key: str) -> ErrorModel:
            value = section.get(key, {})
            return ErrorModel(value.get("scale", 0.0), value.get("distribution", "gaussian"))

        return cls(trials=section.get("trials", 1000), seed=section.get("seed", 0),
                   chunk_size=section.get("chunk_size", 500),
                   initial_positions=section.get("initial_positions", "uniform"),
                   initial_orientations=section.get("initial_orientations", "fixed"),
                   sensing_error=error("sensing_error"),
                   radial_error=ErrorModel(fe.get("radial", 0.0), dist), curl_error=ErrorModel(fe.get("curl", 0.0), dist),
                   push_error=ErrorModel(fe.get("push", 0.0), dist), damping_error=error("damping_error"),
                   timing_jitter=error("timing_jitter"), actuator_pitch=section.get("actuator_pitch"),
                   push_direction_error=error("push_direction_error"))

    def with_value(self, name: str, value: float) -> "MonteCarloSpec":
        """A copy with one error scale (``sensing_sigma``, ``curl_error``, …) set, for sweeps."""
        key = {"sensing_sigma": "sensing_error"}.get(name, name)
        if key == "actuator_pitch":
            return replace(self, actuator_pitch=float(value) if value > 0 else None)
        if key not in {f.name for f in fields(self)} or not isinstance(getattr(self, key), ErrorModel):
            raise MonteCarloError(f"--grid: unknown parameter {name!r}")
        return replace(self, **{key: replace(getattr(self, key), scale=float(value))})


@dataclass(frozen=True, eq=False)
class TrialSet:
    """The draws of a block of trials, as arrays of length N (``durations`` is (N, stages))."""

    index: np.ndarray
    centroid: dict            # role -> (N, 2) initial centroid positions
    theta: dict               # role -> (N,) true initial angles
    sensed: dict              # role -> (N,) sensed initial angles
    gain_radial: np.ndarray
    gain_curl: np.ndarray
    gain_push: np.ndarray
    damping: np.ndarray
    durations: np.ndarray
    push_angle: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.push_angle is None:
            object.__setattr__(self, "push_angle", np.zeros(len(self.index)))

    def __len__(self) -> int:
        return len(self.index)

    def take(self, rows) -> "TrialSet":
        rows = np.asarray(rows)
        return TrialSet(self.index[rows], {r: v[rows] for r, v in self.centroid.items()},
                        {r: v[rows] for r, v in self.theta.items()}, {r: v[rows] for r, v in self.sensed.items()},
                        self.gain_radial[rows], self.gain_curl[rows], self.gain_push[rows], self.damping[rows],
                        self.durations[rows], self.push_angle[rows])


def draw_trials(problem: AssemblyProblem, plan: AssemblyPlan, spec: MonteCarloSpec, start: int, stop: int) -> TrialSet:
    """Draw trials ``start .. stop-1``; each from ``numpy.random.default_rng([seed, index])``."""
    n = stop - start
    n_stages = len(plan.stages)
    centroid = {r: np.empty((n, 2)) for r in ROLES}
    theta = {r: np.empty(n) for r in ROLES}
    sensed = {r: np.empty(n) for r in ROLES}
    gains = np.empty((n, 3))
    damping = np.empty(n)
    durations = np.empty((n, n_stages))
    push_angle = np.empty(n)
    nominal_durations = np.array([s.duration for s in plan.stages])
    ws = problem.workspace
    uniform, fixed_angle = spec.initial_positions == "uniform", spec.initial_orientations == "fixed"
    anywhere = spec.initial_positions == "anywhere"
    start_pose = {role: problem.pose(role) for role in ROLES}
    # a uniform position is drawn as rng.uniform(low, high) would draw it, low + (high - low) u, with u drawn here
    # and the box (which depends on the drawn angle) computed for every trial at once after the loop
    unit = {role: np.empty((n, 2)) for role in ROLES}
    for row, index in enumerate(range(start, stop)):
        rng = np.random.default_rng([spec.seed, index])
        for role in ROLES:
            th = start_pose[role].theta if fixed_angle else float(rng.uniform(-math.pi, math.pi))
            if uniform:
                unit[role][row] = rng.random(2)
            theta[role][row] = th
            sensed[role][row] = th + spec.sensing_error.draw(rng)
        if anywhere:
            placed = draw_anywhere(problem, {r: theta[r][row] for r in ROLES}, rng, index)
            for role in ROLES:
                centroid[role][row] = placed[role]
        gains[row] = 1.0 + np.array([spec.radial_error.draw(rng), spec.curl_error.draw(rng),
                                     spec.push_error.draw(rng)])
        damping[row] = problem.damping * (1.0 + spec.damping_error.draw(rng))
        durations[row] = np.maximum(nominal_durations + spec.timing_jitter.draw(rng, n_stages),
                                    0.1 * nominal_durations)
        # drawn last, so that the draws above are those of a run without it
        push_angle[row] = spec.push_direction_error.draw(rng)
    for role in ROLES:
        part = problem.part(role)
        if anywhere:
            continue
        if not uniform:
            centroid[role][:] = part.centroid_world(start_pose[role])
            continue
        bounds = ws.half_bounds(problem.side_of(role))
        if fixed_angle:
            xmin, xmax, ymin, ymax = allowed_centroids(part, start_pose[role].theta, bounds)
            low, high = np.array([xmin, ymin]), np.array([xmax, ymax])
        else:
            low, high = _allowed_boxes(part, theta[role], bounds)
        centroid[role][:] = low + (high - low) * unit[role]
    if np.any(damping <= 0) or np.any(gains <= 0):
        raise MonteCarloError("monte_carlo: an error draw made a damping or a field gain <= 0; use smaller scales")
    return TrialSet(np.arange(start, stop), centroid, theta, sensed, gains[:, 0], gains[:, 1], gains[:, 2],
                    damping, durations, push_angle)


def draw_anywhere(problem: AssemblyProblem, theta: dict, rng: np.random.Generator, index: int = 0) -> dict:
    """Both parts' centroids uniform over the workspace at their angles, drawn again while the parts overlap.

    Each centroid is uniform over the box that keeps its part, at its angle, inside the workspace; a pair
    that overlaps (GEOS area > 0) is rejected, so the start is uniform over the starts without overlap.

    Returns
    -------
    dict
        ``{Role: (2,) centroid}``.

    Raises
    ------
    MonteCarloError
        When :data:`ANYWHERE_DRAWS` draws all overlap (parts too large for the workspace).
    """
    ws = problem.workspace
    bounds = (-ws.width / 2, ws.width / 2, -ws.height / 2, ws.height / 2)
    boxes = {r: allowed_centroids(problem.part(r), float(theta[r]), bounds) for r in ROLES}
    for _ in range(ANYWHERE_DRAWS):
        placed = {}
        for r in ROLES:
            xmin, xmax, ymin, ymax = boxes[r]
            placed[r] = np.array([xmin, ymin]) + np.array([xmax - xmin, ymax - ymin]) * rng.random(2)
        polys = [problem.part(r).polygon_world(problem.part(r).pose_from_centroid(placed[r], float(theta[r])))
                 for r in ROLES]
        if polys[0].intersection(polys[1]).area <= 0.0:
            return placed
    raise MonteCarloError(f"monte_carlo.initial_positions: anywhere: trial {index} drew {ANYWHERE_DRAWS} starts "
                          "and the parts overlapped in every one; the parts are too large for the workspace")


def _allowed_boxes(part, theta: np.ndarray, bounds) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~fieldassembly.assembly.problem.allowed_centroids` for many angles: the boxes' low and high corners
    (N, 2)."""
    rel = part.vertices_local - part.centroid
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    x = cos * rel[:, 0] - sin * rel[:, 1]
    y = sin * rel[:, 0] + cos * rel[:, 1]
    xmin, xmax, ymin, ymax = bounds
    return (np.stack([xmin - x.min(axis=1), ymin - y.min(axis=1)], axis=-1),
            np.stack([xmax - x.max(axis=1), ymax - y.max(axis=1)], axis=-1))


def trial_stages(plan: AssemblyPlan, problem: AssemblyProblem, trials: TrialSet) -> list[StagePlan]:
    """Every trial's plan as a batch: the single source for the batch engine and :func:`trial_plan`.

    Each stage is re-planned from the trials' sensed angles by the stage planner that made it
    (``StagePlanner.replan``: the rotation's curls and settle time, eq. 15 inverted with the nominal
    damping); the fields then apply the trials' gains (``FieldKind.perturbed``); every stage lasts its
    jittered duration. The stages' per-trial values are (N,) arrays.
    """
    gains = FieldGains(trials.gain_radial, trials.gain_curl, trials.gain_push, trials.push_angle)
    out = []
    for s_index, stage in enumerate(plan.stages):
        drawn = trials.durations[:, s_index].copy()
        batch = stage if stage.planner is None else stage.planner.replan(stage, problem, plan, trials.sensed)
        if batch is stage:
            duration = drawn
        else:
            # the trial's jitter on the re-planned settle time, never below a tenth of it
            duration = np.maximum(batch.duration + drawn - stage.duration, 0.1 * batch.duration)
        out.append(batch.with_fields({side: kind.perturbed(gains) for side, kind in batch.fields.items()},
                                     duration=duration))
    return out


def trial_plan(plan: AssemblyPlan, problem: AssemblyProblem, trials: TrialSet, row: int,
               stages: list[StagePlan] | None = None) -> AssemblyPlan:
    """The plan trial ``row`` of ``trials`` executes (see :func:`trial_stages`), for the exact engine."""
    stages = stages if stages is not None else trial_stages(plan, problem, trials)
    return replace(plan, stages=tuple(stage.take(row) for stage in stages), damping=float(trials.damping[row]))


def trial_policy(plan: AssemblyPlan, problem: AssemblyProblem, trials: TrialSet, feedback: FeedbackSettings,
                 seed: int, stages: list[StagePlan] | None = None) -> PolicyRun:
    """The closed-loop policy of a block of trials: their stages (:func:`trial_stages`), their sensing errors (each
    trial's own generator, :meth:`FeedbackSettings.draw_errors`), their true gains and jitter."""
    stages = stages if stages is not None else trial_stages(plan, problem, trials)
    gains = FieldGains(trials.gain_radial, trials.gain_curl, trials.gain_push, trials.push_angle)
    jitter = trials.durations - np.array([s.duration for s in plan.stages])
    return PolicyRun(problem, plan, stages, feedback, feedback.draw_errors(plan, seed, trials.index), trials.sensed,
                     gains, jitter)


def actuated_plan(plan: AssemblyPlan, problem: AssemblyProblem, pitch: float) -> AssemblyPlan:
    """The plan with every half plane's field realized by a discrete actuator array of pitch ``pitch``.

    Each half plane gets its own array, its cells anchored on the dividing line so that none
    straddles it, covering the half plane of the workspace (rounded out to whole cells). The cells
    sample the continuous field at their centres (:class:`fieldassembly.physics.actuators.ActuatorArray`).
    """
    ws = problem.workspace
    nx = math.ceil(ws.width / 2 / pitch - 1e-9)
    ny = math.ceil(ws.height / 2 / pitch - 1e-9)
    extents = {"left": (-nx * pitch, 0.0, -ny * pitch, ny * pitch), "right": (0.0, nx * pitch, -ny * pitch, ny * pitch)}
    return replace(plan, stages=tuple(stage.with_fields({side: ActuatedKind(kind, pitch, extents[side])
                                                           for side, kind in stage.fields.items()})
                                      for stage in plan.stages))


def trial_problem(problem: AssemblyProblem, trials: TrialSet, row: int) -> AssemblyProblem:
    """The problem one trial starts from: its true initial poses and sensed angles (and, where the problem's own
    start has each part in its half plane, P1's half plane: a trial that starts anywhere is assembled from the same
    half planes as its scenario)."""
    poses = {r: problem.part(r).pose_from_centroid(trials.centroid[r][row], float(trials.theta[r][row]))
             for r in ROLES}
    return problem.with_changes(
        inserting_half=problem.inserting_half or problem.side_of(Role.INSERTING),
        inserting_pose=poses["inserting"], inserted_pose=poses["inserted"],
        inserting_sensed_theta=float(trials.sensed["inserting"][row]),
        inserted_sensed_theta=float(trials.sensed["inserted"][row]),
    )
