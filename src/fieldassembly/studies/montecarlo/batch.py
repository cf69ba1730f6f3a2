"""The batch engine: N trials of a full plan at once, both parts, all stages.

Conventions: ``docs/conventions.md``. The engine is exact, not a fixed-step approximation:

* While a part lies wholly inside its half plane, every field of the plan is affine there and its
  resultant is exact (docs/notes.md): the torque of a radial field or a push is zero, that of a curl is
  ``beta g(t) I_z / rho`` wherever the part is. The angle then follows the closed-form first-order
  response (eq. 12 and its generalization), and the centroid a linear ODE:

  - radial field or hold: a damped oscillator per axis (eq. 8, corrected in docs/notes.md), in closed form;
  - push: the closed-form FadeOut response along the push direction (eq. 17);
  - no field: free exponential decay;
  - curl (with or without the radial hold): with the offset as a complex number z = (x - ox) + i (y - oy),
    ``z'' = -a z' - (beta_r/rho) z + i (beta g(t)/rho) z`` (the off-centre drift of docs/notes.md). Only
    during the curl's short active phase is this integrated, by classical RK4 with 256 steps
    vectorized over trials (error far below 1e-12 for the offsets a centered part has); after
    it the closed-form oscillator takes over.

* Every stage is sampled along the closed forms to find parts crossing the dividing line. A trial
  in which a part comes near the line while a field acts — where the resultant would be a partial,
  straddling one — is run instead by the per-trial exact engine (:func:`fieldassembly.assembly.execution.execute`,
  which clips the part at the boundary), so straddling parts get the exact regional resultants too.
  Crossings while every field is off (the inserting part coasting home after the final push) need
  no resultant and stay in the batch.

* Overlaps can only happen once the inserting part has crossed into the other half plane; they are
  measured with shapely's vectorized intersection at samples of the final push.

Everything is vectorized with numpy over the trials of a chunk.
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass, replace

import numpy as np
import shapely

from fieldassembly.assembly.execution import contact_gap, execute, final_contact_code
from fieldassembly.assembly.judge import (
    FAILURE_CAUSES,
    NO_CONTACT,
    PAIR_STATES,
    AssemblyErrorsBatch,
    assembly_errors_batch,
    judge,
)
from fieldassembly.assembly.planning import AssemblyPlan, StagePlan
from fieldassembly.assembly.planning.kinds import Motion, NoField
from fieldassembly.assembly.planning.policy import FeedbackSettings, IssuedStage
from fieldassembly.assembly.problem import PAPER_LINE, ROLES, AssemblyProblem, DividingLine, Role, Side
from fieldassembly.geometry.polygons import convex_decomposition
from fieldassembly.physics import kernels
from fieldassembly.physics.hybrid import handover_margin
from fieldassembly.studies.montecarlo.handover import frame_poses, locate_handover
from fieldassembly.studies.montecarlo.sampling import (
    TrialSet,
    actuated_plan,
    trial_plan,
    trial_policy,
    trial_problem,
    trial_stages,
)

__all__ = ["BatchResult", "run_batch", "seen_from_target", "centroids_of", "SAMPLES"]

SAMPLES = 256
"""Samples of every stage along its closed forms (the curl's active phase adds its RK4 steps)."""


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Outcomes of a block of trials, as arrays of length N.

    Attributes
    ----------
    index : trial indices
    final_poses : role -> (N, 3) frame poses at the end of the plan
    push_start : (N, 3) P1's frame pose at the start of the final horizontal push
    errors : AssemblyErrorsBatch
        Final errors (see :func:`fieldassembly.assembly.judge.assembly_errors_batch`)
    success : (N,) bool
    cause : (N,) int, index into :data:`fieldassembly.assembly.execution.FAILURE_CAUSES` or -1
    violated, overlapped : (N,) bool
    overlap_area : (N,) largest overlap area seen
    exact : (N,) bool, True where a part neared the dividing line under a field, so the trial needs the
        exact per-trial engine (which ran it unless ``exact_fallback=False``)
    contact : (N,) bool, True where the contact engine ran (the parts came within the handover margin)
    pair : (N,) int, the pair's final state, index into :data:`fieldassembly.assembly.judge.PAIR_STATES`
    penetration : (N,) deepest contact (length; 0 without contact)
    first_contact : (N,) time of the first contact on the final push's clock (nan: none)
    corrections : (N,) int, the corrective stages a closed-loop trial ran (0 open loop)
    correction_time : (N,) the time they took
    """

    index: np.ndarray
    final_poses: dict
    push_start: np.ndarray
    errors: AssemblyErrorsBatch
    success: np.ndarray
    cause: np.ndarray
    violated: np.ndarray
    overlapped: np.ndarray
    overlap_area: np.ndarray
    exact: np.ndarray
    contact: np.ndarray
    pair: np.ndarray
    penetration: np.ndarray
    first_contact: np.ndarray
    corrections: np.ndarray = None
    correction_time: np.ndarray = None

    def __len__(self) -> int:
        return len(self.index)

    def failure_names(self) -> list[str | None]:
        return [None if c < 0 else FAILURE_CAUSES[c] for c in self.cause]

    def pair_names(self) -> list[str]:
        return [PAIR_STATES[int(c)] for c in self.pair]


class _PartState:
    """Centroid position/velocity and angle/rate of one part over N trials."""

    def __init__(self, c: np.ndarray, theta: np.ndarray):
        self.c = c.copy()
        self.v = np.zeros_like(c)
        self.th = theta.copy()
        self.om = np.zeros_like(theta)

    @classmethod
    def of(cls, state: "_PartState", rows: np.ndarray) -> "_PartState":
        out = cls(state.c[rows], state.th[rows])
        out.v, out.om = state.v[rows].copy(), state.om[rows].copy()
        return out

    def put(self, rows: np.ndarray, part: "_PartState") -> None:
        self.c[rows], self.v[rows], self.th[rows], self.om[rows] = part.c, part.v, part.th, part.om


@functools.lru_cache(maxsize=64)
def _hull_vertices(part) -> np.ndarray:
    """The vertices of the part's shell that are vertices of its convex hull, about the centroid, in ring order."""
    rel = part.vertices_local - part.centroid
    hull = shapely.convex_hull(shapely.MultiPoint(rel))
    corners = {tuple(p) for p in np.asarray(hull.exterior.coords)} if hull.geom_type == "Polygon" else set()
    keep = [i for i, p in enumerate(rel) if tuple(p) in corners]
    return rel[keep] if len(keep) >= 3 else rel


def _line_bound(part, side: Side, line: DividingLine, motion: Motion):
    """Depth of the shell over the dividing line at samples, and an upper bound between samples.

    Depth > 0 means some vertex is over the line. Between two samples the extreme distance departs from
    the chord by at most dt²/8 times its largest acceleration (estimated from the sampled rates and
    doubled for safety), plus the turn of the vertices, R |dtheta|. A trial whose centroid bound (centroid depth
    plus the radius) and its upper bound between samples stay below zero throughout is deep in its half plane and
    takes that bound as its depth (every test made on the depth, depth > 0, gives the same answer); the others are
    measured at their hull's extreme vertex (:func:`fieldassembly.physics.kernels.line_bound`).
    """
    line_floats = None if line == PAPER_LINE else (float(line.normal[0]), float(line.normal[1]), float(line.offset))
    return kernels.line_bound(motion.t, motion.c, motion.v, motion.th, motion.om, _hull_vertices(part), part.radius,
                              side.sign, side is Side.LEFT, line_floats)


def _side_dependent(stage: StagePlan, t: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """Whether any field of the stage acts in a way that depends on the half plane at times t (of the trials
    ``rows`` of the stage's batch, when t holds only those)."""
    out = np.zeros(t.shape, dtype=bool)
    for kind in stage.fields.values():
        out |= (kind if rows is None else kind.take(rows)).side_dependent(t)
    return out


@functools.lru_cache(maxsize=64)
def _convex_pieces(part) -> tuple[np.ndarray, ...]:
    """The part's polygon (holes cut out) as convex pieces in its own frame."""
    return tuple(convex_decomposition(shapely.Polygon(part.vertices_local, list(part.holes_local))))


def _overlap_areas(part1, part2, poses1: np.ndarray, poses2: np.ndarray) -> np.ndarray:
    """Overlap areas of part1 and part2 at K pairs of frame poses (K, 3), vectorized.

    P1 is placed in P2's own frame, where P2 is a fixed set of convex pieces; bounding boxes leave the samples
    that may overlap, and P1's rings clipped by each piece (:func:`fieldassembly.physics.kernels.overlap_areas`)
    give their areas.
    """
    rel_theta = poses1[:, 2] - poses2[:, 2]
    d = poses1[:, :2] - poses2[:, :2]
    cos2, sin2 = np.cos(poses2[:, 2]), np.sin(poses2[:, 2])
    rel = np.stack([cos2 * d[:, 0] + sin2 * d[:, 1], -sin2 * d[:, 0] + cos2 * d[:, 1], rel_theta], axis=-1)
    xmin, ymin = part2.vertices_local.min(axis=0)
    xmax, ymax = part2.vertices_local.max(axis=0)
    v = part1.vertices_local
    cos, sin = np.cos(rel[:, 2])[:, None], np.sin(rel[:, 2])[:, None]
    x = rel[:, :1] + cos * v[:, 0] - sin * v[:, 1]
    y = rel[:, 1:2] + sin * v[:, 0] + cos * v[:, 1]
    areas = np.zeros(len(rel))
    cand = np.flatnonzero((x.max(1) > xmin) & (x.min(1) < xmax) & (y.max(1) > ymin) & (y.min(1) < ymax))
    if cand.size:
        areas[cand] = kernels.overlap_areas([part1.vertices_local, *part1.holes_local], _convex_pieces(part2),
                                            rel[cand])
    return areas


def centroids_of(part, poses: np.ndarray) -> np.ndarray:
    """World centroids (N, 2) of a part at (N, 3) frame poses."""
    cx, cy = part.centroid
    cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.stack([poses[:, 0] + cos * cx - sin * cy, poses[:, 1] + sin * cx + cos * cy], axis=-1)


def seen_from_target(plan: AssemblyPlan, c1: np.ndarray, c2: np.ndarray, th2: np.ndarray, part2,
                      frames: bool = False) -> np.ndarray:
    """P1 centroids (N, M, 2) as P2 sees them, placed in the world with P2 at its assembled pose.

    ``c2, th2`` are P2's centroid and angle at the same samples (or its frame origin with
    ``frames=True``).
    """
    target = plan.targets["inserted"]
    cos, sin = np.cos(th2), np.sin(th2)
    if frames:
        origin = c2
    else:
        cx, cy = part2.centroid
        origin = np.stack([c2[..., 0] - (cos * cx - sin * cy), c2[..., 1] - (sin * cx + cos * cy)], axis=-1)
    d = c1 - origin
    local = np.stack([cos * d[..., 0] + sin * d[..., 1], -sin * d[..., 0] + cos * d[..., 1]], axis=-1)
    return target.to_world(local)


def _exit_context(parts: dict, plan: AssemblyPlan) -> dict:
    """What ``FieldKind.closed_form_exits`` reads: the targets, the parts' radii, P2's target centroid."""
    return {"targets": plan.targets, "radius": parts["inserting"].radius, "other_radius": parts["inserted"].radius,
            "other_target_centroid": parts["inserted"].centroid_world(plan.targets["inserted"])}


class _Sweep:
    """One block of trials swept through the plan's stages along the closed forms (see :func:`run_batch`)."""

    def __init__(self, problem: AssemblyProblem, plan: AssemblyPlan, trials: TrialSet, force_exact: bool,
                 feedback: FeedbackSettings | None = None, seed: int = 0):
        self.problem, self.plan, self.trials = problem, plan, trials
        self.n = n = len(trials)
        self.stages = trial_stages(plan, problem, trials)
        self.parts = {r: problem.part(r) for r in ROLES}
        self.rho = {r: self.parts[r].density for r in ROLES}
        self.a = {r: trials.damping / self.rho[r] for r in ROLES}
        self.states = {r: _PartState(trials.centroid[r], trials.theta[r]) for r in ROLES}
        self.needs_exact = np.full(n, bool(force_exact))
        self.violated = np.zeros(n, dtype=bool)
        self.overlap_area = np.zeros(n)
        self.push_start = np.zeros((n, 3))
        self.tol_overlap = problem.tolerance.overlap * min(self.parts[r].area for r in ROLES)
        self.contact = problem.contact is not None
        self.handover = np.zeros(n, dtype=bool)
        self.margin = handover_margin(*(self.parts[r] for r in ROLES))
        self.hand_gap = contact_gap(problem) if self.contact else None
        self.final_push = plan.final_push_index
        self.final_starts = {r: [np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n), np.zeros(n)] for r in ROLES}
        self.hand_time = np.zeros(n)
        self.hand_policy: dict[int, tuple] = {}
        self.row_of = np.arange(n)
        self.policy = None if feedback is None else trial_policy(plan, problem, trials, feedback, seed, self.stages)
        self.initial_policy = None if self.policy is None else self.policy.take(np.arange(n))

    def _issued(self):
        """The stages to run: the plan's, or the policy's (each observed once it has run)."""
        if self.policy is None:
            for index, stage in enumerate(self.stages):
                yield IssuedStage(stage, index)
            return
        while (issued := self.policy.next_stage()) is not None:
            yield issued
            true = {r: np.column_stack([self.states[r].c, self.states[r].th]) for r in ROLES}
            self.policy.observe(issued, true)

    def run(self) -> None:
        for issued in self._issued():
            stage = issued.stage
            if issued.plan_index == self.final_push and issued.correction == 0:
                st = self.states[Role.INSERTING]
                self.push_start = frame_poses(self.parts[Role.INSERTING], st.c, st.th)
            if self.policy is not None and stage.checkpoint is not None and issued.correction == 0:
                stage = self._checkpoint(issued)
            moving = np.flatnonzero(np.asarray(stage.duration, dtype=float) * np.ones(self.n) > 0)
            if moving.size == self.n:
                self._stage(issued, stage)
            elif moving.size:
                # a correction: only the trials that run it move; the others keep their state
                with self._narrowed(moving):
                    self._stage(issued, stage.take(moving))

    def _stage(self, issued: IssuedStage, stage: StagePlan) -> None:
        samples, starts = self._advance(stage)
        final = issued.final_phase
        over = {r: self._check_line(stage, r, samples[r], starts[r], final, samples) for r in ROLES}
        if final and self.contact:
            self._locate_handover(stage, samples, starts, over)
        else:
            for r in ROLES:
                self.violated |= np.any(over[r], axis=1)
            if final:
                self._check_closed_form(stage, samples)

    _PER_TRIAL = ("needs_exact", "violated", "overlap_area", "handover", "hand_time", "row_of")

    @contextlib.contextmanager
    def _narrowed(self, rows: np.ndarray):
        """The sweep's per-trial state narrowed to ``rows`` for one stage, and written back after it."""
        saved = {name: getattr(self, name) for name in self._PER_TRIAL}
        states, a, n, starts = self.states, self.a, self.n, self.final_starts
        self.states = {r: _PartState.of(st, rows) for r, st in states.items()}
        self.a = {r: v[rows] for r, v in a.items()}
        self.final_starts = {r: [x[rows].copy() for x in v] for r, v in starts.items()}
        for name, value in saved.items():
            setattr(self, name, value[rows].copy())
        self.n = len(rows)
        try:
            yield
        finally:
            for name, value in saved.items():
                value[rows] = getattr(self, name)
                setattr(self, name, value)
            for r, st in states.items():
                st.put(rows, self.states[r])
            for r, v in starts.items():
                for full, part in zip(v, self.final_starts[r]):
                    full[rows] = part
            self.states, self.a, self.n, self.final_starts = states, a, n, starts

    def _checkpoint(self, issued: IssuedStage) -> StagePlan:
        """The parts' closed-form poses at the stage's checkpoint go to the policy; the trials it cuts there end
        the stage at the checkpoint (their duration becomes it)."""
        stage, t_c = issued.stage, float(issued.stage.checkpoint)
        there = {}
        for role in ROLES:
            st, kind = self.states[role], stage.acting(role)
            a, rho = self.a[role], self.rho[role]
            t = np.full((self.n, 1), t_c)
            moved = kind.translation(st.c, st.v, a, rho, t)
            if moved is not None:
                th, _ = kind.angle_response(st.th, st.om, a, rho, t)
                there[role] = np.column_stack([moved[0][:, 0], th[:, 0]])
                continue
            # no closed form at an arbitrary time (a curl's off-centre drift): its samples up to the checkpoint
            motion = kind.samples(st.c, st.v, st.th, st.om, a, rho, np.full(self.n, t_c), 2)
            if motion is None:
                return stage
            there[role] = np.column_stack([motion.c[:, -1], motion.th[:, -1]])
        cut = self.policy.checkpoint(issued, there)
        if not cut.any():
            return stage
        return replace(stage, duration=np.where(cut, t_c, stage.duration))

    def _advance(self, stage: StagePlan):
        """Every part's closed-form samples over the stage, and the state at its end."""
        samples, starts = {}, {}
        for role in ROLES:
            st = self.states[role]
            starts[role] = (st.c.copy(), st.v.copy(), st.th.copy(), st.om.copy())
            kind = stage.acting(role)
            motion = kind.samples(st.c, st.v, st.th, st.om, self.a[role], self.rho[role], stage.duration, SAMPLES)
            if motion is None:
                # no closed form (an actuator array, or a kind without one): the exact engine runs these trials
                self.needs_exact[:] = True
                motion = NoField().samples(st.c, st.v, st.th, st.om, self.a[role], self.rho[role], stage.duration,
                                           SAMPLES)
            samples[role] = motion
            st.c, st.v, st.th, st.om = (motion.c[:, -1].copy(), motion.v[:, -1].copy(), motion.th[:, -1].copy(),
                                        motion.om[:, -1].copy())
        return samples, starts

    def _check_line(self, stage: StagePlan, role: Role, motion: Motion, start, final: bool, samples) -> np.ndarray:
        """Flag trials whose part nears the dividing line under a side-dependent field; return the samples over
        the line where the stage does not allow it (for P1 without contact, measure the overlaps)."""
        part, side, line = self.parts[role], stage.side_of(role), stage.line
        depth, upper = _line_bound(part, side, line, motion)
        near = np.concatenate([upper > 0, depth[:, -1:] > 0], axis=1)
        flagged = np.flatnonzero(np.any(near & _side_dependent(stage, motion.t), axis=1))
        kind = stage.acting(role)
        if flagged.size:
            flagged = self._refine(stage, role, kind, flagged, start)
        self.needs_exact[flagged] = True
        over = depth > 1e-9 * max(1.0, part.radius)
        allow = stage.parts[role].crossing_after
        if allow is not None:
            over &= motion.t < allow
        if role is Role.INSERTING and final and not self.contact:
            self._measure_overlaps(motion, depth, samples[Role.INSERTED])
        return over

    def _refine(self, stage: StagePlan, role: Role, kind, flagged: np.ndarray, start) -> np.ndarray:
        """Re-evaluate the closed forms of the flagged trials on finer grids; keep those still near the line."""
        part, side, line = self.parts[role], stage.side_of(role), stage.line
        c0, v0, th0, om0 = (x[flagged] for x in start)
        kr, ar = kind.take(flagged), self.a[role][flagged]
        T = stage.duration
        for m in (SAMPLES * 16, SAMPLES * 128):
            t_f = T[flagged, None] * np.linspace(0.0, 1.0, m)[None, :]
            moved = kr.translation(c0, v0, ar, self.rho[role], t_f)
            if moved is None:
                return flagged
            th_f, om_f = kr.angle_response(th0, om0, ar, self.rho[role], t_f)
            d_f, u_f = _line_bound(part, side, line, Motion(t_f, moved[0], moved[1], th_f, om_f))
            near_f = np.concatenate([u_f > 0, d_f[:, -1:] > 0], axis=1)
            keep = np.any(near_f & _side_dependent(stage, t_f, flagged), axis=1)
            flagged, c0, v0, th0, om0, ar = (x[keep] for x in (flagged, c0, v0, th0, om0, ar))
            kr = kr.take(np.flatnonzero(keep))
            if not flagged.size:
                break
        return flagged

    def _measure_overlaps(self, motion: Motion, depth: np.ndarray, other: Motion) -> None:
        """P1 over the line in the final push, without contact: the overlap areas with P2 at moved samples.

        The overlap can only change where the part has moved: keep the samples that are a hundredth of its
        radius (or a milliradian) past the last kept one, and the end.
        """
        p1, p2 = self.parts[Role.INSERTING], self.parts[Role.INSERTED]
        crossed = depth > 0.0
        crossed &= kernels.moved_mask(motion.c, motion.th, 0.01 * p1.radius, 1e-3)
        rows, cols = np.nonzero(crossed)
        if rows.size:
            p1_poses = frame_poses(p1, motion.c[rows, cols], motion.th[rows, cols])
            p2_poses = frame_poses(p2, other.c[rows, cols], other.th[rows, cols])
            area = _overlap_areas(p1, p2, p1_poses, p2_poses)
            np.maximum.at(self.overlap_area, rows, area)

    def _check_closed_form(self, stage: StagePlan, samples: dict) -> None:
        """Without contact: trials where P1's kind says its closed form may not hold run on the exact engine."""
        exits = stage.acting(Role.INSERTING).closed_form_exits(samples[Role.INSERTING], samples[Role.INSERTED],
                                                               _exit_context(self.parts, self.plan))
        if exits is not None:
            self.needs_exact |= exits[0].any(axis=1)

    def _locate_handover(self, stage: StagePlan, samples: dict, starts: dict, final_over: dict) -> None:
        """Where each trial not yet handed over hands over to the contact engine in this stage, and its state there
        (with the policy's state for a closed-loop trial): :func:`~fieldassembly.studies.montecarlo.handover.locate_handover`."""
        hand = locate_handover(self.parts, samples, stage, starts, self.a, self.rho, self.margin, self.hand_gap,
                               _exit_context(self.parts, self.plan))
        new = (hand.index >= 0) & ~self.handover
        upto = np.arange(SAMPLES)[None, :] <= np.where(new, hand.index, SAMPLES - 1)[:, None]
        for role in ROLES:
            self.violated |= np.any(final_over[role] & upto, axis=1) & ~self.handover
            for slot, values in enumerate(hand.states[role]):
                self.final_starts[role][slot][new] = values[new]
        self.hand_time[new] = hand.time[new]
        if self.policy is not None and new.any():
            handed = self.row_of[np.flatnonzero(new)]
            snapshot = self.policy.take(handed)
            for k, row in enumerate(handed):
                self.hand_policy[int(row)] = (snapshot, k)
            # the exact engine goes on from the snapshot; the closed forms here no longer say where these trials are
            self.policy.detach(handed)
        self.handover |= new


def run_batch(problem: AssemblyProblem, plan: AssemblyPlan, trials: TrialSet, exact_fallback: bool = True,
              force_exact: bool = False, actuator_pitch: float | None = None,
              feedback: FeedbackSettings | None = None, seed: int = 0) -> BatchResult:
    """Simulate a block of trials of ``plan`` (see the module docstring).

    Parameters
    ----------
    problem, plan : the nominal problem and plan
    trials : TrialSet
        The trials' draws (:func:`fieldassembly.studies.montecarlo.sampling.draw_trials`).
    exact_fallback : bool
        Run trials whose parts straddle the dividing line under a field with the exact per-trial
        engine (default). With False they are only flagged in ``exact`` and their results are the
        closed forms', which ignore the partial resultant.
    force_exact : bool
        Run every trial with the per-trial exact engine (for checks).
    actuator_pitch : float, optional
        Realize the fields by discrete actuator arrays of this pitch (:func:`actuated_plan`). Their
        per-cell forces have no closed-form motion, so every trial runs on the exact engine.
    feedback : FeedbackSettings, optional
        Run the plan closed loop (:mod:`fieldassembly.assembly.planning.policy`), each trial's sensings drawn
        from its own generator ``default_rng([seed, trial, SENSING_STREAM])``; the corrections are closed forms
        too, planned for every trial at once.
    seed : int
        The run's seed (for the sensings).

    With a contact model (``problem.contact``) the closed forms run into the final push as far as the
    parts are certain to stay farther apart than the hybrid engine's handover margin
    (:func:`_handover_index`); from the closed-form state at that sample the trial continues on the
    per-trial engine (:func:`fieldassembly.assembly.execution.execute` with ``start_stage`` and
    ``start_time``), which simulates the contact. A seated plan (a dock in the final push,
    :mod:`fieldassembly.assembly.planning.seating`) hands every trial over.
    """
    sweep = _Sweep(problem, plan, trials, force_exact or actuator_pitch is not None, feedback, seed)
    sweep.run()
    return _finish(sweep, exact_fallback or force_exact, actuator_pitch)


def _finish(sweep: _Sweep, exact_fallback: bool, actuator_pitch: float | None) -> BatchResult:
    """Run the flagged and the handed-over trials on the per-trial engine, then judge every trial."""
    problem, plan, trials, parts, n = sweep.problem, sweep.plan, sweep.trials, sweep.parts, sweep.n
    final = {r: frame_poses(parts[r], sweep.states[r].c, sweep.states[r].th) for r in ROLES}
    exact = sweep.needs_exact & exact_fallback
    penetration = np.zeros(n)
    first_contact = np.full(n, np.nan)
    code = np.full(n, NO_CONTACT)
    final_push = sweep.final_push

    def record(row: int, result) -> None:
        for r in ROLES:
            final[r][row] = result.final_poses[r].as_array()
        sweep.overlap_area[row] = result.overlap.max_area if result.overlap else 0.0
        summary = result.contact
        if summary is not None:
            penetration[row] = summary.max_penetration
            if summary.first_stage == plan.stages[final_push].name:
                first_contact[row] = summary.first_time
            code[row] = final_contact_code(result.stages[-1].trajectory)

    policy = sweep.policy
    corrections = np.zeros(n, dtype=int) if policy is None else policy.corrections.copy()
    correction_time = np.zeros(n) if policy is None else policy.correction_time.copy()

    def count(row: int, result) -> None:
        if result.feedback is not None:
            corrections[row] = result.feedback.correction_count
            correction_time[row] = result.feedback.correction_time

    for row in np.flatnonzero(exact):
        row_plan = trial_plan(plan, problem, trials, int(row), sweep.stages)
        if actuator_pitch is not None:
            row_plan = actuated_plan(row_plan, problem, actuator_pitch)
        start = None if policy is None else sweep.initial_policy.take([int(row)])
        result = execute(trial_problem(problem, trials, int(row)), row_plan, policy=start)
        record(int(row), result)
        count(int(row), result)
        before = next(s for s in result.stages if s.name == plan.stages[final_push - 1].name)
        sweep.push_start[row] = before.end_poses[Role.INSERTING].as_array()
        sweep.violated[row] = bool(result.violations)
    handover = sweep.handover & ~exact
    for row in np.flatnonzero(handover):
        row_plan = trial_plan(plan, problem, trials, int(row), sweep.stages)
        starts = sweep.final_starts
        poses = {r: parts[r].pose_from_centroid(starts[r][0][row], float(starts[r][2][row])) for r in ROLES}
        velocities = {r: np.array([*starts[r][1][row], starts[r][3][row]]) for r in ROLES}
        if policy is None:
            resume = dict(start_stage=final_push)
        else:
            snapshot, k = sweep.hand_policy[int(row)]
            resume = dict(policy=snapshot.take([k]))
        result = execute(trial_problem(problem, trials, int(row)), row_plan, initial_poses=poses,
                         initial_velocities=velocities, start_time=float(sweep.hand_time[row]), **resume)
        record(int(row), result)
        count(int(row), result)
        sweep.violated[row] = sweep.violated[row] or bool(result.violations)
    overlapped = sweep.overlap_area > sweep.tol_overlap
    errors = assembly_errors_batch(problem, final[Role.INSERTING], final[Role.INSERTED])
    verdict = judge(problem, sweep.violated, overlapped, errors.position, errors.orientation, penetration, code,
                    errors.inserted_position)
    success, cause = np.atleast_1d(verdict.success), np.atleast_1d(verdict.cause)
    pair = np.atleast_1d(verdict.pair) * np.ones(n, dtype=int)
    contact = exact | handover if sweep.contact else np.zeros(n, dtype=bool)
    return BatchResult(trials.index.copy(), final, sweep.push_start, errors, success, cause, sweep.violated,
                       overlapped, sweep.overlap_area, sweep.needs_exact, contact, pair, penetration, first_contact,
                       corrections, correction_time)
