"""Figures of a planned and executed assembly: snapshots, field quivers, trajectories, animation.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no global
backend change). Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath

from fieldassembly.assembly.execution import ExecutionResult
from fieldassembly.assembly.planning import AssemblyPlan, StageKind
from fieldassembly.assembly.problem import ROLES, SIDES, AssemblyProblem, Role, Side
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.interrupts import deferred_signals, signals_held
from fieldassembly.physics.dynamics import pose_from_state

__all__ = ["plot_snapshots", "plot_fields", "plot_trajectory", "animate_assembly", "part_patch"]

COLORS = {"inserting": "#d95f02", "inserted": "#1b9e77"}
LABELS = {"inserting": "P1 (inserting)", "inserted": "P2 (inserted)"}


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def part_patch(part: Part, pose: Pose, color: str, alpha: float = 0.75, **kwargs) -> PathPatch:
    """A filled patch of a posed part, holes included."""
    rings = [pose.to_world(part.vertices_local)] + [pose.to_world(h[::-1]) for h in part.holes_local]
    verts, codes = [], []
    for ring in rings:
        verts.extend(ring.tolist() + [ring[0].tolist()])
        codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(ring) - 1) + [MplPath.CLOSEPOLY])
    return PathPatch(MplPath(verts, codes), facecolor=color, edgecolor="black", alpha=alpha, lw=0.8, **kwargs)


def _workspace_axes(ax, problem: AssemblyProblem, title: str) -> None:
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    ax.set_xlim(-w, w)
    ax.set_ylim(-h, h)
    ax.set_aspect("equal")
    ax.axvline(0.0, color="0.35", lw=1.0, ls="--")
    for side in SIDES:
        o = problem.workspace.origin(side)
        ax.plot(o[0], o[1], marker="+", color="0.4", ms=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def _draw_line(ax, problem: AssemblyProblem, line) -> None:
    """A stage's dividing line ``n · p = offset`` across the workspace (a separation stage's, at any angle)."""
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    n = line.normal
    foot, t = n * line.offset, np.array([-n[1], n[0]])
    ends = foot + np.outer([-2 * (w + h), 2 * (w + h)], t)
    ax.plot(ends[:, 0], ends[:, 1], color="tab:purple", lw=1.0, ls="-.")
    ax.set_xlim(-w, w)
    ax.set_ylim(-h, h)


def _quiver(ax, field, problem: AssemblyProblem, time: float, n: int = 17, **kwargs) -> None:
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    xs, ys = np.meshgrid(np.linspace(-w, w, 2 * n), np.linspace(-h, h, n))
    pts = np.stack([xs, ys], axis=-1)
    f = field.force_density(pts, time)
    mag = np.hypot(f[..., 0], f[..., 1])
    live = mag > 1e-12 * max(mag.max(), 1e-300)
    if live.any():
        ax.quiver(xs[live], ys[live], f[..., 0][live], f[..., 1][live], color="0.45", angles="xy", pivot="mid",
                  width=0.003, **kwargs)


def _draw_parts(ax, problem: AssemblyProblem, poses: dict, alpha: float = 0.8) -> None:
    for role in ROLES:
        ax.add_patch(part_patch(problem.part(role), Pose.coerce(poses[role]), COLORS[role], alpha))


def _poses_at(result: ExecutionResult, stage_index: int, time: float, problem: AssemblyProblem) -> dict:
    traj = result.stages[stage_index].trajectory
    t = min(max(time, traj.times[0]), traj.times[-1])
    return {r: pose_from_state(problem.part(r), traj.trajectories[i].state_at(t)) for i, r in enumerate(ROLES)}


def _draw_contacts(ax, result: ExecutionResult, scale: float) -> None:
    """The contacts at the end: points, and the normal impulses as ticks along the normals (longest = scale)."""
    contact = result.contact
    if contact is None or not contact.final:
        return
    points = np.array([p.point_world for p in contact.final])
    normals = np.array([p.normal_world for p in contact.final])
    impulses = np.array([p.impulse for p in contact.final])
    length = scale * impulses / max(float(impulses.max()), 1e-300)
    ax.plot(points[:, 0], points[:, 1], "o", color="#e31a1c", ms=3.5, zorder=5, label="contacts")
    ax.quiver(points[:, 0], points[:, 1], normals[:, 0] * length, normals[:, 1] * length, angles="xy",
              scale_units="xy", scale=1.0, color="#e31a1c", width=0.006, zorder=5)
    ax.text(0.02, 0.98, f"{len(points)} contact point(s), {contact.pair}; largest impulse {impulses.max():.2e}",
            transform=ax.transAxes, fontsize=6.5, va="top", color="#e31a1c")


@signals_held
def plot_snapshots(problem: AssemblyProblem, plan: AssemblyPlan, result: ExecutionResult, path: str | Path) -> Path:
    """The paper's Figure 1 panels (a)–(f): initial, centered, curl applied, oriented, push applied, assembled."""
    # the result's stages are the plan's, with a closed loop's corrections between them
    in_plan = [i for i, s in enumerate(result.stages) if not s.correction]
    i_rot = in_plan[plan.stages.index(plan.stage(StageKind.ROTATION))]
    i_center = in_plan[plan.stages.index(plan.stage(StageKind.CENTERING))]
    separations = [s for s in plan.stages if s.kind == StageKind.SEPARATION]
    i_push = in_plan[plan.final_push_index]
    rot_plan = plan.stages[plan.stages.index(plan.stage(StageKind.ROTATION))]
    push_plan = result.stages[i_push].stage or plan.final_push
    t_curl = 0.5 * rot_plan.acting(Role.INSERTING).active_end
    t_push = 0.5 * push_plan.acting(Role.INSERTING).active_end
    panels = [
        ("(a) initial" + (", separation line" if separations else ""), {r: problem.pose(r) for r in ROLES}, None,
         0.0),
        (("(b) separated, centered" if separations else "(b) centered") + " (radial)", result.stages[i_center].end_poses,
         None, 0.0),
        ("(c) curl applied", _poses_at(result, i_rot, t_curl, problem), rot_plan.world_field(), t_curl),
        ("(d) oriented", result.stages[i_rot].end_poses, None, 0.0),
        ("(e) push applied", _poses_at(result, i_push, t_push, problem), push_plan.world_field(), t_push),
        ("(f) assembled", result.final_poses, None, 0.0),
    ]
    fig = _figure(12, 5.6)
    axes = fig.subplots(2, 3)
    for ax, (title, poses, fld, t) in zip(axes.ravel(), panels):
        _workspace_axes(ax, problem, title)
        if fld is not None:
            _quiver(ax, fld, problem, t, n=11)
        _draw_parts(ax, problem, poses)
    for stage in separations:
        _draw_line(axes[0, 0], problem, stage.line)
    _draw_contacts(axes[1, 2], result, 0.25 * min(problem.inserting.radius, problem.inserted.radius))
    axes[0, 0].legend(handles=[part_patch(problem.part(r), Pose(0, 0, 0), COLORS[r]) for r in ROLES],
                      labels=[LABELS[r] for r in ROLES], fontsize=7, loc="lower left")
    verdict = "succeeded" if result.success else f"failed ({result.failure})"
    fig.suptitle(f"{problem.name}: assembly {verdict}; final error {result.errors.position:.2e} (position), "
                 f"{result.errors.orientation:.2e} rad", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


@signals_held
def plot_fields(problem: AssemblyProblem, plan: AssemblyPlan, path: str | Path) -> Path:
    """Quiver plots of each stage's fields at the stage start, as in the paper's Figure 2."""
    fig = _figure(4.2 * len(plan.stages), 3.4)
    axes = np.atleast_1d(fig.subplots(1, len(plan.stages)))
    for ax, stage in zip(axes, plan.stages):
        kinds = f"left: {stage.fields[Side.LEFT].name} | right: {stage.fields[Side.RIGHT].name}"
        _workspace_axes(ax, problem, f"{stage.name}\n{kinds}")
        _quiver(ax, stage.world_field(), problem, 0.0)
        poses = dict(stage.predicted_end)
        _draw_parts(ax, problem, poses, alpha=0.25)
    fig.suptitle(f"{problem.name}: fields of each stage at t = 0 (parts at their predicted end of stage)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


@signals_held
def plot_trajectory(problem: AssemblyProblem, plan: AssemblyPlan, result: ExecutionResult, path: str | Path) -> Path:
    """Centroid paths in the workspace, and x, y, theta of both parts against time."""
    fig = _figure(12, 6.5)
    grid = fig.add_gridspec(3, 2)
    ax_path = fig.add_subplot(grid[:, 0])
    _workspace_axes(ax_path, problem, "centroid paths")
    offset = 0.0
    series = {r: [] for r in ROLES}
    stage_starts = []
    for stage in result.stages:
        stage_starts.append(offset)
        for i, r in enumerate(ROLES):
            tr = stage.trajectory.trajectories[i]
            series[r].append(np.column_stack([tr.times + offset, tr.states[:, :3]]))
        offset += stage.duration
    for r in ROLES:
        data = np.concatenate(series[r])
        ax_path.plot(data[:, 1], data[:, 2], color=COLORS[r], lw=1.2, label=LABELS[r])
        ax_path.plot(data[0, 1], data[0, 2], "o", color=COLORS[r], ms=4)
    _draw_parts(ax_path, problem, result.final_poses, alpha=0.35)
    ax_path.legend(fontsize=7, loc="lower left")
    for row, (label, col) in enumerate([("x", 1), ("y", 2), ("theta [rad]", 3)]):
        ax = fig.add_subplot(grid[row, 1])
        for r in ROLES:
            data = np.concatenate(series[r])
            ax.plot(data[:, 0], data[:, col], color=COLORS[r], lw=1.0)
        for t0, stage in zip(stage_starts, result.stages):
            ax.axvline(t0, color="0.7", lw=0.7)
            if row == 0:
                ax.text(t0, 1.0, f" {stage.name}", transform=ax.get_xaxis_transform(), fontsize=6, va="top")
        for t_sense in _sensing_times(result, stage_starts):
            ax.axvline(t_sense, color="#6a3d9a", lw=0.6, ls=":")
        for t0, stage in zip(stage_starts, result.stages):
            if stage.correction:
                ax.axvspan(t0, t0 + stage.duration, color="#6a3d9a", alpha=0.08, lw=0)
        for t_contact, name in _contact_times(result, stage_starts):
            ax.axvline(t_contact, color="#e31a1c", lw=0.8, ls="--")
            if row == 0:
                ax.text(t_contact, 0.85, f" {name}", transform=ax.get_xaxis_transform(), fontsize=6, va="top",
                        color="#e31a1c")
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
    ax.set_xlabel("time", fontsize=8)
    title = "stage boundaries in grey" + ("; contact events dashed red" if result.contact is not None else "") + \
        ("; sensings dotted purple, corrections shaded" if result.feedback is not None else "")
    fig.suptitle(f"{problem.name}: trajectories ({title})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def _sensing_times(result: ExecutionResult, stage_starts: list[float]) -> list[float]:
    """The closed loop's sensings on the plan's clock."""
    if result.feedback is None:
        return []
    return [stage_starts[s["stage_index"]] + float(s["time"]) for s in result.feedback.sensings
            if s.get("stage_index") is not None and 0 <= s["stage_index"] < len(stage_starts)]


def _contact_times(result: ExecutionResult, stage_starts: list[float]) -> list[tuple[float, str]]:
    """The contact events on the plan's clock: the first contact of each contact-engine run."""
    out = []
    for start, stage in zip(stage_starts, result.stages):
        report = stage.trajectory.contact
        if report is None:
            continue
        for run in report.runs:
            if run.first_contact_time is not None:
                out.append((start + run.first_contact_time, "first contact"))
    return out


def animate_assembly(problem: AssemblyProblem, plan: AssemblyPlan, result: ExecutionResult, path: str | Path,
                     frames: int = 90, fps: int = 15) -> Path:
    """A GIF of the whole execution, each stage given frames in proportion to the square root of its length."""
    weights = np.sqrt([s.duration for s in result.stages])
    counts = np.maximum(8, np.round(frames * weights / weights.sum())).astype(int)
    schedule = []
    for index, (stage, count) in enumerate(zip(result.stages, counts)):
        for t in np.linspace(0.0, stage.duration, count, endpoint=index == len(result.stages) - 1):
            schedule.append((index, float(t)))
    fig = _figure(7, 3.8)
    ax = fig.add_subplot(1, 1, 1)

    def draw(frame: int):
        index, t = schedule[frame]
        ax.clear()
        stage = result.stages[index].stage or plan.stages[index]
        _workspace_axes(ax, problem, f"{problem.name} — stage {index + 1}: {stage.name}, t = {t:6.2f}")
        _quiver(ax, stage.world_field(), problem, t, n=9)
        _draw_parts(ax, problem, _poses_at(result, index, t, problem))
        return []

    # matplotlib frees its transforms in weakref callbacks, which would discard a stop: signals are held while the
    # frames are drawn and acted on between two frames
    with deferred_signals() as latch:
        def frame_checked(frame: int):
            latch.deliver()
            return draw(frame)

        anim = animation.FuncAnimation(fig, frame_checked, frames=len(schedule), blit=False)
        try:
            anim.save(str(path), writer=animation.PillowWriter(fps=fps))
        finally:
            del anim
            gc.collect()
    return Path(path)
