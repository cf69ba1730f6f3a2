"""The uncertainty model of a Monte Carlo run, its per-trial draws, and per-trial plans.

Conventions: ``docs/conventions.md``. Each trial's random draws come from a generator seeded by
``(seed, trial index)`` alone, so any trial can be reproduced on its own, in any chunk, on any
worker.

Sources of variation (all optional):

* initial positions, uniform over each part's allowed region of its half plane (the box of
  centroid positions that keep the part, at its angle, inside its half plane of the workspace);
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

from fieldassembly.assembly.planning import AssemblyPlan, HalfPlaneField
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, allowed_centroids
from fieldassembly.errors import MonteCarloError
from fieldassembly.geometry.pose import wrap_angles
from fieldassembly.physics import closed_form as cf

__all__ = [
    "ErrorModel",
    "MonteCarloSpec",
    "TrialSet",
    "StageArrays",
    "draw_trials",
    "stage_arrays",
    "trial_plan",
    "trial_problem",
    "actuated_plan",
]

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

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise MonteCarloError(f"monte_carlo.trials: expected an integer >= 1, got {self.trials!r}")
        if self.chunk_size < 1:
            raise MonteCarloError(f"monte_carlo.chunk_size: expected an integer >= 1, got {self.chunk_size!r}")
        if self.initial_positions not in ("uniform", "nominal"):
            raise MonteCarloError(f"monte_carlo.initial_positions: expected 'uniform' or 'nominal', "
                                f"got {self.initial_positions!r}")
        if self.initial_orientations not in ("fixed", "uniform"):
            raise MonteCarloError(f"monte_carlo.initial_orientations: expected 'fixed' or 'uniform', "
                                f"got {self.initial_orientations!r}")
        if self.actuator_pitch is not None and not (math.isfinite(self.actuator_pitch) and self.actuator_pitch > 0):
            raise MonteCarloError(f"monte_carlo.actuator_pitch: expected a number > 0, got {self.actuator_pitch!r}")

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
                   timing_jitter=error("timing_jitter"), actuator_pitch=section.get("actuator_pitch"))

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

    def __len__(self) -> int:
        return len(self.index)

    def take(self, rows) -> "TrialSet":
        rows = np.asarray(rows)
        return TrialSet(self.index[rows], {r: v[rows] for r, v in self.centroid.items()},
                        {r: v[rows] for r, v in self.theta.items()}, {r: v[rows] for r, v in self.sensed.items()},
                        self.gain_radial[rows], self.gain_curl[rows], self.gain_push[rows], self.damping[rows],
                        self.durations[rows])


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
    nominal_durations = np.array([s.duration for s in plan.stages])
    ws = problem.workspace
    for row, index in enumerate(range(start, stop)):
        rng = np.random.default_rng([spec.seed, index])
        for role in ROLES:
            part = problem.part(role)
            true_pose = problem.pose(role)
            th = true_pose.theta if spec.initial_orientations == "fixed" else float(rng.uniform(-math.pi, math.pi))
            if spec.initial_positions == "uniform":
                xmin, xmax, ymin, ymax = allowed_centroids(part, th, ws.half_bounds(problem.side_of(role)))
                centroid[role][row] = rng.uniform([xmin, ymin], [xmax, ymax])
            else:
                centroid[role][row] = part.centroid_world(true_pose)
            theta[role][row] = th
            sensed[role][row] = th + spec.sensing_error.draw(rng)
        gains[row] = 1.0 + np.array([spec.radial_error.draw(rng), spec.curl_error.draw(rng),
                                     spec.push_error.draw(rng)])
        damping[row] = problem.damping * (1.0 + spec.damping_error.draw(rng))
        durations[row] = np.maximum(nominal_durations + spec.timing_jitter.draw(rng, n_stages),
                                    0.1 * nominal_durations)
    if np.any(damping <= 0) or np.any(gains <= 0):
        raise MonteCarloError("monte_carlo: an error draw made a damping or a field gain <= 0; use smaller scales")
    return TrialSet(np.arange(start, stop), centroid, theta, sensed, gains[:, 0], gains[:, 1], gains[:, 2],
                    damping, durations)


@dataclass(frozen=True, eq=False)
class StageArrays:
    """One stage of the trials' plans as arrays: kind and parameters of each half plane's field."""

    name: str
    duration: np.ndarray                 # (N,)
    fields: dict                         # side -> (kind, {parameter: scalar or (N,) array})
    crossing_after: float | None = None  # as StagePlan.crossing_after


def stage_arrays(plan: AssemblyPlan, problem: AssemblyProblem, trials: TrialSet) -> list[StageArrays]:
    """Every trial's plan, as arrays: the single source for the batch engine and :func:`trial_plan`.

    Curls are re-planned from the trials' sensed angles (inverse of eq. 15 with the nominal
    damping) and so is the rotation stage's settle time; the fields then apply the trials' gains;
    every stage lasts its jittered duration.
    """
    tol = plan.settings.settle_fraction * problem.tolerance.orientation
    out = []
    for s_index, stage in enumerate(plan.stages):
        duration = trials.durations[:, s_index].copy()
        settle = np.zeros(len(trials))
        replanned = False
        sides = {}
        for side, hpf in stage.fields.items():
            p = dict(hpf.parameters)
            if "beta_r" in p:
                p["beta_r"] = p["beta_r"] * trials.gain_radial
            if hpf.kind.has_curl:
                role = next(r for r in ROLES if problem.side_of(r) == side)
                profile = cf.FadeOut(tau=p["tau"])
                turn = wrap_angles(plan.targets[role].theta - trials.sensed[role])
                planned = turn / cf.damping_reciprocal(plan.damping, profile)
                settle = np.maximum(settle, cf.first_order_settle_time(planned, problem.part(role).density,
                                                                       plan.damping, profile, tol))
                replanned = True
                p["turn"] = turn
                p["beta"] = planned * trials.gain_curl
            if "gamma" in p:
                p["gamma"] = p["gamma"] * trials.gain_push
            if "beta_dock" in p:
                p["beta_dock"] = p["beta_dock"] * trials.gain_radial
            sides[side] = (hpf.kind, p)
        if replanned:
            duration = np.maximum(settle + duration - stage.duration, 0.1 * settle)
        out.append(StageArrays(stage.name, duration, sides, stage.crossing_after))
    return out


def _row(value, row: int):
    """One trial's value of a parameter that is either shared (scalar, list) or per trial ((N,) array)."""
    return float(value[row]) if isinstance(value, np.ndarray) and value.ndim == 1 else value


def trial_plan(plan: AssemblyPlan, problem: AssemblyProblem, trials: TrialSet, row: int,
               arrays: list[StageArrays] | None = None) -> AssemblyPlan:
    """The plan trial ``row`` of ``trials`` executes (see :func:`stage_arrays`), for the exact engine."""
    arrays = arrays if arrays is not None else stage_arrays(plan, problem, trials)
    ws = problem.workspace
    stages = []
    for stage, spec in zip(plan.stages, arrays):
        new_fields = {side: HalfPlaneField.build(kind, {k: _row(v, row) for k, v in params.items()},
                                                 ws.region(side))
                      for side, (kind, params) in spec.fields.items()}
        stages.append(replace(stage, fields=new_fields, duration=float(spec.duration[row])))
    return replace(plan, stages=tuple(stages), damping=float(trials.damping[row]))


def actuated_plan(plan: AssemblyPlan, problem: AssemblyProblem, pitch: float) -> AssemblyPlan:
    """The plan with every half plane's field realized by a discrete actuator array of pitch ``pitch``.

    Each half plane gets its own array, its cells anchored on the dividing line so that none
    straddles it, covering the half plane of the workspace (rounded out to whole cells). The cells
    sample the continuous field at their centres (:class:`fieldassembly.physics.actuators.ActuatorArray`).
    """
    from fieldassembly.physics.actuators import ActuatorArray

    ws = problem.workspace
    nx = math.ceil(ws.width / 2 / pitch - 1e-9)
    ny = math.ceil(ws.height / 2 / pitch - 1e-9)
    extents = {"left": (-nx * pitch, 0.0, -ny * pitch, ny * pitch), "right": (0.0, nx * pitch, -ny * pitch, ny * pitch)}
    stages = []
    for stage in plan.stages:
        new = {side: hpf if hpf.field is None else
               HalfPlaneField(hpf.kind, ActuatorArray(hpf.field, pitch, extents[side]), hpf.parameters)
               for side, hpf in stage.fields.items()}
        stages.append(replace(stage, fields=new))
    return replace(plan, stages=tuple(stages))


def trial_problem(problem: AssemblyProblem, trials: TrialSet, row: int) -> AssemblyProblem:
    """The problem one trial starts from: its true initial poses and sensed angles."""
    poses = {r: problem.part(r).pose_from_centroid(trials.centroid[r][row], float(trials.theta[r][row]))
             for r in ROLES}
    return problem.with_changes(
        inserting_pose=poses["inserting"], inserted_pose=poses["inserted"],
        inserting_sensed_theta=float(trials.sensed["inserting"][row]),
        inserted_sensed_theta=float(trials.sensed["inserted"][row]),
    )
