"""Where a trial of the batch engine hands over to the contact engine, located along the closed forms.

Conventions: ``docs/conventions.md``. In the final push the batch engine follows each trial's closed-form
motion (:mod:`fieldassembly.studies.montecarlo.batch`) for as long as the parts are certain not to touch,
and hands the trial to the per-trial engine, which simulates the contact, a few collision slops before
they can. :func:`locate_handover` finds that instant:

1. **Screen on the samples.** Over the interval between two samples every vertex of either part travels at
   most ``L``: the chord plus ``dt`` times 1.25 times the larger of the two sampled vertex speeds (the 1.25
   covers the curvature of the closed-form path). The distance between the parts is 1-Lipschitz in that
   travel, so over the interval it stays above ``(d_a + d_b - L) / 2``, with ``d_a``, ``d_b`` lower bounds
   of the distance at its two ends. The bounds are first the cheap ones (centroid distance minus both
   radii); where an interval is not cleared of the hybrid engine's handover margin by them, exact polygon
   distances (:func:`fieldassembly.physics.polygon_kernels.polygon_distances`) are taken, first at every
   :data:`HANDOVER_STRIDE`-th sample and then at the ends of the intervals still open.
2. **Locate.** From the first interval not cleared of the margin, every interval not cleared of the
   hand-over gap (:func:`fieldassembly.assembly.execution.contact_gap`, the distance at which the
   per-trial engine hands over too) is cut into :data:`REFINE` sub-intervals along the closed
   forms (the kinds' ``translation`` and ``angle_response`` at the sub-times), with exact distances at their
   ends and the same bound; sub-intervals still open are cut again, :data:`LEVELS` times in all. The
   first sub-interval that stays open is where the distance may first fall to the gap. Where it does within
   that piece, bisection on the closed forms finds the instant to the last bit, and the per-trial engine starts
   the contact engine there, at the distance where a trial it runs from the start hands over too. Where it
   does not (the bound opened the piece, the distance stayed above the gap at its end), the piece is searched
   again in finer pieces and the search goes on past it, for up to :data:`CONTINUATIONS` rounds; a trial still
   undecided then hands over at the start of its undecided piece, where the distance is at least the gap on
   the whole closed-form path before it (the per-trial engine integrates the rest of the approach).
3. **Exits.** Where P1's kind says its closed form stops holding because of the other part
   (``FieldKind.closed_form_exits``: the seating dock holds only while P1 lies wholly inside the corridor
   and P2 wholly outside it), a trial that gets there before the located instant hands over at the sample
   before.

Where a kind has no closed form at arbitrary times, its trials hand over at the first open sample
interval (step 1), as they did before the search existed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fieldassembly.assembly.planning import StagePlan
from fieldassembly.assembly.planning.kinds import Motion
from fieldassembly.assembly.problem import ROLES, Role
from fieldassembly.physics import polygon_kernels

__all__ = ["Handover", "locate_handover", "HANDOVER_STRIDE", "REFINE", "LEVELS", "CONTINUATIONS", "CROSSING_TOLERANCE"]

HANDOVER_STRIDE = 16
"""The coarse grid of the screen: exact polygon distances at every 16th sample first."""

REFINE = 8
"""Sub-intervals per interval at each level of the search."""

LEVELS = 3
"""Levels of the search (an interval is cut into at most ``REFINE ** LEVELS`` pieces)."""

CROSSING_TOLERANCE = 1e-12
"""The hand-over instant's bracket, relative to the stage time (at the flush examples' speeds, 1e-11 slop)."""

CONTINUATIONS = 16
"""Rounds of the search per block: a piece the bound opened but the distance did not cross is searched again at
finer pieces, and the search then goes on past it."""


@dataclass(frozen=True)
class Handover:
    """Per trial of a block, where it hands over (arrays of length N).

    Attributes
    ----------
    index : (N,) int
        The last sample at or before the hand-over time (-1: the trial never hands over in this stage).
    time : (N,) float
        The hand-over time on the stage's clock (the sample's where the search did not run).
    states : dict
        Role -> ``(c (N, 2), v (N, 2), th (N,), om (N,))``, the closed-form state at ``time``.
    """

    index: np.ndarray
    time: np.ndarray
    states: dict


def frame_poses(part, c: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Frame poses ``(..., 3)`` of a part from its centroids ``(..., 2)`` and angles."""
    cx, cy = part.centroid
    cos, sin = np.cos(th), np.sin(th)
    return np.stack([c[..., 0] - (cos * cx - sin * cy), c[..., 1] - (sin * cx + cos * cy), th], axis=-1)


def distances(part1, part2, c1: np.ndarray, th1: np.ndarray, c2: np.ndarray, th2: np.ndarray) -> np.ndarray:
    """Exact distances between the parts at centroid states (K, 2) and angles (K,)."""
    return polygon_kernels.polygon_distances([part1.vertices_local, *part1.holes_local],
                                             [part2.vertices_local, *part2.holes_local],
                                             frame_poses(part1, c1, th1), frame_poses(part2, c2, th2))


def _travel(parts: dict, m1: Motion, m2: Motion) -> np.ndarray:
    """The bound ``L`` on any vertex's travel over each sample interval (N, M - 1) (module docstring, step 1)."""
    r1, r2 = parts["inserting"].radius, parts["inserted"].radius
    dt = np.diff(m1.t, axis=-1)
    speed = (np.hypot(*np.moveaxis(m1.v, -1, 0)) + r1 * np.abs(m1.om) + np.hypot(*np.moveaxis(m2.v, -1, 0))
             + r2 * np.abs(m2.om))
    chord = (np.hypot(*np.moveaxis(np.diff(m1.c, axis=-2), -1, 0)) + r1 * np.abs(np.diff(m1.th, axis=-1))
             + np.hypot(*np.moveaxis(np.diff(m2.c, axis=-2), -1, 0)) + r2 * np.abs(np.diff(m2.th, axis=-1)))
    return chord + 1.25 * dt * np.maximum(speed[..., 1:], speed[..., :-1])


def _open(lower: np.ndarray, travel: np.ndarray, gap: float) -> np.ndarray:
    """Intervals whose bound ``(d_a + d_b - L) / 2`` does not clear ``gap``."""
    return 0.5 * (lower[..., :-1] + lower[..., 1:] - travel) <= gap


def _screen(parts: dict, m1: Motion, m2: Motion, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Step 1: the distance bounds at the samples (exact where it mattered), and the travel bounds."""
    p1, p2 = parts["inserting"], parts["inserted"]
    n, m = m1.th.shape
    travel = _travel(parts, m1, m2)
    lower = np.hypot(*np.moveaxis(m1.c - m2.c, -1, 0)) - p1.radius - p2.radius

    def exact(rows: np.ndarray, cols: np.ndarray) -> None:
        if rows.size:
            lower[rows, cols] = distances(p1, p2, m1.c[rows, cols], m1.th[rows, cols], m2.c[rows, cols],
                                          m2.th[rows, cols])

    open_intervals = _open(lower, travel, margin)
    uncertain = np.flatnonzero(open_intervals.any(axis=1))
    if uncertain.size and m > 2 * HANDOVER_STRIDE:
        # coarse to fine: the exact distance at every HANDOVER_STRIDE-th sample of the uncertain trials, then at
        # every sample between two of them the larger of the two 1-Lipschitz bounds from them (the distance falls
        # by at most the travel in between); only intervals that stay uncertain get exact distances at their ends
        coarse = np.unique(np.r_[np.arange(0, m, HANDOVER_STRIDE), m - 1])
        rr, cc = np.meshgrid(uncertain, coarse, indexing="ij")
        exact(rr.ravel(), cc.ravel())
        reach = np.concatenate([np.zeros((n, 1)), np.cumsum(travel, axis=1)], axis=1)
        before = coarse[np.clip(np.searchsorted(coarse, np.arange(m), side="right") - 1, 0, len(coarse) - 1)]
        after = coarse[np.clip(np.searchsorted(coarse, np.arange(m), side="left"), 0, len(coarse) - 1)]
        sub = lower[uncertain]
        r_sub = reach[uncertain]
        from_before = sub[:, before] - (r_sub - r_sub[:, before])
        from_after = sub[:, after] - (r_sub[:, after] - r_sub)
        lower[uncertain] = np.maximum(sub, np.maximum(from_before, from_after))
        open_intervals = _open(lower, travel, margin)
    ends = np.zeros((n, m), dtype=bool)
    ends[:, :-1] |= open_intervals
    ends[:, 1:] |= open_intervals
    exact(*np.nonzero(ends))
    return lower, travel


class _Path:
    """The closed-form motion of both parts of some trials at arbitrary stage times (None where a kind has none)."""

    def __init__(self, stage: StagePlan, starts: dict, a: dict, rho: dict):
        self.stage, self.starts, self.a, self.rho = stage, starts, a, rho

    def at(self, rows: np.ndarray, t: np.ndarray) -> dict | None:
        """Role -> Motion of trials ``rows`` (P,) at times ``t`` (P, M)."""
        out = {}
        for role in ROLES:
            kind = self.stage.acting(role).take(rows)
            c0, v0, th0, om0 = (x[rows] for x in self.starts[role])
            a = self.a[role][rows]
            moved = kind.translation(c0, v0, a, self.rho[role], t)
            if moved is None:
                return None
            th, om = kind.angle_response(th0, om0, a, self.rho[role], t)
            out[role] = Motion(t, moved[0], moved[1], th, om)
        return out


def _first_open_time(parts: dict, path: _Path, rows, t0, t1, d0, d1, gap: float, level: int) -> np.ndarray | None:
    """Per interval ``[t0, t1]`` of trial ``rows`` (with distance bounds ``d0``, ``d1`` at its ends), the start of its
    first sub-interval not cleared of ``gap`` at the last level (``inf``: cleared), or None without closed forms."""
    if not rows.size:
        return np.zeros(0)
    u = np.linspace(0.0, 1.0, REFINE + 1)
    t_sub = t0[:, None] + (t1 - t0)[:, None] * u[None, :]
    motion = path.at(rows, t_sub)
    if motion is None:
        return None
    m1, m2 = motion[Role.INSERTING], motion[Role.INSERTED]
    d_sub = np.empty_like(t_sub)
    d_sub[:, 0], d_sub[:, -1] = d0, d1
    inner = np.s_[:, 1:-1]
    d_sub[inner] = distances(parts["inserting"], parts["inserted"], m1.c[inner].reshape(-1, 2),
                             m1.th[inner].ravel(), m2.c[inner].reshape(-1, 2),
                             m2.th[inner].ravel()).reshape(len(rows), REFINE - 1)
    open_sub = _open(d_sub, _travel(parts, m1, m2), gap)
    first = np.full(len(rows), np.inf)
    if level == LEVELS:
        hit = open_sub.any(axis=1)
        first[hit] = t_sub[hit, open_sub[hit].argmax(axis=1)]
        return first
    pair, sub = np.nonzero(open_sub)
    deeper = _first_open_time(parts, path, rows[pair], t_sub[pair, sub], t_sub[pair, sub + 1], d_sub[pair, sub],
                              d_sub[pair, sub + 1], gap, level + 1)
    if deeper is None:
        return None
    np.minimum.at(first, pair, deeper)
    return first


def _crossing(parts: dict, path: _Path, rows: np.ndarray, t0: np.ndarray, width: np.ndarray,
              gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the distance falls to ``gap`` in the open sub-interval ``[t0, t0 + width]`` of each trial, and whether it
    does (where the distance at the interval's end is still above the gap, the time is ``t0``).

    Regula falsi with the Illinois rule on the closed forms (the distance is smooth near a crossing: a few steps,
    where bisection to the last bit took 52), to :data:`CROSSING_TOLERANCE` of the stage time. It aims a part in
    1e-12 below the gap and returns the end of its bracket at or below it, so that the per-trial engine, which
    compares the same distance with the gap itself, starts the contact engine at once."""
    gap = gap * (1.0 - 1e-12)
    lo, hi = t0.copy(), t0 + width
    f_hi = _distance_at(parts, path, rows, hi) - gap
    inside = f_hi <= 0.0
    f_lo = np.full(len(rows), np.nan)
    if inside.any():
        f_lo[inside] = _distance_at(parts, path, rows[inside], lo[inside]) - gap
    inside &= f_lo > 0.0
    kept = np.zeros(len(rows), dtype=int)           # +1: lo kept last time, -1: hi kept last time
    for _ in range(64):
        open_ = inside & (hi - lo > CROSSING_TOLERANCE * np.maximum(1.0, np.abs(hi)))
        if not open_.any():
            break
        k = np.flatnonzero(open_)
        mid = hi[k] - f_hi[k] * (hi[k] - lo[k]) / (f_hi[k] - f_lo[k])
        halve = ~((mid > lo[k]) & (mid < hi[k]))
        mid[halve] = 0.5 * (lo[k][halve] + hi[k][halve])
        f_mid = _distance_at(parts, path, rows[k], mid) - gap
        above = f_mid > 0.0
        # Illinois: the end kept twice in a row has its value halved, so that the bracket closes from both sides
        up, down = k[above], k[~above]
        f_hi[up] = np.where(kept[up] == -1, 0.5 * f_hi[up], f_hi[up])
        f_lo[down] = np.where(kept[down] == 1, 0.5 * f_lo[down], f_lo[down])
        lo[up], f_lo[up], kept[up] = mid[above], f_mid[above], -1
        hi[down], f_hi[down], kept[down] = mid[~above], f_mid[~above], 1
    return np.where(inside, hi, t0), inside


def _distance_at(parts: dict, path: _Path, rows: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The exact distance between the parts of trials ``rows`` at times ``t`` (one per trial) on the closed forms."""
    m = path.at(rows, t[:, None])
    m1, m2 = m[Role.INSERTING], m[Role.INSERTED]
    return distances(parts["inserting"], parts["inserted"], m1.c[:, 0], m1.th[:, 0], m2.c[:, 0], m2.th[:, 0])


def _search(parts: dict, path: _Path, t: np.ndarray, lower: np.ndarray, open_gap: np.ndarray, start: np.ndarray,
            gap: float) -> np.ndarray | None:
    """Per trial, the instant its distance first falls to ``gap`` in the intervals ``open_gap`` (from sample
    ``start`` on), or the start of a piece the search could not decide in :data:`CONTINUATIONS` rounds (the distance
    is at least the gap on the path before it); ``inf`` where every open interval was cleared. None without closed
    forms (module docstring, step 2).

    Each round searches, for every trial still searching, the piece the last round could not decide, the rest of
    its sample interval and every open interval after it, all at once; the earliest sub-interval that stays open at
    the last level is bisected for the crossing. Where the distance there stays above the gap (the bound opened it,
    the distance did not fall), that piece leads the next round, searched at finer pieces."""
    n, m = t.shape
    found = np.full(n, np.inf)
    rows = np.flatnonzero(start >= 0)
    cursor = t[rows, start[rows]]                  # everything before it is cleared
    col = start[rows].copy()                       # the sample interval [t[col], t[col + 1]] holding the cursor
    piece_end = cursor.copy()                      # the end of the undecided piece at the cursor (= cursor: none)
    for _ in range(CONTINUATIONS):
        if not rows.size:
            break
        # the candidates: (trial k, t0, t1, d0, d1, whole)
        k_piece = np.flatnonzero(piece_end > cursor)
        after = np.maximum(piece_end, cursor)
        k_rest = np.flatnonzero((after > t[rows, col]) & (after < t[rows, col + 1]) & open_gap[rows, col])
        later = open_gap[rows] & (np.arange(m - 1)[None, :] >= np.where(after > t[rows, col], col + 1, col)[:, None])
        k_whole, c_whole = np.nonzero(later)
        k = np.concatenate([k_piece, k_rest, k_whole])
        if not k.size:
            break
        t0 = np.concatenate([cursor[k_piece], after[k_rest], t[rows[k_whole], c_whole]])
        t1 = np.concatenate([piece_end[k_piece], t[rows[k_rest], col[k_rest] + 1], t[rows[k_whole], c_whole + 1]])
        d1 = np.concatenate([np.full(len(k_piece), np.nan), lower[rows[k_rest], col[k_rest] + 1],
                             lower[rows[k_whole], c_whole + 1]])
        d0 = np.concatenate([np.full(len(k_piece) + len(k_rest), np.nan), lower[rows[k_whole], c_whole]])
        whole = np.r_[np.zeros(len(k_piece) + len(k_rest), dtype=bool), np.ones(len(k_whole), dtype=bool)]
        exact0 = np.r_[k_piece, k_rest]
        if exact0.size:
            d0[:exact0.size] = _distance_at(parts, path, rows[exact0], t0[:exact0.size])
        if k_piece.size:
            d1[:k_piece.size] = _distance_at(parts, path, rows[k_piece], t1[:k_piece.size])
        first = _first_open_time(parts, path, rows[k], t0, t1, d0, d1, gap, 1)
        if first is None:
            return None
        # the finest sub-interval (a whole sample interval's as before: the samples are equally spaced in each trial)
        width = np.where(whole, (t[rows[k], 1] - t[rows[k], 0]) / REFINE ** LEVELS, (t1 - t0) / REFINE ** LEVELS)
        earliest = np.full(len(rows), np.inf)
        np.minimum.at(earliest, k, first)
        hit = np.isfinite(earliest)
        pick = np.full(len(rows), -1)
        chosen = np.flatnonzero(np.isfinite(first) & (first == earliest[k]))
        pick[k[chosen[::-1]]] = chosen[::-1]       # the first candidate reaching the earliest time
        h = np.flatnonzero(hit)
        time, inside = _crossing(parts, path, rows[h], earliest[h], width[pick[h]], gap)
        found[rows[h[inside]]] = time[inside]
        # opened without a crossing: on from that piece; cleared everywhere: done (inf)
        go = h[~inside]
        rows, cursor = rows[go], earliest[go]
        piece_end = cursor + width[pick[go]]
        col = np.maximum(np.minimum((t[rows] <= cursor[:, None]).sum(axis=1) - 1, m - 2), 0)
    # out of rounds: hand over where the search stands
    found[rows] = cursor
    return found


def locate_handover(parts: dict, samples: dict, stage: StagePlan, starts: dict, a: dict, rho: dict, margin: float,
                    gap: float, exit_context: dict) -> Handover:
    """Where each trial of a block hands over in the final push (see the module docstring).

    Parameters
    ----------
    parts : dict
        ``"inserting"`` and ``"inserted"`` -> Part.
    samples : dict
        Role -> Motion: the parts' closed-form samples over the stage.
    stage : StagePlan
        The stage (its kinds give the closed forms between samples).
    starts : dict
        Role -> ``(c, v, th, om)`` at the stage's start.
    a, rho : dict
        Role -> the (N,) damping rates and the density.
    margin : float
        The hybrid engine's handover margin (length): the screen clears intervals of it.
    gap : float
        The hand-over gap (length), at most ``margin``: the search clears intervals of it.
    exit_context : dict
        What ``FieldKind.closed_form_exits`` reads.
    """
    m1, m2 = samples[Role.INSERTING], samples[Role.INSERTED]
    n, m = m1.th.shape
    lower, travel = _screen(parts, m1, m2, margin)
    open_margin = _open(lower, travel, margin)
    out = np.where(open_margin.any(axis=1), open_margin.argmax(axis=1), -1)
    rows_all = np.arange(n)
    path = _Path(stage, starts, a, rho)
    time = m1.t[rows_all, np.maximum(out, 0)].copy()
    located = out >= 0
    if located.any():
        # every interval from the first open one, up to the first sample within the gap, that is not cleared of it
        # (the intervals before it were cleared of the margin, and an interval ending within the gap never is)
        open_gap = _open(lower, travel, gap) & (np.arange(m - 1)[None, :] >= out[:, None])
        within = (lower <= gap) & (np.arange(m)[None, :] >= out[:, None])
        last = np.where(within.any(axis=1), within.argmax(axis=1), m - 1)
        open_gap &= np.arange(m - 1)[None, :] < last[:, None]
        open_gap &= located[:, None]
        found = _search(parts, path, m1.t, lower, open_gap, out, gap)
        if found is not None:
            # no open sub-interval before the first sample within the gap: hand over at that sample
            at_last = m1.t[rows_all, last]
            time = np.where(located, np.minimum(found, at_last), time)
    index = np.where(located, _last_sample_at(m1.t, time), -1)
    exits = stage.acting(Role.INSERTING).closed_form_exits(m1, m2, exit_context)
    if exits is not None:
        bad, since = exits
        bad &= (np.arange(m)[None, :] <= np.where(index >= 0, index, m - 1)[:, None])
        leave = bad.any(axis=1)
        if leave.any():
            at_start = np.argmax(m1.t >= since, axis=1)   # since: a time, or (N, 1) per trial
            index[leave] = np.maximum(at_start[leave] - 1, 0)
            time[leave] = m1.t[leave, index[leave]]
    states = {}
    for role, motion in ((Role.INSERTING, m1), (Role.INSERTED, m2)):
        cols = np.maximum(index, 0)
        states[role] = [motion.c[rows_all, cols].copy(), motion.v[rows_all, cols].copy(),
                        motion.th[rows_all, cols].copy(), motion.om[rows_all, cols].copy()]
    between = (index >= 0) & (time > m1.t[rows_all, np.maximum(index, 0)])
    if between.any():
        rows = np.flatnonzero(between)
        at = path.at(rows, time[rows, None])
        for role in ROLES:
            mo = at[role]
            for slot, values in enumerate((mo.c[:, 0], mo.v[:, 0], mo.th[:, 0], mo.om[:, 0])):
                states[role][slot][rows] = values
    return Handover(index, np.where(index >= 0, time, np.nan), {r: tuple(v) for r, v in states.items()})


def _last_sample_at(t: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Per row, the last sample index whose time is at or before ``time``."""
    return np.maximum((t <= time[:, None]).sum(axis=1) - 1, 0)
