"""A self-contained interactive HTML viewer of a planned and executed assembly.

Conventions (frames, poses, the stage clocks, the paper's symbols): ``docs/conventions.md``.

:func:`build_viewer_data` turns a problem, its plan and the execution into one JSON-ready dict;
:func:`render_viewer_html` embeds it, with the hand-written script and style sheet of
``viewer_assets/``, in a single HTML file that makes no network request; :func:`write_viewer` writes
that file. The page draws the parts as SVG, replays the motion frame by frame, evaluates each stage's
field in the browser for the quiver, draws the contact engine's contact points with their impulses,
and shows the plan table, the checks and the outcome. What the page shows and how it is tested:
``docs/viewer.md``.

Time
----
The page has one **global clock**: stage ``i`` runs on ``[start_i, end_i]`` with ``start_0 = 0`` and
``start_{i+1} = end_i`` (the execution hands over the end state). Each stage's field profiles read
the **stage-local** time ``t - start_i``, as in the execution. Every time in the data is global
except the profiles' ``t0``.

Frames
------
The motion is resampled from the integrator's dense output (:meth:`Trajectory.pose_at`), so the
poses are those of the simulation, not of an interpolation. Frames are spread half uniformly in
time and half in proportion to how fast the parts move (centroid speed plus radius times angular
speed), so a short push gets as many frames as a long settle. Every stage boundary and every event
is an exact frame; a boundary frame carries the end pose of the stage before it, which is the start
pose of the stage after it, and is displayed as the start of the later stage.

Fields
------
Each half plane's field is described as a list of affine terms ``g(t) (A p + b)`` confined to
half planes ``n · p <= offset``, which the page evaluates exactly at any time. Only fields that are
affine terms or sums of them can be described (:class:`~fieldassembly.physics.fields.AffineField` and
:class:`~fieldassembly.physics.fields.FieldSum`, with :class:`~fieldassembly.physics.fields.Constant` or
:class:`~fieldassembly.physics.fields.FadeOut` profiles); any other field or profile, such as an actuator
array or a user profile, raises :class:`ViewerDataError` rather than being drawn approximately.

The page
--------
A slider over the frames, play / pause (playback walks the frames at 30 per second times the chosen
speed), steps of one frame, a button per stage that jumps to its start, and a timeline with the
stages and the events. Keys: space plays or pauses, the arrows step, Home and End go to the first
and last frame. The mouse wheel zooms, a drag pans, "Fit parts" zooms to both parts. At a frame the
parts are drawn exactly at the frame's poses; ``window.viewer`` exposes ``setFrame``, ``setTime``,
``currentTime`` and the rest for tests and the console.
"""

from __future__ import annotations

import html
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from fieldassembly.assembly.execution import ROLES, ExecutionResult
from fieldassembly.assembly.planning import AssemblyPlan
from fieldassembly.assembly.problem import AssemblyProblem
from fieldassembly.errors import ViewerDataError
from fieldassembly.io.outputs import to_jsonable, write_text_atomic
from fieldassembly.physics.fields.affine import AffineField
from fieldassembly.physics.fields.base import Field, FieldSum
from fieldassembly.physics.fields.profiles import Constant, FadeOut, Profile

__all__ = [
    "ViewerDataError",
    "SCHEMA",
    "EVENT_KINDS",
    "describe_field",
    "build_viewer_data",
    "render_viewer_html",
    "write_viewer",
]

SCHEMA = "fieldassembly.viewer/1"
"""The version tag of the data dict, stored under ``"schema"``."""

EVENT_KINDS = ("restart", "overlap", "violation", "contact", "separation", "sensing", "correction")
"""Event kinds the page draws in their own colour; any other kind is drawn as a plain marker."""

LABELS = {"inserting": "P1", "inserted": "P2"}
SIDES = ("left", "right")

_DIGITS = 12
"""Significant digits kept in the data: poses stay within 1e-10 of the simulation's."""


def _num(value: Any) -> float | None:
    """A float rounded to ``_DIGITS`` significant digits; None for a non-finite value (JSON null)."""
    v = float(value)
    if not math.isfinite(v):
        return None
    return float(f"{v:.{_DIGITS}g}")


def _nums(values: Iterable) -> list:
    """Nested sequences of numbers, rounded by :func:`_num`."""
    out = []
    for v in values:
        if isinstance(v, (list, tuple, np.ndarray)):
            out.append(_nums(v))
        else:
            out.append(_num(v))
    return out


# ----------------------------------------------------------------------------------------------
# fields as affine terms
# ----------------------------------------------------------------------------------------------


def _describe_profile(profile: Profile, where: str) -> dict:
    if isinstance(profile, Constant):
        # a finite start switches the field on there (a hold or a dock); None: always on
        return {"kind": "constant", "value": _num(profile.value), "start": _num(profile.start)}
    if isinstance(profile, FadeOut):
        return {"kind": "fadeout", "t0": _num(profile.t0), "tau": _num(profile.tau)}
    raise ViewerDataError(f"{where}: cannot describe a {type(profile).__name__} time profile; the viewer "
                          "evaluates Constant and FadeOut profiles exactly and draws no other")


def describe_field(field: Field | None, where: str = "field") -> list[dict]:
    """The field as affine terms the page can evaluate exactly at any point and time.

    Parameters
    ----------
    field : Field or None
        An :class:`~fieldassembly.physics.fields.AffineField` (radial, curl, push, elliptic, ...), a
        :class:`~fieldassembly.physics.fields.FieldSum` of them, or None (no field).
    where : str
        Names the field in error messages, for example ``"stage 'rotation', left half plane"``.

    Returns
    -------
    list of dict
        One term per affine field: ``{"A": [[a11, a12], [a21, a22]], "b": [b1, b2], "profile":
        {"kind": "constant", "value", "start"} | {"kind": "fadeout", "t0", "tau"}, "halfplanes":
        [[nx, ny, offset], ...]}``. The term's force per unit area at a world point ``p`` and time
        ``t`` of the field's own clock is ``g(t) (A p + b)`` where ``n · p <= offset`` for every listed
        half plane, and zero elsewhere; a constant profile is ``value`` from ``start`` on (None:
        always) and zero before. None gives no terms.

    Raises
    ------
    ViewerDataError
        For a field that is neither affine nor a sum of affine fields (for example an
        ``ActuatorArray`` or a ``FunctionField``), or a profile other than Constant and FadeOut.

    Examples
    --------
    >>> from fieldassembly.physics.fields import Radial
    >>> describe_field(Radial(2.0, center=(1.0, 0.0)))[0]["b"]
    [2.0, 0.0]
    """
    if field is None:
        return []
    if isinstance(field, FieldSum):
        return [term for i, f in enumerate(field.fields) for term in describe_field(f, f"{where}, term {i}")]
    if isinstance(field, AffineField):
        a, b = field.affine()
        planes = [] if field.region is None else field.region.halfplanes()
        return [{
            "A": _nums(np.asarray(a, dtype=float)),
            "b": _nums(np.asarray(b, dtype=float)),
            "profile": _describe_profile(field.profile, where),
            "halfplanes": [[_num(n[0]), _num(n[1]), _num(offset)] for n, offset in planes],
        }]
    raise ViewerDataError(f"{where}: cannot describe a {type(field).__name__} as affine terms; the viewer "
                          "draws affine fields (Radial, Curl, Push, Elliptic, RadialGravity, Affine) and sums "
                          "of them")


# ----------------------------------------------------------------------------------------------
# events
# ----------------------------------------------------------------------------------------------


def _check_points(value, where: str) -> np.ndarray:
    try:
        pts = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ViewerDataError(f"{where}: expected a list of [x, y] points, got {value!r}") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ViewerDataError(f"{where}: expected a list of finite [x, y] points, got {value!r}")
    return pts


def _extra_event(event, index: int, total: float) -> dict:
    """Validate one caller event; return it with ``t`` as a float and its kind-specific keys checked."""
    where = f"extra_events[{index}]"
    if not isinstance(event, Mapping):
        raise ViewerDataError(f"{where}: expected a mapping with keys t, kind, label, got {event!r}")
    missing = [k for k in ("t", "kind") if k not in event]
    if missing:
        raise ViewerDataError(f"{where}: missing key(s) {', '.join(missing)}")
    try:
        t = float(event["t"])
    except (TypeError, ValueError):
        raise ViewerDataError(f"{where}.t: expected a number, got {event['t']!r}") from None
    if not math.isfinite(t) or not 0.0 <= t <= total * (1 + 1e-12):
        raise ViewerDataError(f"{where}.t: expected a time on the global clock in [0, {total:.6g}], got {t!r}")
    kind = event["kind"]
    if not isinstance(kind, str) or not kind:
        raise ViewerDataError(f"{where}.kind: expected a non-empty string such as 'contact', got {kind!r}")
    out = {str(k): to_jsonable(v) for k, v in event.items()}
    try:
        json.dumps(out)
    except (TypeError, ValueError) as exc:
        raise ViewerDataError(f"{where}: holds a value JSON cannot carry ({exc})") from None
    out["t"] = min(t, total)
    out["label"] = str(event.get("label", kind))
    if kind == "contact":
        pts = _check_points(event.get("points"), f"{where}.points")
        impulses = event.get("impulses")
        if impulses is None or len(impulses) != len(pts):
            raise ViewerDataError(f"{where}.impulses: expected one impulse per contact point ({len(pts)}), "
                                  f"got {impulses!r}")
        for j, imp in enumerate(impulses):
            shape = np.shape(imp)
            if shape not in ((), (2,)) or not np.all(np.isfinite(np.asarray(imp, dtype=float))):
                raise ViewerDataError(f"{where}.impulses[{j}]: expected a finite number or [jx, jy], got {imp!r}")
        if "normals" in event:
            normals = _check_points(event["normals"], f"{where}.normals")
            if len(normals) != len(pts):
                raise ViewerDataError(f"{where}.normals: expected one normal per contact point ({len(pts)}), "
                                      f"got {len(normals)}")
    return out


def _execution_events(result: ExecutionResult, starts: list[float]) -> list[dict]:
    """Integrator restarts, the first overlap and half-plane violations, on the global clock."""
    index = {s.name: i for i, s in enumerate(result.stages)}
    out = []
    for i, stage in enumerate(result.stages):
        for ev in stage.trajectory.events:
            label = "field profile kink" if ev.kind == "breakpoint" else "a vertex crossed a region boundary"
            out.append({"t": starts[i] + ev.time, "kind": "restart", "cause": ev.kind, "label": label})
    if result.overlap is not None and result.overlap.stage in index:
        i = index[result.overlap.stage]
        out.append({"t": starts[i] + float(result.overlap.time), "kind": "overlap",
                    "label": f"parts overlap (largest area {float(result.overlap.max_area):.3g})"})
    for v in result.violations:
        if v.stage in index:
            out.append({"t": starts[index[v.stage]] + v.first_time, "kind": "violation", "part": v.part,
                        "label": f"{LABELS.get(v.part, v.part)} over the dividing line (depth {v.depth:.3g})"})
    return out


def _executed_stages(plan: AssemblyPlan, result: ExecutionResult) -> list:
    """The stage each result stage ran: its own record, or (an execution without one) the plan's in order."""
    plan_stages = iter(plan.stages)
    out = []
    for sr in result.stages:
        planned = None if sr.correction else next(plan_stages)
        out.append(sr.stage if sr.stage is not None else planned)
    return out


def _feedback_events(result: ExecutionResult, starts: list[float]) -> list[dict]:
    """The closed loop's sensings and the start of each correction, on the global clock."""
    out = []
    loop = result.feedback
    if loop is None:
        return out
    for sensing in loop.sensings:
        index = sensing.get("stage_index")
        if index is None or index < 0 or index >= len(starts):
            continue
        error = np.hypot(*(np.asarray(sensing["sensed"]["inserting"][:2]) - np.asarray(sensing["true"]["inserting"][:2])))
        out.append({"t": starts[index] + float(sensing["time"]), "kind": "sensing",
                    "label": f"sensed after {sensing['after']} ({sensing['at']}; P1's estimate off by {error:.2g})"})
    for i, stage in enumerate(result.stages):
        if stage.correction:
            out.append({"t": starts[i], "kind": "correction", "label": f"{stage.name} ({stage.duration:.3g} long)"})
    return out


def _contact_events(result: ExecutionResult, starts: list[float]) -> list[dict]:
    """Each contact-engine segment's first contact and, where the parts came apart, its end."""
    out = []
    for i, stage in enumerate(result.stages):
        report = stage.trajectory.contact
        for run in () if report is None else report.runs:
            if run.first_contact_time is None:
                continue
            step = int(np.searchsorted(run.times, run.first_contact_time))
            points = run.contacts[min(step, len(run.times) - 1)]
            words = "first contact" if not out else "contact again"
            biggest = max((p.impulse for p in points), default=0.0)
            out.append({"t": starts[i] + float(run.first_contact_time), "kind": "contact",
                        "label": f"{words}: {len(points)} point(s), largest impulse {biggest:.3g}"})
            if run.status == "separated":
                out.append({"t": starts[i] + float(run.times[-1]), "kind": "separation", "label": "the parts separate"})
    return out


def _frame_contacts(result: ExecutionResult, frame_src: list[tuple[int, float]]) -> list[list]:
    """Per frame, the contacts of the contact-engine step at (or just before) the frame's time.

    Each contact is ``[x, y, nx, ny, impulse, depth]``: the point and the unit normal (from P1 into
    P2) in the world frame, the normal impulse of the step and the penetration depth.
    """
    out: list[list] = [[] for _ in frame_src]
    for i, stage in enumerate(result.stages):
        report = stage.trajectory.contact
        for run in () if report is None else report.runs:
            if run.first_contact_time is None:
                continue
            # a frame placed at a step's time may carry it with a rounding error of the global clock
            slack = 1e-12 * max(1.0, abs(float(run.times[-1])))
            ks = [k for k, (si, local) in enumerate(frame_src)
                  if si == i and run.times[0] - slack <= local <= run.times[-1] + slack]
            if not ks:
                continue
            local = np.array([frame_src[k][1] for k in ks])
            steps = np.clip(np.searchsorted(run.times, local + slack, side="right") - 1, 0, len(run.times) - 1)
            contacts = run.contacts
            for k, j in zip(ks, steps):
                out[k] = [_nums([*p.point_world, *p.normal_world, p.impulse, p.depth]) for p in contacts[j]]
    return out


# ----------------------------------------------------------------------------------------------
# frames
# ----------------------------------------------------------------------------------------------


def _frame_times(result: ExecutionResult, problem: AssemblyProblem, starts: list[float], count: int,
                 fixed: list[float]) -> list[float]:
    """About ``count`` global times, half uniform in time and half uniform in motion, clear of ``fixed``."""
    total = starts[-1] + result.stages[-1].duration
    radius = [problem.part(r).radius for r in ROLES]

    def speed_of(states: list[np.ndarray]) -> np.ndarray:
        return sum(np.hypot(s[:, 3], s[:, 4]) + r * np.abs(s[:, 5]) for s, r in zip(states, radius))

    grid_t, grid_speed = [], []
    for i, stage in enumerate(result.stages):
        traj = stage.trajectory
        samples = int(math.ceil(4 * count * stage.duration / total)) + 2
        # the recorded steps as they are, and the dense output only where the steps are sparser than
        # the sampling grid: a contact-engine segment records every one of its (many) short steps
        grid = np.linspace(0.0, stage.duration, samples)
        after = np.clip(np.searchsorted(traj.times, grid), 1, len(traj.times) - 1)
        sparse = grid[traj.times[after] - traj.times[after - 1] > stage.duration / (samples - 1)]
        local = np.concatenate([traj.times, sparse])
        speed = np.concatenate([speed_of([tr.states for tr in traj.trajectories]),
                                speed_of([np.atleast_2d(tr.state_at(sparse)) for tr in traj.trajectories])
                                if len(sparse) else np.empty(0)])
        grid_t.append(starts[i] + local)
        grid_speed.append(speed)
    t, first = np.unique(np.concatenate(grid_t), return_index=True)
    speed = np.concatenate(grid_speed)[first]
    motion = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (speed[1:] + speed[:-1]))])
    if motion[-1] > 0:
        progress = 0.5 * t / total + 0.5 * motion / motion[-1]
    else:  # nothing moves: uniform in time
        progress = t / total
    wanted = np.linspace(0.0, 1.0, count)
    times = np.interp(wanted, progress, t)
    # drop resampled frames that would crowd a fixed frame (less than a third of a step away)
    fixed_progress = np.interp(np.asarray(fixed), t, progress)
    gap = np.abs(wanted[:, None] - fixed_progress[None, :]).min(axis=1)
    return [float(x) for x in times[gap >= 1.0 / (3.0 * (count - 1))]]


def _stage_of(time: float, ends: list[float]) -> int:
    """The earliest stage whose closed interval holds ``time`` (a boundary belongs to the stage it ends)."""
    return min(int(np.searchsorted(ends, time, side="left")), len(ends) - 1)


def build_viewer_data(problem: AssemblyProblem, plan: AssemblyPlan, result: ExecutionResult, frames: int = 600,
                      extra_events: Iterable[Mapping] | None = None) -> dict:
    """Everything the viewer page shows, as a JSON-ready dict.

    Parameters
    ----------
    problem : AssemblyProblem
    plan : AssemblyPlan
        The plan that was executed (its stages give the fields).
    result : ExecutionResult
        The execution of ``plan``; one stage result per plan stage.
    frames : int
        About how many frames to resample the motion to, >= 2. Stage boundaries and events are added
        as exact frames; resampled frames too close to one of them are dropped.
    extra_events : iterable of mapping, optional
        Events from elsewhere (a contact engine, closed-loop sensing), each ``{"t": global time,
        "kind": str, "label": str, ...}``. Kind ``"contact"`` needs ``"points": [[x, y], ...]`` and
        ``"impulses"``: one number (a magnitude, drawn along ``"normals"`` when given, else as a
        circle) or one ``[jx, jy]`` vector per point. ``"sensing"`` and ``"correction"`` are drawn on
        the timeline; other keys are kept as they are.

    Returns
    -------
    dict
        Keys (times global unless said otherwise, lengths in the problem's units, angles in rad):

        - ``schema``, ``name``, ``damping``;
        - ``workspace``: ``width``, ``height``, ``dividing_line_x`` (0), ``origins`` ``{left, right}``;
        - ``parts``: ``{inserting, inserted}``, each ``role``, ``label`` (P1 / P2), ``name``,
          ``density``, ``shell`` and ``holes`` (in the part's own frame), ``centroid`` (own frame),
          ``radius``, ``side``, ``initial_pose``;
        - ``targets``: ``{inserting, inserted}`` assembled poses ``[x, y, theta]``;
        - ``assembly``: ``relative_pose`` (P1's frame in P2's frame), ``inserted_theta``;
        - ``stages``: list of ``name``, ``start``, ``end``, ``duration``, ``start_frame``,
          ``end_frame``, ``profile`` (words), ``magnitudes``, ``line`` (the stage's dividing line ``angle`` and
          ``offset``, drawn while the stage runs), ``end_poses`` and ``fields``
          ``{left, right}``: ``kind``, ``parameters``, ``terms`` (see :func:`describe_field`; the
          profiles read the stage-local time);
        - ``frames``: ``t`` (increasing), ``stage`` (the stage each frame is displayed in),
          ``poses`` ``{inserting, inserted}``: one ``[x, y, theta]`` frame pose per frame, and
          ``contacts``: per frame the contacts of the contact-engine step at or just before it, each
          ``[x, y, nx, ny, impulse, depth]`` (world frame, the normal from P1 into P2), else ``[]``;
        - ``events``: list of ``t``, ``kind``, ``label``, ``frame``, ``stage`` and kind-specific keys,
          sorted by time: integrator restarts, the first overlap, half-plane violations, each
          contact segment's first contact (``contact``) and the parts coming apart
          (``separation``), and the caller's ``extra_events``;
        - ``plan``: ``feasible``, ``reason``, ``symmetric``, ``inserting_side``, ``total_duration``,
          ``table`` (the text of :meth:`AssemblyPlan.table`), ``rows`` (stage, left, right,
          profile, parameters, duration) and ``checks`` (name, passed, detail, adjusted);
        - ``outcome``: ``success``, ``failure``, ``errors`` (as ``AssemblyErrors.to_dict``),
          ``tolerance`` (position, orientation, overlap), ``overlap``, ``violations``, ``warnings``
          and ``contact`` (:meth:`ContactSummary.to_dict`, None without a contact model).

    Raises
    ------
    ViewerDataError
        For ``frames`` < 2, a result whose stages do not match the plan's, a field the page cannot
        evaluate (see :func:`describe_field`), or a malformed extra event.
    """
    if not isinstance(frames, (int, np.integer)) or isinstance(frames, bool) or frames < 2:
        raise ViewerDataError(f"frames: expected an integer >= 2, got {frames!r}")
    plan_names = [s.name for s in plan.stages]
    run_names = [s.name for s in result.stages if not s.correction]
    if plan_names != run_names:
        raise ViewerDataError(f"result: its stages {run_names} are not the plan's stages {plan_names}")
    durations = [float(s.duration) for s in result.stages]
    starts = [0.0]
    for d in durations[:-1]:
        starts.append(starts[-1] + d)
    ends = [s + d for s, d in zip(starts, durations)]
    events = _execution_events(result, starts) + _contact_events(result, starts) + _feedback_events(result, starts)
    events += [_extra_event(ev, i, ends[-1]) for i, ev in enumerate(extra_events or ())]
    timeline = _frames(problem, result, starts, ends, durations, events, int(frames))
    ws = problem.workspace
    return {
        "schema": SCHEMA,
        "name": problem.name,
        "damping": _num(problem.damping),
        "workspace": {
            "width": _num(ws.width),
            "height": _num(ws.height),
            "dividing_line_x": 0.0,
            "origins": {side: _nums(ws.origin(side)) for side in SIDES},
        },
        "parts": _parts_data(problem, plan),
        "targets": {r: _nums(plan.targets[r].as_array()) for r in ROLES},
        "assembly": {"relative_pose": _nums(problem.assembly.relative_pose.as_array()),
                     "inserted_theta": _num(problem.assembly.inserted_theta)},
        "stages": _stages_data(plan, result, timeline),
        "frames": {"t": timeline["t"], "stage": timeline["display"], "poses": timeline["poses"],
                   "contacts": _frame_contacts(result, timeline["src"])},
        "events": events,
        "plan": _plan_data(plan, ends[-1]),
        "outcome": _outcome_data(problem, result),
    }


def _frames(problem, result, starts, ends, durations, events, frames: int) -> dict:
    """The frames (global times, the stage and stage-local time each is taken from, displayed stage, poses); events
    get their frame and stage."""
    # (global time, stage whose pose is shown, stage-local time) of the frames that must be exact
    fixed = [(0.0, 0, 0.0)] + [(ends[i], i, durations[i]) for i in range(len(durations))]
    for ev in events:
        i = _stage_of(ev["t"], ends)
        fixed.append((ev["t"], i, min(max(ev["t"] - starts[i], 0.0), durations[i])))
    resampled = _frame_times(result, problem, starts, frames, [f[0] for f in fixed])
    schedule = list(fixed)
    for t in resampled:
        i = _stage_of(t, ends)
        schedule.append((t, i, min(max(t - starts[i], 0.0), durations[i])))
    # fixed frames sort first among equal times, so the de-duplication below keeps them
    order = sorted(range(len(schedule)), key=lambda k: (_num(schedule[k][0]), k >= len(fixed)))
    frame_t: list[float] = []
    frame_src: list[tuple[int, float]] = []
    for k in order:
        t, i, local = schedule[k]
        if frame_t and _num(t) <= frame_t[-1]:
            continue
        frame_t.append(_num(t))
        frame_src.append((i, local))
    starts_r = [_num(s) for s in starts]
    display = [max(min(int(np.searchsorted(starts_r, t, side="right")) - 1, len(starts_r) - 1), 0) for t in frame_t]
    poses = {r: [None] * len(frame_t) for r in ROLES}
    for i, stage in enumerate(result.stages):
        ks = [k for k, (si, _) in enumerate(frame_src) if si == i]
        if not ks:
            continue
        local = np.array([frame_src[k][1] for k in ks])
        for r, tr in zip(ROLES, stage.trajectory.trajectories):
            for k, pose in zip(ks, tr.pose_at(local)):
                poses[r][k] = _nums(pose)
    frame_of = {t: k for k, t in enumerate(frame_t)}
    for ev in events:
        ev["t"] = _num(ev["t"])
        ev["frame"] = frame_of[ev["t"]]
        ev["stage"] = display[ev["frame"]]
    events.sort(key=lambda ev: (ev["t"], ev["kind"]))
    return {"t": frame_t, "src": frame_src, "display": display, "poses": poses, "frame_of": frame_of,
            "starts": starts_r, "ends": [_num(e) for e in ends], "durations": durations}


def _parts_data(problem: AssemblyProblem, plan: AssemblyPlan) -> dict:
    parts = {}
    for r in ROLES:
        part = problem.part(r)
        parts[r] = {
            "role": r,
            "label": LABELS[r],
            "name": part.name,
            "density": _num(part.density),
            "shell": _nums(part.vertices_local),
            "holes": [_nums(h) for h in part.holes_local],
            "centroid": _nums(part.centroid),
            "radius": _num(part.radius),
            "side": plan.stages[0].side_of(r) if plan.stages else problem.side_of(r),
            "initial_pose": _nums(problem.pose(r).as_array()),
        }
    return parts


def _stages_data(plan: AssemblyPlan, result: ExecutionResult, timeline: dict) -> list:
    """Each stage run (the plan's, and a closed loop's corrections): its times, frames, fields and end poses."""
    stages = []
    frame_of, starts, ends = timeline["frame_of"], timeline["starts"], timeline["ends"]
    for i, (sp, sr) in enumerate(zip(_executed_stages(plan, result), result.stages)):
        fields = {}
        for side in SIDES:
            kind = sp.fields[side]
            where = f"stage '{sp.name}', {side} half plane"
            fields[side] = {
                "kind": kind.name,
                "parameters": to_jsonable(kind.parameters),
                "terms": describe_field(kind.overlay(sp.line.region(side)), where),
            }
        stages.append({
            "name": sp.name,
            "start": starts[i],
            "end": ends[i],
            "duration": _num(timeline["durations"][i]),
            "start_frame": frame_of[starts[i]],
            "end_frame": frame_of[ends[i]],
            "profile": sp.profile,
            "magnitudes": to_jsonable(sp.magnitudes),
            "line": {"angle": _num(sp.line.angle), "offset": _num(sp.line.offset)},
            "end_poses": {r: _nums(sr.end_poses[r].as_array()) for r in ROLES},
            "fields": fields,
        })
    return stages


def _plan_data(plan: AssemblyPlan, total: float) -> dict:
    return {
        "feasible": bool(plan.feasible),
        "reason": plan.reason,
        "symmetric": bool(plan.symmetric),
        "inserting_side": plan.inserting_side,
        "total_duration": _num(total),
        "table": plan.table(),
        "rows": [{"stage": s.name, "left": s.fields["left"].name, "right": s.fields["right"].name,
                  "profile": s.profile, "parameters": to_jsonable(s.magnitudes), "duration": _num(s.duration)}
                 for s in plan.stages],
        "checks": [{"name": c.name, "passed": bool(c.passed), "detail": c.detail, "adjusted": bool(c.adjusted)}
                   for c in plan.checks],
    }


def _outcome_data(problem: AssemblyProblem, result: ExecutionResult) -> dict:
    tol = problem.tolerance
    return {
        "success": bool(result.success),
        "failure": result.failure,
        "errors": to_jsonable(result.errors.to_dict()),
        "tolerance": {"position": _num(tol.position), "orientation": _num(tol.orientation),
                      "overlap": _num(tol.overlap)},
        "overlap": None if result.overlap is None else to_jsonable(result.overlap.to_dict()),
        "violations": [to_jsonable(v.to_dict()) for v in result.violations],
        "warnings": list(result.warnings),
        "contact": None if result.contact is None else to_jsonable(result.contact.to_dict()),
        "feedback": None if result.feedback is None else to_jsonable(result.feedback.to_dict()),
    }


# ----------------------------------------------------------------------------------------------
# the page
# ----------------------------------------------------------------------------------------------


def _asset(name: str) -> str:
    return (resources.files("fieldassembly.app.viz") / "viewer_assets" / name).read_text(encoding="utf-8")


def _embed_json(data: dict) -> str:
    """JSON safe inside ``<script>``: '<', '>' and '&' become unicode escapes, valid in JSON strings."""
    text = json.dumps(to_jsonable(data), separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>{title}</title>
<style>
{css}
</style>
</head>
<body>
<header>
  <h1>{name}</h1>
  {badge}
  <span class="legend"><span class="swatch inserting"></span>P1 inserting
    <span class="swatch inserted"></span>P2 inserted <span class="swatch target"></span>target</span>
</header>
<main>
  <section id="stage-view">
    <svg id="scene" role="img" aria-label="the two parts in the workspace"></svg>
  </section>
  <aside id="side-panel">
    <table id="readout"></table>
    <fieldset id="field-toggles">
      <legend>Field of the current stage</legend>
      <label><input type="checkbox" id="show-field-left" checked> left half plane</label>
      <label><input type="checkbox" id="show-field-right" checked> right half plane</label>
      <div id="field-kinds"></div>
    </fieldset>
    <div id="events-panel"><h2>Events</h2><ol id="event-list"></ol></div>
  </aside>
</main>
<section id="controls">
  <div class="buttons">
    <button type="button" id="step-back" title="previous frame (left arrow)">&#9664;&#9664;</button>
    <button type="button" id="play" title="play / pause (space)">Play</button>
    <button type="button" id="step-forward" title="next frame (right arrow)">&#9654;&#9654;</button>
    <label>speed <select id="speed">
      <option value="0.25">0.25&times;</option><option value="0.5">0.5&times;</option>
      <option value="1" selected>1&times;</option><option value="2">2&times;</option>
      <option value="4">4&times;</option><option value="8">8&times;</option>
    </select></label>
    <button type="button" id="fit-parts" title="zoom to both parts (mouse wheel zooms, drag pans)">Fit parts</button>
    <button type="button" id="fit-workspace">Fit workspace</button>
    <span id="stage-buttons"></span>
    <span id="frame-label"></span>
  </div>
  <input type="range" id="slider" min="0" max="0" step="1" value="0" aria-label="frame">
  <div id="timeline"></div>
</section>
<section id="report">
{report}
</section>
<script type="application/json" id="viewer-data">{data}</script>
<script>
{js}
</script>
</body>
</html>
"""


def _mark(passed: bool) -> str:
    return "ok" if passed else "bad"


def _report_html(data: Mapping) -> tuple[str, str]:
    """The outcome badge and the static report (plan table, checks, outcome), as HTML."""
    esc = html.escape
    plan, outcome = data["plan"], data["outcome"]
    ok = bool(outcome["success"])
    failure = esc(str(outcome["failure"]))
    badge_text = "assembled" if ok else f"failed: {failure}"
    badge = f'<span id="outcome-badge" class="badge {_mark(ok)}">{badge_text}</span>'

    header = ("stage", "left half plane", "right half plane", "profile", "parameters", "duration")
    rows = ["<tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr>"]
    for r in plan["rows"]:
        params = ", ".join(f"{k} = {v:.6g}" for k, v in r["parameters"].items())
        cells = (r["stage"], r["left"], r["right"], r["profile"], params, f"{r['duration']:.3f}")
        rows.append("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in cells) + "</tr>")
    checks = []
    for c in plan["checks"]:
        word = "ok" if c["passed"] else "FAILED"
        adjusted = " (adjusted)" if c["adjusted"] else ""
        checks.append(f'<li><span class="{_mark(c["passed"])}">{word}</span> {esc(c["name"])}{adjusted} '
                      f'— {esc(c["detail"])}</li>')

    verdict = "The assembly succeeded." if ok else f"The assembly failed ({failure})."
    parts = [f'<p><span class="{_mark(ok)}">{verdict}</span></p>']
    if not plan["feasible"]:
        parts.append(f"<p>The plan is not feasible: {esc(str(plan['reason']))}</p>")
    tol = outcome["tolerance"]
    parts.append('<table class="errors"><tr><th>final error</th><th>value</th><th>tolerance</th></tr>')
    for label, key, bound in (("P1 in P2, position", "position", tol["position"]),
                              ("P1 in P2, angle [rad]", "orientation", tol["orientation"]),
                              ("P2 to target, position", "inserted_position", None),
                              ("P2 to target, angle [rad]", "inserted_orientation", None)):
        value = outcome["errors"][key]
        value_cell = f"<td>{value:.3e}</td>" if bound is None else \
            f'<td class="{_mark(value <= bound)}">{value:.3e}</td>'
        bound_text = "" if bound is None else f"{bound:.1e}"
        parts.append(f"<tr><td>{label}</td>{value_cell}<td>{bound_text}</td></tr>")
    parts.append("</table>")
    if outcome["overlap"]:
        ov = outcome["overlap"]
        parts.append(f"<p>First overlap in stage '{esc(str(ov['stage']))}' at stage time {ov['time']:.4f} "
                     f"(largest area {ov['max_area']:.3e}).</p>")
    contact = outcome.get("contact")
    if contact:
        if contact["touched"]:
            parts.append(f'<p id="contact-summary">Contact: first in stage \'{esc(str(contact["first_stage"]))}\' at '
                         f'stage time {contact["first_time"]:.4f}; the pair ends {esc(str(contact["pair"]))}; deepest '
                         f'penetration {contact["max_penetration"]:.3e} (slop {contact["slop"]:.3e}); '
                         f'{contact["engine_steps"]} contact-engine steps.</p>')
        else:
            parts.append('<p id="contact-summary">Contact: the parts never touched.</p>')
    if outcome["warnings"]:
        items = "".join(f"<li>{esc(w)}</li>" for w in outcome["warnings"])
        parts.append(f"<h2>Warnings</h2><ul>{items}</ul>")
    report = (f'<div><h2>Plan</h2><table id="plan-table">{"".join(rows)}</table>'
              f'<ul id="checks">{"".join(checks)}</ul>'
              f'<details><summary>plan as text</summary><pre id="plan-text">{esc(plan["table"])}</pre>'
              f'</details></div>\n<div><h2>Outcome</h2><div id="outcome">{"".join(parts)}</div></div>')
    return badge, report


def render_viewer_html(data: dict) -> str:
    """The viewer as one self-contained HTML page.

    Parameters
    ----------
    data : dict
        From :func:`build_viewer_data`.

    Returns
    -------
    str
        HTML with the style sheet and script inline and ``data`` embedded as JSON in
        ``<script type="application/json" id="viewer-data">``. The page loads nothing: no script,
        style sheet, font, image or icon from anywhere.

    Raises
    ------
    ViewerDataError
        When ``data`` is not a viewer data dict (its ``schema`` is not :data:`SCHEMA`) or holds a
        value JSON cannot carry.
    """
    if not isinstance(data, Mapping) or data.get("schema") != SCHEMA:
        raise ViewerDataError(f"data: expected the dict of build_viewer_data (schema {SCHEMA!r}), got "
                              f"{type(data).__name__} with schema {getattr(data, 'get', lambda k: None)('schema')!r}")
    try:
        embedded = _embed_json(dict(data))
    except (TypeError, ValueError) as exc:
        raise ViewerDataError(f"data: cannot be written as JSON ({exc})") from None
    name = str(data.get("name", "assembly"))
    badge, report = _report_html(data)
    return _PAGE.format(title=html.escape(f"{name} — fieldassembly viewer"), name=html.escape(name), badge=badge,
                        report=report, css=_asset("viewer.css"), js=_asset("viewer.js"), data=embedded)


def write_viewer(data: dict, path: str | Path) -> Path:
    """Write the viewer page of ``data`` (from :func:`build_viewer_data`) to ``path`` atomically.

    Returns
    -------
    Path
        ``path``.
    """
    return write_text_atomic(Path(path), render_viewer_html(data))
