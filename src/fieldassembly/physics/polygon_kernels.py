"""Compiled polygon geometry (numba): distances between two polygons, and the resultant of affine laws on a part.

Conventions: ``docs/conventions.md``. :func:`polygon_distances` serves the batch engine's hand-over search
(:mod:`fieldassembly.studies.montecarlo.handover`) and :func:`distance_function` the hybrid engine's gap event, so
that both measure one distance; :func:`affine_plan_kernel` is the compiled resultant of
:mod:`fieldassembly.physics.fields.compiled`. Loading and the signals: as in :mod:`fieldassembly.physics.kernels`,
whose :func:`~fieldassembly.physics.kernels.load` builds these too.
"""

from __future__ import annotations

import functools

import numpy as np

from fieldassembly.interrupts import deferred_signals, run_held

_run = run_held

__all__ = ["polygon_distances", "distance_function", "affine_plan_kernel"]


@functools.cache
def _distance_kernel():
    from fieldassembly.physics import _polygon_jit

    return _polygon_jit.distance_kernel


def _flat_rings(rings):
    rings = [np.asarray(r, dtype=float) for r in rings]
    verts = np.concatenate(rings)
    return (np.ascontiguousarray(verts[:, 0]), np.ascontiguousarray(verts[:, 1]),
            np.cumsum([0] + [len(r) for r in rings]))


def distance_function(rings1, rings2):
    """``distance(pose1, pose2) -> float``: :func:`polygon_distances` at one pair of ``(3,)`` frame poses, for an
    integrator's event (the kernel loaded here, stopping signals held; calling it needs no more holding)."""
    flat1, flat2 = _flat_rings(rings1), _flat_rings(rings2)
    out = np.empty(1)
    origin = np.zeros((1, 3))
    with deferred_signals():
        kernel = _distance_kernel()
        kernel(*flat1, *flat2, origin, origin, out)      # loads the machine code (a callback into Python)

    def distance(pose1, pose2) -> float:
        kernel(*flat1, *flat2, np.asarray(pose1, dtype=float).reshape(1, 3),
               np.asarray(pose2, dtype=float).reshape(1, 3), out)
        return float(out[0])

    return distance


def polygon_distances(rings1, rings2, poses1, poses2) -> np.ndarray:
    """Euclidean distances between two polygons (shell and holes each) at K pairs of poses; 0 where they meet.

    Parameters
    ----------
    rings1, rings2 : sequence of (n, 2) arrays
        Each polygon's shell first, then its holes, in its own frame.
    poses1, poses2 : (K, 3) arrays
        Each polygon's frame in the world, ``(x, y, theta)``.

    Returns
    -------
    (K,) array
        Where the polygons are disjoint, the least distance between an edge of one and an edge of the other
        (each the least of the four vertex-to-segment distances); 0 where two edges cross or a vertex of one lies
        inside the other (even-odd over its rings, which also finds one polygon wholly inside the other). Agrees
        with ``shapely.distance`` to rounding (``tests/test_kernels.py``).
    """
    poses1 = np.ascontiguousarray(poses1, dtype=float).reshape(-1, 3)
    poses2 = np.ascontiguousarray(poses2, dtype=float).reshape(-1, 3)
    out = np.empty(len(poses1))
    _run(_distance_kernel, *_flat_rings(rings1), *_flat_rings(rings2), poses1, poses2, out)
    return out


@functools.cache
def affine_plan_kernel():
    """The compiled resultant of a field whose evaluation plan is affine leaves only
    (:mod:`fieldassembly.physics.fields.compiled`): the arithmetic of ``_AffineNode.evaluate`` and
    ``PartAtPose``, in the same order, one part at one pose (``_polygon_jit.affine_kernel``, which
    ``cuts_of`` and ``piece_moments`` serve). The caller holds stopping signals while it first calls it."""
    from fieldassembly.physics import _polygon_jit

    return _polygon_jit.affine_kernel
