"""Figures of Monte Carlo runs and sweeps: error histograms and robustness maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fieldassembly.interrupts import signals_held

__all__ = ["plot_error_histograms", "plot_robustness_map"]


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


@signals_held
def plot_error_histograms(data: dict, spec, path: str | Path, position_tolerance: float,
                          orientation_tolerance: float) -> Path:
    """Histograms of the final position and orientation errors (log scale), tolerances marked."""
    fig = _figure(10, 3.8)
    axes = fig.subplots(1, 2)
    for ax, key, tol, label in ((axes[0], "position_error", position_tolerance, "final position error"),
                                (axes[1], "orientation_error", orientation_tolerance, "final orientation error [rad]")):
        values = np.asarray(data[key], dtype=float)
        values = np.maximum(values, 1e-16)
        lo = min(values.min(), tol) / 2
        hi = max(values.max(), tol) * 2
        bins = np.logspace(np.log10(lo), np.log10(hi), 50)
        ok = np.asarray(data["success"]) > 0.5
        ax.hist([values[ok], values[~ok]], bins=bins, stacked=True, color=["#1b9e77", "#d95f02"],
                label=["success", "failure"])
        ax.axvline(tol, color="black", ls="--", lw=1, label="tolerance")
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("trials")
        ax.legend(fontsize=8)
    n = len(data["trial"])
    rate = float(np.mean(np.asarray(data["success"]) > 0.5)) if n else 0.0
    fig.suptitle(f"{n} trials (seed {spec.seed}): success rate {rate:.4f}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


@signals_held
def plot_robustness_map(axes_values: list[tuple[str, np.ndarray]], rates: np.ndarray, path: str | Path,
                        title: str) -> Path:
    """A heatmap of the success rate over a 2-D grid (a line for a 1-D grid)."""
    fig = _figure(7, 5)
    ax = fig.add_subplot(1, 1, 1)
    if len(axes_values) == 1:
        name, values = axes_values[0]
        ax.plot(values, rates, "o-")
        ax.set_xlabel(name)
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.02, 1.02)
    else:
        (xname, xs), (yname, ys) = axes_values[:2]
        grid = rates.reshape(len(xs), len(ys)).T
        mesh = ax.pcolormesh(_edges(xs), _edges(ys), grid, vmin=0.0, vmax=1.0, cmap="viridis", shading="flat")
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                ax.text(x, y, f"{grid[j, i]:.2f}", ha="center", va="center", fontsize=7,
                        color="white" if grid[j, i] < 0.6 else "black")
        fig.colorbar(mesh, ax=ax, label="success rate")
        ax.set_xlabel(xname)
        ax.set_ylabel(yname)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return Path(path)


def _edges(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    if len(values) == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = (values[1:] + values[:-1]) / 2
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])
