"""Discrete actuator arrays: a continuous field turned into per-cell constant forces.

Frames, units and symbols are in ``docs/conventions.md``.

Real hardware (MEMS cilia, air jets, wheels) is a grid of actuators, each pushing with one force
over its cell. An :class:`ActuatorArray` of pitch ``h`` covers a rectangular extent with square
cells; a *rule* turns the continuous field into one force per unit area per cell, optionally
perturbed by a fixed, seeded per-actuator error and clipped at a per-actuator saturation.

Resultants are exact. The force is constant on each cell, so the piece of the part inside cell
``b`` contributes ``F_b = S_b f_b`` and, about the part's centroid ``c``,
``T_b = (∫_piece (p - c) dA) × f_b``. Two vectorized ways to get the sums, both exact:

* ``method="clip"``: clip the posed part by every cell of its bounding box at once (a fixed-size
  Sutherland–Hodgman, :func:`clip_batch`) and take the pieces' moments by Green's theorem
  (:func:`fieldassembly.geometry.ring_moments`, batched). Work ~ N area / h².
* ``method="edges"`` (default): in each row of cells the force depends on x only, so its primitive
  ``G(x) = ∫^x f`` is piecewise linear and ``∫_part f dA = ∮ G dy`` (Green's theorem again). With the
  part's edges split at the grid lines every piece lies in one cell, where the trapezoid rule (force)
  and Simpson's rule (torque) are exact. Work ~ N + perimeter / h, about 15 times faster at h = 1/40
  of the part.

Sampling a field at cell centers makes it a *different* field: the array exerts torques and forces
the continuous field does not (a radial field on an array turns parts, an elliptic field's stable
orientation can turn unstable, Luntz, Messner and Choset 2001). As h → 0 the errors of the curl's
torque and of the radial force are ``∫_part grad(phi) · grad(psi)`` with ``psi = |p - c_b|²/2`` the
cell-periodic sawtooth; by the divergence theorem its cell mean ``h²/12`` drops out, so what is left
comes from the fluctuation of ``psi`` along the boundary: O(h²) from edges parallel to the grid lines
(it depends on where they sit in their cells) and about O(h³) from oblique edges
(``benchmarks/actuator_convergence.py`` measures orders between 2 and 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np
from scipy import special

from fieldassembly.errors import InvalidFieldError
from fieldassembly.geometry.moments import ring_moments
from fieldassembly.geometry.part import Part
from fieldassembly.geometry.pose import Pose
from fieldassembly.physics.fields.affine import AffineField
from fieldassembly.physics.fields.base import Field, FieldSum, Wrench
from fieldassembly.physics.fields.regions import Region
from fieldassembly.validators import nonnegative, positive

__all__ = ["ActuatorArray", "clip_batch", "RULES", "METHODS"]

RULES = ("center", "average")
METHODS = ("edges", "clip")
_MAX_CELLS = 50_000_000


def clip_batch(rings: np.ndarray, normal: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Clip a batch of open rings by half-planes ``normal · p <= offset``, keeping exact moments.

    Parameters
    ----------
    rings : (..., N, 2) array
        One ring per batch entry, any orientation.
    normal : (2,) or (..., 2) array
        Unit normals (one for all, or one per ring).
    offset : float or (...,) array
        Offsets, one per ring (broadcast).

    Returns
    -------
    (..., 2N, 2) array
        Each edge emits two points: its start (or, if outside, the start's projection onto the
        line) and its crossing with the line (or a repeat). Outside stretches collapse onto the
        line, where every moment form is exact, so the Green's-theorem moments of the output are
        those of the clipped region: this is Sutherland–Hodgman with fixed-size output.
    """
    normal = np.asarray(normal, dtype=float)
    offset = np.asarray(offset, dtype=float)
    d = np.einsum("...nk,...k->...n", rings, np.broadcast_to(normal, rings.shape[:-2] + (2,))) - offset[..., None]
    inside = d <= 0.0
    nxt = np.roll(rings, -1, axis=-2)
    d_next = np.roll(d, -1, axis=-1)
    n_b = np.broadcast_to(normal, rings.shape[:-2] + (2,))[..., None, :]
    start = np.where(inside[..., None], rings, rings - d[..., None] * n_b)
    crossing = inside != np.roll(inside, -1, axis=-1)
    denom = np.where(crossing, d - d_next, 1.0)
    frac = np.where(crossing, d / denom, 0.0)
    cross_pt = rings + (nxt - rings) * frac[..., None]
    second = np.where(crossing[..., None], cross_pt, start)
    out = np.stack([start, second], axis=-2)
    return out.reshape(rings.shape[:-2] + (2 * rings.shape[-2], 2))


def _split_at_grid(rings, origin: np.ndarray, pitch: float) -> list[np.ndarray]:
    """Each ring with a vertex added wherever an edge crosses a grid line (lines at origin + k pitch)."""
    out = []
    for ring in rings:
        ring = np.asarray(ring, dtype=float)
        u = (ring - origin) / pitch
        v = np.roll(u, -1, axis=0)
        ids = [np.arange(len(u))]
        ts = [np.zeros(len(u))]
        for k in range(2):
            lo, hi = np.minimum(u[:, k], v[:, k]), np.maximum(u[:, k], v[:, k])
            first = np.floor(lo) + 1.0
            count = np.maximum(np.ceil(hi) - first, 0).astype(int)
            if count.sum() == 0:
                continue
            edge = np.repeat(np.arange(len(u)), count)
            offsets = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
            lines = first[edge] + offsets
            ids.append(edge)
            ts.append((lines - u[edge, k]) / (v[edge, k] - u[edge, k]))
        edge = np.concatenate(ids)
        t = np.concatenate(ts)
        order = np.lexsort((t, edge))
        edge, t = edge[order], t[order]
        out.append(ring[edge] + t[:, None] * (np.roll(ring, -1, axis=0)[edge] - ring[edge]))
    return out


def _wrench_by_edges(rings, c: np.ndarray, origin: np.ndarray, pitch: float, forces: np.ndarray) -> Wrench:
    """Exact resultant of per-cell constant forces by Green's theorem on row-wise primitives.

    In each row band f depends on x only, so ``G(x) = ∫^x f ds`` is piecewise linear and
    ``∫_P f dA = ∮ G dy``. With every edge split at the grid lines, each piece lies in one cell, where
    G is linear (the trapezoid rule is exact) and the torque primitives are quadratic (Simpson is
    exact). Work is proportional to the number of edge pieces, about N + perimeter / h.
    """
    rows, cols = forces.shape[:2]
    fx, fy = forces[..., 0], forces[..., 1]
    x_left = origin[0] + np.arange(cols) * pitch
    x_mid = x_left + 0.5 * pitch
    zero = np.zeros((rows, 1))
    # primitives at the left edge of each cell: ∫ f_x, ∫ f_y, ∫ (s - cx) f_y
    gx0 = np.concatenate([zero, np.cumsum(fx * pitch, axis=1)[:, :-1]], axis=1)
    gy0 = np.concatenate([zero, np.cumsum(fy * pitch, axis=1)[:, :-1]], axis=1)
    hy0 = np.concatenate([zero, np.cumsum(fy * pitch * (x_mid - c[0]), axis=1)[:, :-1]], axis=1)
    x_hi = origin[0] + cols * pitch
    force = np.zeros(2)
    torque = 0.0
    for ring in _split_at_grid(rings, origin, pitch):
        p0 = ring
        p1 = np.roll(ring, -1, axis=0)
        dy = p1[:, 1] - p0[:, 1]
        pm = 0.5 * (p0 + p1)
        row = np.floor((pm[:, 1] - origin[1]) / pitch).astype(int)
        keep = (dy != 0.0) & (row >= 0) & (row < rows)
        if not keep.any():
            continue
        p0, p1, pm, dy, row = p0[keep], p1[keep], pm[keep], dy[keep], row[keep]
        col = np.clip(np.floor((pm[:, 0] - origin[0]) / pitch).astype(int), 0, cols - 1)
        left = x_left[col]
        fxs, fys = fx[row, col], fy[row, col]

        def primitives(x: np.ndarray):
            # outside the covered columns f is zero, so the primitives are constant there
            xc = np.clip(x, origin[0], x_hi)
            s = np.clip(xc - left, 0.0, pitch)
            g_x = gx0[row, col] + fxs * s
            g_y = gy0[row, col] + fys * s
            h_y = hy0[row, col] + 0.5 * fys * ((left + s - c[0]) ** 2 - (left - c[0]) ** 2)
            return g_x, g_y, h_y

        gx_a, gy_a, hy_a = primitives(p0[:, 0])
        gx_b, gy_b, hy_b = primitives(p1[:, 0])
        gx_m, _, hy_m = primitives(pm[:, 0])
        force += np.array([np.sum(0.5 * (gx_a + gx_b) * dy), np.sum(0.5 * (gy_a + gy_b) * dy)])
        # T = ∫ (x - cx) f_y - (y - cy) f_x dA = ∮ H_y dy - ∮ (y - cy) G_x dy
        simpson_h = (hy_a + 4.0 * hy_m + hy_b) / 6.0
        simpson_k = ((p0[:, 1] - c[1]) * gx_a + 4.0 * (pm[:, 1] - c[1]) * gx_m + (p1[:, 1] - c[1]) * gx_b) / 6.0
        torque += float(np.sum((simpson_h - simpson_k) * dy))
    return Wrench(force, torque)


def _wrench_by_clipping(rings, c: np.ndarray, origin: np.ndarray, pitch: float, forces: np.ndarray) -> Wrench:
    """The same resultant by clipping the part with every cell (Sutherland–Hodgman, batched)."""
    rows, cols = forces.shape[:2]
    lo = origin + np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), axis=-1) * pitch - c
    force = np.zeros(2)
    torque = 0.0
    for ring in rings:
        pieces = np.broadcast_to(ring - c, (rows, cols) + ring.shape)
        pieces = clip_batch(pieces, np.array([1.0, 0.0]), lo[..., 0] + pitch)
        pieces = clip_batch(pieces, np.array([-1.0, 0.0]), -lo[..., 0])
        pieces = clip_batch(pieces, np.array([0.0, 1.0]), lo[..., 1] + pitch)
        pieces = clip_batch(pieces, np.array([0.0, -1.0]), -lo[..., 1])
        raw = ring_moments(pieces)  # about the centroid: [S_b, ∫(x - cx), ∫(y - cy), ...]
        force += np.einsum("ji,jik->k", raw[..., 0], forces)
        torque += float(np.sum(raw[..., 1] * forces[..., 1] - raw[..., 2] * forces[..., 0]))
    return Wrench(force, torque)


def _gauss_square(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss–Legendre points on [-1/2, 1/2]² and weights summing to 1."""
    x, w = special.roots_legendre(order)
    xx, yy = np.meshgrid(x / 2.0, x / 2.0, indexing="ij")
    ww = np.outer(w, w) / 4.0
    return np.stack([xx.ravel(), yy.ravel()], axis=-1), ww.ravel()


@dataclass(frozen=True, eq=False)
class ActuatorArray(Field):
    """A grid of actuators of pitch ``h``, each exerting one constant force per unit area on its cell.

    Parameters
    ----------
    field : Field
        The continuous field the array implements (any field, static or dynamic).
    pitch : float
        Cell side h, > 0 (length units).
    extent : (xmin, xmax, ymin, ymax)
        The rectangle the array covers; its width and height must be whole multiples of ``pitch``
        (to 1e-9 relative). Cells have a corner at ``(xmin, ymin)``; outside the extent the force is
        zero.
    rule : {"center", "average"}
        ``"center"``: the field sampled at the cell center. ``"average"``: the field averaged over the
        cell; exact (by clipping the cell to the field's region) for affine fields, tensor
        Gauss–Legendre of ``quadrature_order`` points per direction for any other field. For an
        affine field on cells its region does not cut, the two rules agree (the cell center is the
        cell centroid).
    saturation : float, optional
        Largest force per unit area an actuator can exert; larger commands are scaled down along
        their direction.
    gain_noise, angle_noise : float
        Standard deviations of a fixed per-actuator error: each cell's force is multiplied by
        ``1 + gain_noise N(0, 1)`` and turned by ``angle_noise N(0, 1)`` radians. The errors are drawn
        once, from ``seed``, so the array is deterministic and the dynamics stay an ODE.
    seed : int, optional
        Seed of the per-actuator errors.
    quadrature_order : int
        Points per direction of the averaging rule for non-affine fields, 1 to 20.
    restart_at_grid_lines : bool
        If True, :meth:`boundaries` returns every grid line so that the integrator restarts each
        time a part vertex crosses one. Off by default: the resultant is continuous in the pose,
        with kinks both when a part vertex crosses a grid line and when a cell corner crosses a part
        edge; the second kind cannot be expressed as a boundary line of the field, and the number of
        restarts grows like perimeter / h, so the adaptive integrator's error control handles both.
    method : {"edges", "clip"}
        How the exact resultant is computed: ``"edges"`` (default) integrates row-wise primitives of
        the cell forces along the part's boundary split at the grid lines (Green's theorem, work
        ~ N + perimeter / h); ``"clip"`` clips the part by every cell of its bounding box and sums
        the pieces' moments (work ~ N area / h²). Both are exact; the second is the cross-check.

    Raises
    ------
    InvalidFieldError
        For a non-field, a pitch that is not positive, an extent that is not a whole number of cells,
        an unknown rule, or negative noise.

    Examples
    --------
    >>> from fieldassembly.physics.fields import Curl
    >>> array = ActuatorArray(Curl(1.0), pitch=0.5, extent=(-2, 2, -2, 2))
    >>> array.shape
    (8, 8)
    """

    field: Field
    pitch: float
    extent: tuple[float, float, float, float]
    rule: str = "center"
    saturation: float | None = None
    gain_noise: float = 0.0
    angle_noise: float = 0.0
    seed: int | None = None
    quadrature_order: int = 4
    restart_at_grid_lines: bool = False
    method: str = "edges"
    _gains: np.ndarray = dataclass_field(init=False, repr=False, default=None)
    _turns: np.ndarray = dataclass_field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        if not isinstance(self.field, Field):
            raise InvalidFieldError(f"ActuatorArray.field: expected a Field, got {type(self.field).__name__}")
        pitch = positive(self.pitch, "ActuatorArray.pitch")
        try:
            xmin, xmax, ymin, ymax = (float(v) for v in self.extent)
        except (TypeError, ValueError):
            raise InvalidFieldError(
                f"ActuatorArray.extent: expected (xmin, xmax, ymin, ymax), got {self.extent!r}"
            ) from None
        if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)) or not (xmin < xmax and ymin < ymax):
            raise InvalidFieldError(
                f"ActuatorArray.extent: expected finite xmin < xmax and ymin < ymax, got {self.extent!r}"
            )
        counts = []
        for name, span in (("width", xmax - xmin), ("height", ymax - ymin)):
            n = round(span / pitch)
            if n < 1 or abs(n * pitch - span) > 1e-9 * span:
                raise InvalidFieldError(
                    f"ActuatorArray.extent: the {name} {span:g} is not a whole number of cells of pitch "
                    f"{pitch:g} ({span / pitch:.6g} cells)"
                )
            counts.append(n)
        if counts[0] * counts[1] > _MAX_CELLS:
            raise InvalidFieldError(
                f"ActuatorArray: {counts[0]} x {counts[1]} cells exceed the limit of {_MAX_CELLS}"
            )
        if self.method not in METHODS:
            raise InvalidFieldError(f"ActuatorArray.method: expected one of {METHODS}, got {self.method!r}")
        if self.rule not in RULES:
            raise InvalidFieldError(f"ActuatorArray.rule: expected one of {RULES}, got {self.rule!r}")
        if self.saturation is not None:
            object.__setattr__(self, "saturation", positive(self.saturation, "ActuatorArray.saturation"))
        gain_noise = nonnegative(self.gain_noise, "ActuatorArray.gain_noise")
        angle_noise = nonnegative(self.angle_noise, "ActuatorArray.angle_noise")
        if not isinstance(self.quadrature_order, int) or not 1 <= self.quadrature_order <= 20:
            raise InvalidFieldError(
                f"ActuatorArray.quadrature_order: expected an integer in [1, 20], got {self.quadrature_order!r}"
            )
        object.__setattr__(self, "pitch", pitch)
        object.__setattr__(self, "extent", (xmin, xmax, ymin, ymax))
        object.__setattr__(self, "gain_noise", gain_noise)
        object.__setattr__(self, "angle_noise", angle_noise)
        if gain_noise > 0.0 or angle_noise > 0.0:
            rng = np.random.default_rng(self.seed)
            shape = (counts[1], counts[0])
            gains = 1.0 + gain_noise * rng.standard_normal(shape)
            turns = angle_noise * rng.standard_normal(shape)
            gains.setflags(write=False)
            turns.setflags(write=False)
            object.__setattr__(self, "_gains", gains)
            object.__setattr__(self, "_turns", turns)

    # -- grid ------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """Number of cells ``(ny, nx)``."""
        xmin, xmax, ymin, ymax = self.extent
        return round((ymax - ymin) / self.pitch), round((xmax - xmin) / self.pitch)

    def cell_centers(self, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """Centers of the cells ``[rows, cols]`` as a ``(ny, nx, 2)`` array (world frame)."""
        ny, nx = self.shape
        xmin, _, ymin, _ = self.extent
        i = np.arange(nx)[cols]
        j = np.arange(ny)[rows]
        xs = xmin + (i + 0.5) * self.pitch
        ys = ymin + (j + 0.5) * self.pitch
        xx, yy = np.meshgrid(xs, ys)
        return np.stack([xx, yy], axis=-1)

    def cell_forces(self, time: float, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """Force per unit area of the cells ``[rows, cols]`` at ``time``, ``(ny, nx, 2)``, after noise and saturation."""
        centers = self.cell_centers(rows, cols)
        if self.rule == "center":
            forces = np.asarray(self.field.force_density(centers, time), dtype=float)
        else:
            forces = self._average(self.field, centers, time)
        if self._gains is not None:
            g = self._gains[rows, cols][..., None]
            c, s = np.cos(self._turns[rows, cols]), np.sin(self._turns[rows, cols])
            fx, fy = forces[..., 0], forces[..., 1]
            forces = g * np.stack([c * fx - s * fy, s * fx + c * fy], axis=-1)
        if self.saturation is not None:
            mag = np.hypot(forces[..., 0], forces[..., 1])
            scale = np.where(mag > self.saturation, self.saturation / np.where(mag > 0, mag, 1.0), 1.0)
            forces = forces * scale[..., None]
        return forces

    def _average(self, fld: Field, centers: np.ndarray, time: float) -> np.ndarray:
        """Mean force per unit area over each cell."""
        if isinstance(fld, FieldSum):
            return sum((self._average(f, centers, time) for f in fld.fields), np.zeros(centers.shape))
        if isinstance(fld, AffineField):
            gain = float(fld.profile(time))
            if gain == 0.0:
                return np.zeros(centers.shape)
            a, b = fld.affine()
            if fld.region is None:
                return gain * (centers @ np.asarray(a).T + np.asarray(b))
            area, first = self._cells_in_region(fld.region, centers)
            # mean of A p + b over the part of the cell inside the region, times its area share
            return gain * (first @ np.asarray(a).T + area[..., None] * np.asarray(b)) / self.pitch ** 2
        points, weights = _gauss_square(self.quadrature_order)
        pts = centers[..., None, :] + self.pitch * points
        values = np.asarray(fld.force_density(pts, time), dtype=float)
        return np.einsum("...qk,q->...k", values, weights)

    def _cells_in_region(self, region: Region, centers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Area and first moment ∫p of each cell clipped to a convex region."""
        half = 0.5 * self.pitch
        corners = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        rings = centers[..., None, :] + corners
        for normal, offset in region.halfplanes():
            rings = clip_batch(rings, np.asarray(normal, dtype=float),
                               np.full(rings.shape[:-2], float(offset)))
        raw = ring_moments(rings - centers[..., None, :])
        area = raw[..., 0]
        first = raw[..., 1:3] + area[..., None] * centers
        return area, first

    # -- Field interface -------------------------------------------------------------------

    def _index_range(self, lo: float, hi: float, start: float, count: int) -> slice:
        i0 = max(int(math.floor((lo - start) / self.pitch)), 0)
        i1 = min(int(math.ceil((hi - start) / self.pitch)), count)
        return slice(i0, max(i1, i0))

    def wrench(self, part: Part, pose, time: float) -> Wrench:
        pose = Pose.coerce(pose)
        rings = part.rings_world(pose)
        pts = np.concatenate(rings)
        xmin, _, ymin, _ = self.extent
        ny, nx = self.shape
        cols = self._index_range(float(pts[:, 0].min()), float(pts[:, 0].max()), xmin, nx)
        rows = self._index_range(float(pts[:, 1].min()), float(pts[:, 1].max()), ymin, ny)
        if cols.stop <= cols.start or rows.stop <= rows.start:
            return Wrench.zero()
        forces = self.cell_forces(time, rows, cols)
        if not np.any(forces):
            return Wrench.zero()
        c = part.centroid_world(pose)
        origin = np.array([xmin + cols.start * self.pitch, ymin + rows.start * self.pitch])
        if self.method == "clip":
            return _wrench_by_clipping(rings, c, origin, self.pitch, forces)
        return _wrench_by_edges(rings, c, origin, self.pitch, forces)

    def force_density(self, points_world, time: float) -> np.ndarray:
        pts = np.asarray(points_world, dtype=float)
        xmin, xmax, ymin, ymax = self.extent
        ny, nx = self.shape
        i = np.floor((pts[..., 0] - xmin) / self.pitch).astype(int)
        j = np.floor((pts[..., 1] - ymin) / self.pitch).astype(int)
        inside = (pts[..., 0] >= xmin) & (pts[..., 0] <= xmax) & (pts[..., 1] >= ymin) & (pts[..., 1] <= ymax)
        i = np.clip(i, 0, nx - 1)
        j = np.clip(j, 0, ny - 1)
        table = self.cell_forces(time)
        values = table[j, i]
        return np.where(inside[..., None], values, 0.0)

    def within(self, region: Region) -> "ActuatorArray":
        """The array programmed with the field confined to ``region`` (actuators outside push less or not at all)."""
        if not isinstance(region, Region):
            raise InvalidFieldError(f"ActuatorArray.within: expected a Region, got {region!r}")
        return ActuatorArray(self.field.within(region), self.pitch, self.extent, self.rule, self.saturation,
                             self.gain_noise, self.angle_noise, self.seed, self.quadrature_order,
                             self.restart_at_grid_lines, self.method)

    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.field.breakpoints())

    def boundaries(self) -> list[tuple[np.ndarray, float]]:
        if not self.restart_at_grid_lines:
            return []
        xmin, _, ymin, _ = self.extent
        ny, nx = self.shape
        lines = [(np.array([1.0, 0.0]), xmin + i * self.pitch) for i in range(nx + 1)]
        lines += [(np.array([0.0, 1.0]), ymin + j * self.pitch) for j in range(ny + 1)]
        return lines
