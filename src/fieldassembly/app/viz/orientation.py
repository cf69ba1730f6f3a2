"""Figure: potential and torque of a part against its orientation, one column per field.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no global
backend change). The data come from :func:`fieldassembly.studies.statics.orientation_landscape`.
Conventions: ``docs/conventions.md``.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fieldassembly.errors import InvalidGeometryError
from fieldassembly.geometry.part import Part
from fieldassembly.physics.fields.base import Field
from fieldassembly.studies.statics import OrientationLandscape, default_landscape_fields, orientation_landscape

__all__ = ["plot_orientation_landscapes"]

_STYLE = {"stable": dict(marker="o", color="#1b9e77", label="stable"),
          "unstable": dict(marker="o", mfc="white", color="#d95f02", label="unstable")}


def _mark(ax, landscape: OrientationLandscape, values: np.ndarray) -> None:
    for eq in landscape.equilibria:
        if eq.stability == "neutral":
            lo, hi = eq.theta_range
            ax.axvspan(lo, hi, color="0.85", zorder=0, label="neutral")
            continue
        y = float(np.interp(eq.pose.theta, landscape.thetas, values))
        ax.plot([eq.pose.theta], [y], linestyle="none", markersize=6, zorder=3, **_STYLE[eq.stability])


def plot_orientation_landscapes(part: Part, fields: Mapping[str, Field] | None = None, *, samples: int = 361,
                                title: str | None = None) -> Figure:
    """Potential (top) and torque (bottom) of ``part`` against orientation for each field.

    Parameters
    ----------
    part : Part
    fields : mapping of str to Field, optional
        Label → field. Defaults to the four fields the paper compares
        (:func:`fieldassembly.studies.statics.default_landscape_fields`): curl, squeeze, elliptic and radial
        plus gravity.
    samples : int
        Orientations on [0, 2 pi].
    title : str, optional
        Figure title (defaults to the part's name).

    Returns
    -------
    matplotlib.figure.Figure
        Stable orientations are filled circles, unstable ones open circles, a neutral continuum a
        grey band. A field without a potential (the curl) shows its torque only.
    """
    if not isinstance(part, Part):
        raise InvalidGeometryError(f"part: expected a Part, got {type(part).__name__}")
    fields = dict(default_landscape_fields() if fields is None else fields)
    landscapes = [orientation_landscape(part, f, name=name, samples=samples) for name, f in fields.items()]
    n = len(landscapes)
    fig = Figure(figsize=(3.2 * n, 5.2), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, n, sharex=True, squeeze=False)
    ticks = [0, math.pi / 2, math.pi, 3 * math.pi / 2, 2 * math.pi]
    labels = ["0", "π/2", "π", "3π/2", "2π"]
    for col, land in enumerate(landscapes):
        top, bottom = axes[0, col], axes[1, col]
        top.set_title(land.name)
        if land.energy is not None:
            top.plot(land.thetas, land.energy, color="0.2", lw=1.2)
            _mark(top, land, land.energy)
        else:
            top.text(0.5, 0.5, "no potential\n(curl part)", ha="center", va="center", transform=top.transAxes,
                     color="0.4")
            top.set_yticks([])
        bottom.plot(land.thetas, land.torque, color="0.2", lw=1.2)
        bottom.axhline(0.0, color="0.6", lw=0.8)
        _mark(bottom, land, land.torque)
        bottom.set_xticks(ticks, labels)
        bottom.set_xlabel("orientation θ (rad)")
        if col == 0:
            top.set_ylabel("potential U*(θ)")
            bottom.set_ylabel("torque τ(θ)")
    handles, names = [], []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in names:
                handles.append(h)
                names.append(lab)
    if handles:
        fig.legend(handles, names, loc="lower center", ncol=len(names), frameon=False)
    fig.suptitle(title or part.name)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    return fig
