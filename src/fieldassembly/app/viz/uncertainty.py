"""The paper's Figure 6: enlarged robot, obstacle, C-obstacle, goal region, kernel, preimage, disk."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import shapely
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, PathPatch
from matplotlib.path import Path as MplPath

from fieldassembly.interrupts import signals_held

__all__ = ["plot_figure6"]


def _patch(geometry, **style) -> list[PathPatch]:
    out = []
    for poly in getattr(geometry, "geoms", [geometry]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        verts, codes = [], []
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)
            verts.extend(xy.tolist())
            codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY])
        out.append(PathPatch(MplPath(verts, codes), **style))
    return out


@signals_held
def plot_figure6(report, path: str | Path, title: str = "") -> Path:
    """Draw an :class:`~fieldassembly.studies.uncertainty.assembly.UncertaintyReport` like the paper's Figure 6.

    Panel (a): the robot (P1) enlarged for the orientation uncertainty, with the paper's two-extreme
    box. Panel (b): the obstacle (P2). Panel (c): C-obstacle, goal region, goal kernel, preimage of
    the kernel, and the uncertainty disk about the nominal start of the final push, with the
    commanded direction and the velocity cone.
    """
    cs = report.cspace
    fig = Figure(figsize=(13, 8.5), dpi=100)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1.3])
    ax_a = fig.add_subplot(grid[0, 0])
    ax_b = fig.add_subplot(grid[0, 1])
    ax_c = fig.add_subplot(grid[0, 2])
    ax_d = fig.add_subplot(grid[1, :])
    for p in _patch(cs.enlarged_robot.region, facecolor="#fdd49e", edgecolor="#d95f02", lw=1.2,
                    label=f"enlarged robot (phi = {report.model.orientation_uncertainty:.3g})"):
        ax_a.add_patch(p)
    for p in _patch(cs.robot, facecolor="none", edgecolor="black", lw=1.0, label="robot at theta"):
        ax_a.add_patch(p)
    for p in _patch(cs.paper_box, facecolor="none", edgecolor="#7570b3", lw=1.0, ls="--",
                    label="paper's two-extreme box"):
        ax_a.add_patch(p)
    ax_a.plot(0, 0, "k+", ms=8)
    ax_a.set_title("(a) robot P1 enlarged for orientation uncertainty", fontsize=9)
    for p in _patch(cs.obstacle, facecolor="#1b9e77", edgecolor="black", alpha=0.8, label="obstacle P2"):
        ax_b.add_patch(p)
    for p in _patch(cs.assembled, facecolor="#d95f02", edgecolor="black", alpha=0.4, label="P1 assembled"):
        ax_b.add_patch(p)
    ax_b.set_title("(b) obstacle P2 (P1 assembled)", fontsize=9)
    layers = [
        (cs.c_obstacle, dict(facecolor="#cccccc", edgecolor="#555555", lw=0.8, label="C-obstacle")),
        (cs.goal_region, dict(facecolor="#b2df8a", edgecolor="#33a02c", lw=0.8, alpha=0.9, label="goal region")),
        (report.preimage, dict(facecolor="#fb9a99", edgecolor="#e31a1c", lw=1.5, alpha=0.35,
                               label="preimage of the kernel")),
        (cs.goal_kernel, dict(facecolor="#1f78b4", edgecolor="#1f78b4", lw=0.8, alpha=0.8, label="goal kernel")),
    ]
    r = report.model.position_uncertainty
    eps = report.model.velocity_uncertainty
    span = 0.25 * max(np.ptp(np.asarray(cs.c_obstacle.bounds).reshape(2, 2), axis=0))
    for ax in (ax_c, ax_d):
        for geom, style in layers:
            if geom is not None:
                for p in _patch(geom, **style):
                    ax.add_patch(p)
        ax.add_patch(Circle(report.start, max(r, 1e-9), facecolor="#ffff99", edgecolor="black", lw=1.0,
                            label=f"uncertainty disk r = {r:.3g}"))
        ax.plot(*report.start, "k.", ms=4)
        for a in (report.direction - eps, report.direction, report.direction + eps):
            ax.annotate("", xy=report.start + span * np.array([math.cos(a), math.sin(a)]), xytext=report.start,
                        arrowprops=dict(arrowstyle="->", color="black" if a == report.direction else "0.5", lw=0.8))
    bounds = shapely.union_all([g for g in (cs.c_obstacle, report.preimage, shapely.Point(report.start).buffer(r))
                                if g is not None]).bounds
    for ax, geoms in ((ax_a, [cs.enlarged_robot.region, cs.paper_box]), (ax_b, [cs.obstacle, cs.assembled])):
        b = shapely.union_all(geoms).bounds
        pad = 0.1 * max(b[2] - b[0], b[3] - b[1])
        ax.set_xlim(b[0] - pad, b[2] + pad)
        ax.set_ylim(b[1] - pad, b[3] + pad)
    pad = 0.05 * max(bounds[2] - bounds[0], bounds[3] - bounds[1])
    ax_c.set_xlim(bounds[0] - pad, bounds[2] + pad)
    ax_c.set_ylim(bounds[1] - pad, bounds[3] + pad)
    near = shapely.box(*cs.goal_region.bounds).buffer(1.5 * max(cs.goal_region.bounds[2] - cs.goal_region.bounds[0],
                                                              cs.goal_region.bounds[3] - cs.goal_region.bounds[1], r))
    zb = near.bounds
    ax_d.set_xlim(zb[0], zb[2])
    ax_d.set_ylim(zb[1], zb[3])
    verdict = "guaranteed" if report.guaranteed else "not guaranteed"
    g = report.analysis.guarantee
    margin = "" if g is None else f", margin {g.margin:.3g}"
    ax_c.set_title(f"(c) C-space of the final push: {verdict}{margin}", fontsize=9)
    crossed = "" if g is None or g.crossed is None else f"; first boundary crossed: {g.crossed.kind}"
    ax_d.set_title(f"(d) near the goal: delta = {cs.size_difference_rate:.3g} ({cs.classification} assembly), "
                   f"phi = {report.model.orientation_uncertainty:.3g}, eps = {eps:.3g}{crossed}", fontsize=9)
    for ax in (ax_a, ax_b, ax_c, ax_d):
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    for ax in (ax_a, ax_b, ax_d):
        ax.legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)
