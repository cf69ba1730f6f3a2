"""Closed loop: sense between the stages and correct, with the stage planners' own closed forms.

Conventions: ``docs/conventions.md``; the design and its numbers: ``docs/feedback.md``. A plan is run as a
**policy**: its stages in order, and after each sensing the rule that turns the sensed poses into the next
stage. Both engines drive the same policy, the exact engine one trial at a time (:func:`~fieldassembly.
assembly.execution.execute`) and the batch engine for many trials at once, so that a trial's corrections
are the same in either: a :class:`PolicyRun` holds the state of N trials as arrays and hands out batched
stages (per-trial values as (N,) arrays, a duration of 0 for a trial with nothing to correct).

What is sensed and corrected (``feedback.sense_after`` names the stages after which the parts are sensed):

* **after the centering**: the rotation is re-planned from the sensed angles (the curls of eq. 15) for a
  trial whose sensed angle differs from the one the plan was made from by more than the threshold;
* **during the rotation**: at its checkpoint (the curls' active phase over) the turn so far, which against the
  whole turn measures the surface's damping k (``RotationPlanner.measure``; a push gain measured at a checkpoint
  does not see k where the part moves on its inertia, and the push planners turn it into a whole-travel gain
  with it);
* **after the rotation**: a corrective curl for each part whose sensed angle error is above the threshold
  (P2 against its assembly angle, P1 against the assembly angle relative to P2's *sensed* angle), planned
  by :meth:`RotationPlanner.correct` with the curl gain measured on the turns so far, repeated up to
  ``max_corrections`` times;
* **after a push**: a corrective push, planned by :meth:`~fieldassembly.assembly.planning.push.PushPlanner.
  correct` with the push gain measured on the pushes so far: before the final push a lateral offset from
  the line through P1's sensed target is taken out; after a final push into a free-space target the
  remaining error, with a push confined to P1's approach corridor (P2 lies outside it); on a seat the dock
  already presses P1 home, and a sensed jam (P1 at rest more than the tolerance from its seat) is backed off with
  P2 held and seated again (``PushPlanner.correct``).

Every sensing draws its error from a per-trial table drawn once from the trial's own generator
(:meth:`FeedbackSettings.draw_errors`), so a trial's sensings do not depend on chunks, workers or backend.
With every error zero the sensed poses are the true ones, every deviation is the plan's own residual, below
the thresholds (``docs/feedback.md``), and the policy runs exactly the open-loop plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from fieldassembly.assembly.planning.kinds.base import FieldGains, _take
from fieldassembly.assembly.planning.plan import AssemblyPlan, StageKind, StagePlan
from fieldassembly.assembly.problem import ROLES, AssemblyProblem, Role
from fieldassembly.errors import PlanningError
from fieldassembly.geometry.pose import wrap_angles
from fieldassembly.validators import Bound, check_bounds

__all__ = [
    "SensingModel",
    "FeedbackSettings",
    "Thresholds",
    "SENSE_POINTS",
    "SENSING_STREAM",
    "MIN_GAIN_MOTION_SIGMAS",
    "GAIN_RANGE",
    "AIM_MISS_SIGMAS",
    "THRESHOLD_SIGMAS",
    "aim_lever_arm",
    "PolicyRun",
    "IssuedStage",
]

SENSE_POINTS = {"centering": (StageKind.CENTERING,), "rotation": (StageKind.ROTATION,),
                "push": (StageKind.VERTICAL_PUSH, StageKind.HORIZONTAL_PUSH)}
"""The names ``feedback.sense_after`` accepts, and the stage kinds after which each senses."""

SENSING_STREAM = 1
"""The third word of a trial's sensing generator ``default_rng([seed, trial, SENSING_STREAM])`` (the trial's
other draws use ``[seed, trial]``, so switching feedback on changes none of them)."""

THRESHOLD_SIGMAS = 3.0
"""A deviation is corrected when it exceeds this many standard deviations of the difference of two sensings
(``sqrt 2`` times the sensing error's: a relative pose is two sensings apart)..."""

THRESHOLD_CAP = 0.3
"""...but never more than this fraction of the tolerance: where the sensing is that coarse, a correction chases
the noise (it costs time, not accuracy: each leaves an error of the order of the sensing's)..."""

THRESHOLD_TOLERANCE = 0.2
"""...or this fraction of its tolerance, whichever is larger (twice the settle fraction, so that the plan's own
residual, below ``settle_fraction`` of the tolerance, is never corrected)."""

JUMP_FACTOR = 2.0
"""A part at rest sensed this many noise thresholds off its estimate has been moved."""

MIN_GAIN_MOTION_SIGMAS = 10.0
"""A stage's measured gain is used only when its commanded motion is this many sensing sigmas or more..."""

GAIN_RANGE = (0.5, 2.0)
"""...and only when it lies in this range: an array's gains are off by a few percent, so a part that travelled less
than half its commanded push, or against it, was stopped by something else (the other part, after a separation) and
its travel says nothing of the gain (dovetail started anywhere measured -1e-4 and asked for a push of -1.2e5)."""

AIM_MISS_SIGMAS = 3.29
"""A sensing averages frames until the predicted lateral error of the final push's aim is below the position
tolerance over this many of its standard deviations (a two-sided gaussian tail of 0.1 %)."""


def aim_lever_arm(problem: AssemblyProblem) -> float:
    """The lever arm of P2's angle estimate on P1's aim: the distance (length) from P2's centroid to P1's
    centroid when assembled, which an angle error of P2's estimate turns P1's target about."""
    local = problem.assembly.relative_pose.to_world(problem.inserting.centroid[None])[0]
    return float(np.hypot(*(local - np.asarray(problem.inserted.centroid, dtype=float))))


@dataclass(frozen=True)
class SensingModel:
    """The error of one sensing: added to each part's centroid (x and y) and angle.

    Parameters
    ----------
    distribution : {"gaussian", "bounded"}
        ``gaussian``: the scales are standard deviations; ``bounded``: uniform on ± the scales.
    position : float
        Scale of the centroid error (length), >= 0.
    orientation : float
        Scale of the angle error (rad), in [0, pi].
    """

    distribution: str = "gaussian"
    position: float = 0.0
    orientation: float = 0.0

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "distribution": Bound(str, choices=("gaussian", "bounded")),
        "position": Bound(float, 0.0),
        "orientation": Bound(float, 0.0, math.pi),
    }
    """The range of each setting (the scenario's ``feedback.sensing_error`` section is built from it)."""

    def __post_init__(self) -> None:
        check_bounds(self, "feedback.sensing_error", PlanningError)

    @property
    def sigmas(self) -> tuple[float, float]:
        """The standard deviations of the position and orientation errors (a bound ``b`` has ``b / sqrt 3``)."""
        f = 1.0 if self.distribution == "gaussian" else 1.0 / math.sqrt(3.0)
        return self.position * f, self.orientation * f

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` sensings of both parts: a (count, 2, 3) array of (dx, dy, dtheta) errors."""
        scale = np.array([self.position, self.position, self.orientation])
        unit = rng.standard_normal((count, 2, 3)) if self.distribution == "gaussian" else \
            rng.uniform(-1.0, 1.0, (count, 2, 3))
        return unit * scale


@dataclass(frozen=True)
class Thresholds:
    """Deviations above which the policy corrects: position (length) and orientation (rad); and ``aim`` (length),
    the deviation of a sensed target or start from the plan's above which a stage is re-aimed (a re-aimed stage
    costs nothing, so only the plan's own residual, below ``settle_fraction`` of the tolerance, is below it)."""

    position: float
    orientation: float
    aim: float
    noise_orientation: float = 0.0
    """The orientation threshold without the cap: a part whose own angle is not judged (P2) is turned only
    beyond the noise of its sensing."""
    noise_position: float = 0.0
    """The position threshold without the cap."""
    seat_orientation: float = 0.0
    """The orientation threshold of P1 relative to P2 before a seat: the floor alone (``PolicyRun.seated``)."""


@dataclass(frozen=True)
class FeedbackSettings:
    """A scenario's ``feedback`` section: when to sense, how well, and how often to correct.

    Parameters
    ----------
    sense_after : tuple of str
        Some of ``centering``, ``rotation``, ``push`` (default: all).
    sensing : SensingModel
    max_corrections : int
        Corrective stages after each sensed stage, in [0, 10].
    seed : int
        Seed of a single run's sensing generator (Monte Carlo trials use their own, from the run's seed).
    max_frames : int
        The most frames a sensing at a stage's end averages, in [1, 64] (:meth:`frames`; 1: one frame, each
        estimate the mean of the sensings since the part last moved).
    """

    sense_after: tuple[str, ...] = ("centering", "rotation", "push")
    sensing: SensingModel = field(default_factory=SensingModel)
    max_corrections: int = 3
    seed: int = 0
    max_frames: int = 8

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "max_corrections": Bound(int, 0, 10),
        "max_frames": Bound(int, 1, 64),
        "seed": Bound(int, 0, 2 ** 63, high_open=True),
    }
    """The range of the scalar settings (the scenario's ``feedback`` section is built from it)."""

    def __post_init__(self) -> None:
        names = tuple(self.sense_after)
        unknown = [n for n in names if n not in SENSE_POINTS]
        if unknown:
            raise PlanningError(f"feedback.sense_after: expected some of {', '.join(SENSE_POINTS)}, got "
                                f"{unknown[0]!r}")
        object.__setattr__(self, "sense_after", names)
        if not isinstance(self.sensing, SensingModel):
            raise PlanningError(f"feedback.sensing_error: expected a SensingModel, got {type(self.sensing).__name__}")
        check_bounds(self, "feedback", PlanningError)

    def senses_after(self, stage: StagePlan) -> bool:
        return any(stage.kind in SENSE_POINTS[name] for name in self.sense_after)

    def thresholds(self, problem: AssemblyProblem) -> Thresholds:
        """``max(min(THRESHOLD_SIGMAS sqrt(2) sigma, THRESHOLD_CAP tol), THRESHOLD_TOLERANCE tol)`` for position and
        orientation."""
        sp, so = self.sensing.sigmas
        tol = problem.tolerance
        spread = THRESHOLD_SIGMAS * math.sqrt(2.0)
        return Thresholds(max(min(spread * sp, THRESHOLD_CAP * tol.position), THRESHOLD_TOLERANCE * tol.position),
                          max(min(spread * so, THRESHOLD_CAP * tol.orientation), THRESHOLD_TOLERANCE * tol.orientation),
                          THRESHOLD_TOLERANCE * tol.position,
                          max(spread * so, THRESHOLD_TOLERANCE * tol.orientation),
                          max(spread * sp, THRESHOLD_TOLERANCE * tol.position),
                          THRESHOLD_TOLERANCE * tol.orientation)

    def sensing_points(self, plan: AssemblyPlan) -> int:
        """The most sensings of one trial: one after each stage and each correction."""
        return (len(plan.stages) + 1) * (self.max_corrections + 2)

    def sensings(self, plan: AssemblyPlan) -> int:
        """The rows of a trial's error table: the first frame of each sensing, then the further frames that bring
        each estimate to :meth:`frames` frames (at most ``max_frames - 1`` per sensing), last so that
        the first frames do not depend on them."""
        return self.sensing_points(plan) * self.max_frames

    def frames(self, problem: AssemblyProblem) -> int:
        """How many frames a sensing at a stage's end averages (each with its own error; the part is where the
        stage left it).

        The most exacting use of an estimate is the aim of the final push: P1 is aimed at its target relative to
        P2's estimate, and across the push its error per axis is ``s = sqrt((2 sigma_p^2 + L^2 sigma_o^2) / k)``
        for estimates of ``k`` frames each (P1's centroid, P2's centroid, and P2's angle times the lever arm
        ``L`` from P2's centroid to P1's assembled centroid, :func:`aim_lever_arm`). ``k`` is the least that
        brings ``s`` under ``tol / AIM_MISS_SIGMAS``, at most ``max_frames`` (``docs/feedback.md``); 0 without
        sensing errors.
        """
        sp, so = self.sensing.sigmas
        lever = aim_lever_arm(problem)
        variance = 2.0 * sp * sp + (lever * so) ** 2
        if variance == 0.0:
            return 0
        allowed = (problem.tolerance.position / AIM_MISS_SIGMAS) ** 2
        return int(min(self.max_frames, math.ceil(variance / allowed)))

    def draw_errors(self, plan: AssemblyPlan, seed: int, trials) -> np.ndarray:
        """The sensing errors of the trials ``trials`` (indices): (N, S, 2, 3), each from its own generator."""
        count = self.sensings(plan)
        out = np.empty((len(trials), count, 2, 3))
        for row, index in enumerate(trials):
            out[row] = self.sensing.draw(np.random.default_rng([seed, int(index), SENSING_STREAM]), count)
        return out


@dataclass(frozen=True, eq=False)
class IssuedStage:
    """A stage the policy hands to an engine.

    Attributes
    ----------
    stage : StagePlan
        Batched: its per-trial values are (N,) arrays, its duration (N,) (0 where a trial has nothing to do).
    plan_index : int
        The plan stage it is (or, for a correction, the plan stage it corrects).
    correction : int
        0 for the plan's own stage, 1, 2, ... for the corrections after it.
    """

    stage: StagePlan
    plan_index: int
    correction: int = 0

    @property
    def final_phase(self) -> bool:
        """Whether P1 may be in P2's half plane: the final push, or a correction after it."""
        return self.stage.crossing_after is not None


class PolicyRun:
    """The policy's state for N trials (see the module docstring) and the stages it issues.

    Parameters
    ----------
    problem, plan : the nominal problem and plan
    stages : list of StagePlan
        The plan's stages as the trials run them (batched: each trial's re-planned rotation, gains, jitter;
        :func:`~fieldassembly.studies.montecarlo.sampling.trial_stages`), or the plan's own for one run.
    settings : FeedbackSettings
    errors : (N, S, 2, 3) array
        The trials' sensing errors (:meth:`FeedbackSettings.draw_errors`).
    believed : dict
        ``{Role: (N,) angles}`` the plan was made from (the initial sensings).
    true_gains : FieldGains
        What the trials' arrays really apply (a corrective stage, planned for gain 1 over the measured gain,
        is perturbed by them as every stage is). The policy never reads them.
    jitter : (N, stages) array, optional
        The trials' timing jitter of each plan stage (added to a re-planned stage's duration).
    """

    def __init__(self, problem: AssemblyProblem, plan: AssemblyPlan, stages: list, settings: FeedbackSettings,
                 errors: np.ndarray, believed: dict, true_gains=None, jitter: np.ndarray | None = None):
        self.problem, self.plan, self.stages, self.settings = problem, plan, list(stages), settings
        errors = np.asarray(errors, dtype=float)
        first = settings.sensing_points(plan)
        if errors.ndim != 4 or errors.shape[1] != settings.sensings(plan):
            raise PlanningError(f"PolicyRun.errors: expected an (N, {settings.sensings(plan)}, 2, 3) table "
                                f"(FeedbackSettings.draw_errors), got shape {errors.shape}")
        # a sensing's first frame, then the frames that average a part at rest (FeedbackSettings.sensings)
        self.errors, self.frame_errors = errors[:, :first], errors[:, first:]
        self.n = n = len(self.errors)
        self.frame_count = settings.frames(problem)
        # whether the final push ends on a seat (its dock presses P1 home), where P1's angle relative to P2 is
        # corrected down to the floor of the threshold: meeting P2's face at an angle, P1 turns flush about the
        # contact and its centroid shifts across the push by about its half-width times the angle (1.24 times it
        # on rectangle_pair, measured), which friction then holds
        final = next((s for s in plan.stages if s.crossing_after is not None), None)
        push = None if final is None else final.fields.get(final.side_of(Role.INSERTING))
        self.seated = getattr(push, "dock", None) is not None
        self.frames_used = {r: np.zeros(n, dtype=int) for r in ROLES}
        self.true_gains = true_gains if true_gains is not None else FieldGains()
        self.jitter_table = np.zeros((n, len(plan.stages))) if jitter is None else np.asarray(jitter, dtype=float)
        self.thresholds = settings.thresholds(problem)
        self.used = np.zeros(n, dtype=int)
        self.samples = {r: np.zeros(n, dtype=int) for r in ROLES}
        self.residual = {r: np.zeros((n, 3)) for r in ROLES}
        self.residual_age = {r: np.zeros(n) for r in ROLES}
        self.active = np.ones(n, dtype=bool)
        self.looping = np.ones(n, dtype=bool)
        self.sensed: dict | None = None
        self.believed_angle = {r: np.asarray(believed[r], dtype=float) * np.ones(n) for r in ROLES}
        self.gain = {"curl": {r: np.ones(n) for r in ROLES}, "push": np.ones(n), "push_angle": np.zeros(n)}
        self.gain_weight = {"curl": {r: np.zeros(n) for r in ROLES}, "push": np.zeros(n), "push_angle": np.zeros(n)}
        # the damping k of each trial's surface, measured on the rotation (RotationPlanner.measure; the plan's until
        # a measurement stands out of its noise), and the angles at the rotation's start and checkpoint it uses
        self.damping = np.full(n, float(problem.damping))
        self.midway: dict = {}
        # the trials another engine has taken over (the batch engine's handed-over trials): never corrected here
        self.detached = np.zeros(n, dtype=bool)
        self.corrections = np.zeros(n, dtype=int)
        self.correction_time = np.zeros(n)
        self.log: list[dict] = []
        self.cache: dict = {}
        self._index = 0
        self._pending: IssuedStage | None = None
        self._correction = 0
        self._prepared = 0
        self._cut = np.zeros(n, dtype=bool)
        self._brake = None

    def detach(self, rows) -> None:
        """Leave the trials ``rows`` (indices) to another engine: they run no more corrections here (the batch
        engine hands a trial that nears contact to the exact engine, which goes on from a :meth:`take` of it)."""
        self.detached[np.asarray(rows, dtype=int)] = True

    @property
    def corrections_left(self) -> int:
        """How many more corrections the stage being corrected may have (``max_corrections`` per stage)."""
        return self.settings.max_corrections - self._correction

    def jitter(self, stage: StagePlan) -> np.ndarray:
        """Each trial's timing jitter of the plan stage being issued."""
        return self.jitter_table[:, self._index]

    def plan_index_of(self, stage: StagePlan) -> int:
        """The index in the plan of the stage being issued (or re-aimed)."""
        return self._index

    # -- sensing -------------------------------------------------------------------------------

    def _sense(self, true: dict, rows: np.ndarray, stage: StagePlan, within: bool = False) -> None:
        """Sense the trials ``rows`` (a mask): each adds its next row of its error table to its true pose.

        What the planners read (``self.sensed``) is each part's estimate: the mean of its sensings since the
        stage that last moved it (``FieldKind.moves``; a part at rest is sensed again and again, and the errors
        average out), the newest sensing alone for a part that has just moved; to a sensing at a stage's end, the
        motion the stage still leaves to come (``FieldKind.remaining``) is added. ``within``: a sensing inside the
        stage (its checkpoint), taken as it is.
        """
        used = self.used[rows]
        if used.size and used.max() >= self.errors.shape[1]:
            raise PlanningError(f"feedback: a trial's sensing budget ({self.errors.shape[1]}) is used up")
        e = self.errors[np.flatnonzero(rows), used]
        if self.sensed is None:
            self.sensed = {r: np.zeros((self.n, 3)) for r in ROLES}
        duration = np.asarray(stage.duration, dtype=float) * np.ones(self.n)
        # on a seat, where P1 may enter P2's half plane, contact moves P2 whatever its field: the dock presses it on
        # by the press depth, a jam by a few tolerances, less than a jump (t_slot: 1e-3). Elsewhere P2 is not
        # touched by design, and its estimate keeps every sensing since its last move (restarting it there cost
        # rectangle_in_slot 0.8 % of its trials at sigma 2e-4 and no gain error, and 1.06 -> 1.99 corrections)
        touching = self.seated and self.problem.contact is not None and stage.crossing_after is not None
        for r in ROLES:
            kind = stage.acting(r)
            moved = np.logical_or(kind.moves(), touching) * np.ones(self.n, dtype=bool)
            self.samples[r][rows & moved] = 0
            # what the stage that moved the part leaves to come, decaying as the part coasts (eq. 12)
            a = self.problem.damping / self.problem.part(r).density
            if within:
                ahead = 0.0
            else:
                self.residual_age[r][rows & ~moved] += duration[rows & ~moved]
                if (rows & moved).any():
                    left = kind.remaining(duration, a, self.problem.part(r).density)
                    left = np.zeros((self.n, 3)) if left is None else np.broadcast_to(left, (self.n, 3))
                    self.residual[r][rows & moved] = left[rows & moved]
                    self.residual_age[r][rows & moved] = 0.0
                ahead = self.residual[r][rows] * np.exp(-a * self.residual_age[r][rows])[:, None]
            raw = np.asarray(true[r], dtype=float)[rows] + e[:, r.index] + ahead
            old = self.sensed[r][rows]
            # a part at rest whose new sensing is off its estimate by more than twice the noise thresholds (six
            # standard deviations of a difference of sensings) was moved (by contact, say): its estimate starts again
            th = self.thresholds
            jump = (np.hypot(*(raw[:, :2] - old[:, :2]).T) > JUMP_FACTOR * th.noise_position) | \
                (np.abs(wrap_angles(raw[:, 2] - old[:, 2])) > JUMP_FACTOR * th.noise_orientation)
            samples = self.samples[r][rows]
            samples[jump] = 0
            self.samples[r][rows] = samples
            count = self.samples[r][rows] + 1
            first = (count == 1)[:, None]
            delta = raw - old
            delta[:, 2] = wrap_angles(delta[:, 2])
            self.sensed[r][rows] = np.where(first, raw, old + delta / count[:, None])
            self.samples[r][rows] = count
            if not within:
                self._add_frames(r, np.asarray(true[r], dtype=float)[rows], rows, ahead)
        self.used[rows] += 1

    def _add_frames(self, r: Role, true_rows: np.ndarray, rows: np.ndarray, ahead: np.ndarray) -> None:
        """Further frames of a sensing at a stage's end, until each estimate averages ``frame_count`` of them
        (:meth:`FeedbackSettings.frames`): the part lies where the stage left it, each frame adds its own
        error. A part's n-th frame is the n-th of the table's frame rows in its column, so its frames depend on
        its own history only."""
        index = np.flatnonzero(rows)
        width = self.frame_errors.shape[1]
        for _ in range(self.frame_count - 1):
            want = (self.samples[r][index] < self.frame_count) & (self.frames_used[r][index] < width)
            if not want.any():
                return
            chosen = index[want]
            raw = true_rows[want] + self.frame_errors[chosen, self.frames_used[r][chosen], r.index] + ahead[want]
            count = self.samples[r][chosen] + 1
            delta = raw - self.sensed[r][chosen]
            delta[:, 2] = wrap_angles(delta[:, 2])
            self.sensed[r][chosen] += delta / count[:, None]
            self.samples[r][chosen] = count
            self.frames_used[r][chosen] += 1

    # -- the stages ----------------------------------------------------------------------------

    def next_stage(self) -> IssuedStage | None:
        """The next stage to run (None: the policy is done).

        Every trial runs every plan stage. A correction is run by the trials still in their loop (``self.looping``):
        a trial leaves the loop when it needs no more correction or has had ``max_corrections``; it is then neither
        moved (duration 0) nor sensed until the next plan stage, so its corrections are the same whatever trials
        share its batch.
        """
        if self._pending is not None:
            return self._pending
        if self._index >= len(self.stages):
            return None
        index = self._index
        stage = self.stages[index]
        nominal = self.plan.stages[index]
        planner = nominal.planner
        if self.sensed is not None and planner is not None:
            if self._prepared < self.settings.max_corrections and self.looping.any():
                before = planner.prepare(nominal, self)
                issued = self._correction_stage(before, index, -(self._prepared + 1))
                if issued is not None:
                    self._prepared += 1
                    self._pending = issued
                    return issued
            stage = planner.reaim(stage, self)
        self.active = np.ones(self.n, dtype=bool)
        self._pending = IssuedStage(stage, index, 0)
        return self._pending

    def _correction_stage(self, stage: StagePlan | None, index: int, number: int) -> IssuedStage | None:
        """The correction for the trials in their loop that need one (duration > 0); the others leave the loop."""
        if stage is None:
            self.looping[:] = False
            return None
        duration = np.asarray(stage.duration, dtype=float) * np.ones(self.n)
        self.looping &= (duration > 0) & ~self.detached
        if not self.looping.any():
            return None
        duration = np.where(self.looping, duration, 0.0)
        self.active = self.looping.copy()
        self.corrections += self.looping
        self.correction_time += duration
        return IssuedStage(replace(stage, duration=duration), index, number)

    def checkpoint(self, issued: IssuedStage, true_there: dict) -> np.ndarray:
        """The true poses ``{Role: (N, 3)}`` at the stage's checkpoint: sense there and return the trials to cut
        (a mask); their stage ends at the checkpoint, and the planner's correction from there follows it."""
        nominal = self.plan.stages[issued.plan_index]
        planner = nominal.planner
        self._cut = np.zeros(self.n, dtype=bool)
        self._brake = None
        if planner is None or nominal.checkpoint is None or issued.correction != 0:
            return self._cut
        before = None if self.sensed is None else {r: v.copy() for r, v in self.sensed.items()}
        ran = np.ones(self.n, dtype=bool)
        self._sense(true_there, ran, issued.stage, within=True)
        self._record(IssuedStage(issued.stage, issued.plan_index, 0), true_there, ran, "checkpoint")
        decided = planner.checkpoint(nominal, before, self)
        if decided is not None:
            self._cut, self._brake = decided
        return self._cut

    def observe(self, issued: IssuedStage, true_end: dict) -> None:
        """The true end poses ``{Role: (N, 3)}`` (centroid, angle) of the stage just run: sense, plan what follows."""
        self._pending = None
        nominal = self.plan.stages[issued.plan_index]
        planner = nominal.planner
        ran = self.active
        if issued.correction >= 0 and not self.settings.senses_after(nominal):
            self._advance()
            return
        cut = self._cut if issued.correction == 0 else np.zeros(self.n, dtype=bool)
        self._cut = np.zeros(self.n, dtype=bool)
        # a trial cut at the checkpoint was sensed there, where its stage ended
        ran = ran & ~cut
        before = None if self.sensed is None else {r: v.copy() for r, v in self.sensed.items()}
        self._sense(true_end, ran, issued.stage)
        self._record(issued, true_end, ran)
        if planner is not None:
            self.active = ran
            planner.measure(issued.stage, before, self)
        if issued.correction < 0:
            # a correction before the stage: the next call prepares another one, or runs the stage
            return
        if issued.correction == 0:
            self.looping = np.ones(self.n, dtype=bool)
        correction = None
        if planner is not None and self._correction < self.settings.max_corrections:
            planned = planner.correct(nominal, self)
            if cut.any():
                brake = self._brake
                planned = brake if planned is None else planned.blend(brake, cut)
            correction = self._correction_stage(planned, issued.plan_index, self._correction + 1)
        if correction is None:
            self._advance()
            return
        self._correction += 1
        self._pending = correction

    def _record(self, issued: IssuedStage, true_end: dict, ran: np.ndarray, where: str = "end") -> None:
        self.log.append({"after": issued.stage.name, "at": where, "plan_index": issued.plan_index,
                         "correction": issued.correction, "rows": ran.copy(),
                         "sensed": {r: v.copy() for r, v in self.sensed.items()},
                         "averaged": {r: v.copy() for r, v in self.samples.items()},
                         "true": {r: np.asarray(v, dtype=float).copy() for r, v in true_end.items()}})

    def _advance(self) -> None:
        self._index += 1
        self._correction = 0
        self._prepared = 0
        self.looping = np.ones(self.n, dtype=bool)

    def take(self, rows) -> "PolicyRun":
        """The policy state of some trials (an index array), for the per-trial engine."""
        rows = np.atleast_1d(rows)
        out = object.__new__(PolicyRun)
        out.__dict__.update(self.__dict__)
        out.stages = [s.take(rows) for s in self.stages]
        out.errors = self.errors[rows]
        out.frame_errors = self.frame_errors[rows]
        out.frames_used = {r: v[rows].copy() for r, v in self.frames_used.items()}
        out.n = len(rows)
        out.used = self.used[rows].copy()
        out.samples = {r: v[rows].copy() for r, v in self.samples.items()}
        out.residual = {r: v[rows].copy() for r, v in self.residual.items()}
        out.residual_age = {r: v[rows].copy() for r, v in self.residual_age.items()}
        out.active = self.active[rows].copy()
        out.looping = self.looping[rows].copy()
        out.sensed = None if self.sensed is None else {r: v[rows].copy() for r, v in self.sensed.items()}
        out.believed_angle = {r: v[rows] for r, v in self.believed_angle.items()}
        out.gain = {"curl": {r: v[rows] for r, v in self.gain["curl"].items()}, "push": self.gain["push"][rows],
                    "push_angle": self.gain["push_angle"][rows]}
        out.gain_weight = {"curl": {r: v[rows] for r, v in self.gain_weight["curl"].items()},
                           "push": self.gain_weight["push"][rows], "push_angle": self.gain_weight["push_angle"][rows]}
        out.damping = self.damping[rows].copy()
        out.detached = self.detached[rows].copy()
        out.midway = {key: {r: v[rows].copy() for r, v in value.items()} for key, value in self.midway.items()}
        out.true_gains = _take(self.true_gains, rows)
        out.jitter_table = self.jitter_table[rows]
        out.cache = self.cache
        out.corrections = self.corrections[rows].copy()
        out.correction_time = self.correction_time[rows].copy()
        out.log = []
        out._cut = self._cut[rows]
        out._brake = None if self._brake is None else self._brake.take(rows)
        out._pending = None if self._pending is None else IssuedStage(self._pending.stage.take(rows),
                                                                       self._pending.plan_index,
                                                                       self._pending.correction)
        return out

    # -- what the planners ask -----------------------------------------------------------------

    def sensed_angle_error(self, role: Role, inserted_corrected=None) -> np.ndarray:
        """Each trial's sensed angle error of a part: against the assembly angle (P2), or against the assembly
        angle relative to where P2 will be (P1): P2's sensed angle, or its assembly angle for the trials in
        ``inserted_corrected`` (a mask: P2 is turned there in the same stage)."""
        targets = self.plan.targets
        if role is Role.INSERTED:
            return wrap_angles(targets[Role.INSERTED].theta - self.sensed[role][:, 2])
        inserted = self.sensed[Role.INSERTED][:, 2]
        if inserted_corrected is not None:
            inserted = np.where(inserted_corrected, targets[Role.INSERTED].theta, inserted)
        relative = self.problem.assembly.relative_pose.theta
        return wrap_angles(inserted + relative - self.sensed[role][:, 2])

    def sensed_inserting_target(self) -> np.ndarray:
        """Each trial's P1 target centroid (N, 2) relative to P2's sensed pose."""
        part2, part1 = self.problem.inserted, self.problem.inserting
        c2, th2 = self.sensed[Role.INSERTED][:, :2], self.sensed[Role.INSERTED][:, 2]
        cx2, cy2 = part2.centroid
        cos2, sin2 = np.cos(th2), np.sin(th2)
        origin2 = np.stack([c2[:, 0] - (cos2 * cx2 - sin2 * cy2), c2[:, 1] - (sin2 * cx2 + cos2 * cy2)], axis=-1)
        rel = self.problem.assembly.relative_pose
        local = rel.to_world(part1.centroid[None])[0]          # P1's centroid in P2's frame when assembled
        return origin2 + np.stack([cos2 * local[0] - sin2 * local[1], sin2 * local[0] + cos2 * local[1]], axis=-1)
