"""Parts, poses, exact mass properties and polygon clipping.

Frames, units and the polygon convention are in ``docs/conventions.md``.

Mass properties come from Green's theorem on each ring, so they are exact for any simple polygon,
convex or not, with or without holes. Clipping by a half-plane uses Sutherland–Hodgman on each
ring. For a non-convex ring the clipped ring may contain zero-area "bridges" along the clip line
where the true intersection has several pieces; their boundary integrals cancel in pairs, so the
moments of the clipped ring are still exact. :func:`clip_rings_convex` repeats the half-plane clip
for every edge of a convex cell.

Angles: :func:`wrap_angle` is the one wrap of the package, into ``(-pi, pi]``: the shortest signed
turn. Polygon operations beyond moments and clipping (decomposition, Minkowski sums, sweeps,
symmetry, distance integrals) are in :mod:`fieldassembly.geometry.polygons`.
"""

from fieldassembly.geometry.clipping import (
    clip_ring_halfplane,
    clip_rings_convex,
    clip_rings_halfplane,
    convex_halfplanes,
)
from fieldassembly.geometry.moments import (
    Moments,
    ring_moments,
    rings_moments,
    signed_area,
)
from fieldassembly.geometry.part import (
    Part,
)
from fieldassembly.geometry.pose import (
    Pose,
    angle_in_period,
    rotation_matrix,
    to_local,
    to_world,
    wrap_angle,
    wrap_angles,
)

__all__ = [
    "Pose",
    "to_world",
    "to_local",
    "rotation_matrix",
    "wrap_angle",
    "wrap_angles",
    "angle_in_period",
    "Moments",
    "ring_moments",
    "rings_moments",
    "signed_area",
    "clip_ring_halfplane",
    "clip_rings_halfplane",
    "clip_rings_convex",
    "convex_halfplanes",
    "Part",
]
