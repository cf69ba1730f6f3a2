"""The compiled bodies of :mod:`fieldassembly.physics.polygon_kernels` (numba), defined at module level.

Conventions: ``docs/conventions.md``. numba caches a compiled function on disk only where the functions it calls
are module-level globals; defined inside a factory and calling each other through the closure, they were
compiled again in every process (about 4 s). This module imports numba, so only
:mod:`fieldassembly.physics.polygon_kernels` imports it, on a kernel's first use.
"""

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def place(x, y, pose, out_x, out_y):  # pragma: no cover - compiled
    cos, sin = math.cos(pose[2]), math.sin(pose[2])
    for i in range(len(x)):
        out_x[i] = pose[0] + cos * x[i] - sin * y[i]
        out_y[i] = pose[1] + sin * x[i] + cos * y[i]


@numba.njit(cache=True, nogil=True)
def inside(px, py, xs, ys, start):  # pragma: no cover - compiled
    # even-odd over every ring: a point of a polygon with holes
    odd = False
    for r in range(len(start) - 1):
        lo, hi = start[r], start[r + 1]
        j = hi - 1
        for i in range(lo, hi):
            if (ys[i] > py) != (ys[j] > py):
                if px < xs[j] + (py - ys[j]) * (xs[i] - xs[j]) / (ys[i] - ys[j]):
                    odd = not odd
            j = i
    return odd


@numba.njit(cache=True, nogil=True)
def point_segment(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    # the squared distance from a point to a segment
    dx, dy = bx - ax, by - ay
    length = dx * dx + dy * dy
    u = 0.0 if length == 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / length, 0.0), 1.0)
    ex, ey = px - ax - u * dx, py - ay - u * dy
    return ex * ex + ey * ey


@numba.njit(cache=True, nogil=True)
def closest(wx1, wy1, start1, wx2, wy2, start2):  # pragma: no cover - compiled
    # the least squared distance between an edge of one and an edge of the other; 0 where two edges cross.
    # An edge pair whose bounding boxes are farther apart than the best so far is skipped.
    best = math.inf
    for r in range(len(start1) - 1):
        lo, hi = start1[r], start1[r + 1]
        for i in range(lo, hi):
            i2 = i + 1 if i + 1 < hi else lo
            ax, ay, bx, by = wx1[i], wy1[i], wx1[i2], wy1[i2]
            x_lo, x_hi, y_lo, y_hi = min(ax, bx), max(ax, bx), min(ay, by), max(ay, by)
            for q in range(len(start2) - 1):
                lo2, hi2 = start2[q], start2[q + 1]
                for j in range(lo2, hi2):
                    j2 = j + 1 if j + 1 < hi2 else lo2
                    cx, cy, dx, dy = wx2[j], wy2[j], wx2[j2], wy2[j2]
                    gx = max(0.0, max(min(cx, dx) - x_hi, x_lo - max(cx, dx)))
                    gy = max(0.0, max(min(cy, dy) - y_hi, y_lo - max(cy, dy)))
                    if gx * gx + gy * gy >= best:
                        continue
                    # proper crossing: the orientations of each segment's ends about the other
                    o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
                    o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
                    o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
                    o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
                    if ((o1 > 0.0) != (o2 > 0.0)) and ((o3 > 0.0) != (o4 > 0.0)) and o1 != 0.0 and o2 != 0.0 \
                            and o3 != 0.0 and o4 != 0.0:
                        return 0.0
                    d = min(point_segment(ax, ay, cx, cy, dx, dy), point_segment(bx, by, cx, cy, dx, dy),
                            point_segment(cx, cy, ax, ay, bx, by), point_segment(dx, dy, ax, ay, bx, by))
                    if d < best:
                        best = d
    return best


@numba.njit(cache=True, nogil=True)
def distance_kernel(x1, y1, start1, x2, y2, start2, poses1, poses2, out):  # pragma: no cover - compiled
    wx1, wy1, wx2, wy2 = np.empty(len(x1)), np.empty(len(y1)), np.empty(len(x2)), np.empty(len(y2))
    for k in range(poses1.shape[0]):
        place(x1, y1, poses1[k], wx1, wy1)
        place(x2, y2, poses2[k], wx2, wy2)
        if inside(wx1[0], wy1[0], wx2, wy2, start2) or inside(wx2[0], wy2[0], wx1, wy1, start1):
            out[k] = 0.0
        else:
            out[k] = math.sqrt(closest(wx1, wy1, start1, wx2, wy2, start2))


@numba.njit(cache=True, nogil=True)
def ring_moments(xs, ys, n, ox, oy, out):  # pragma: no cover - compiled
    # geometry.moments.points_moments: Green's-theorem sums about (ox, oy), added into out
    a = sx = sy = sxx = syy = sxy = 0.0
    x0, y0 = xs[n - 1] - ox, ys[n - 1] - oy
    for i in range(n):
        x1, y1 = xs[i] - ox, ys[i] - oy
        cross = x0 * y1 - x1 * y0
        a += cross
        sx += (x0 + x1) * cross
        sy += (y0 + y1) * cross
        sxx += (x0 * x0 + x0 * x1 + x1 * x1) * cross
        syy += (y0 * y0 + y0 * y1 + y1 * y1) * cross
        sxy += (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cross
        x0, y0 = x1, y1
    out[0] += a / 2.0
    out[1] += sx / 6.0
    out[2] += sy / 6.0
    out[3] += sxx / 12.0
    out[4] += syy / 12.0
    out[5] += sxy / 24.0


@numba.njit(cache=True, nogil=True)
def clip(xs, ys, ds, n, ox_, oy_):  # pragma: no cover - compiled
    # geometry.clipping._sutherland_hodgman, with the same rotation of the last edge's crossing to the end;
    # -1 when the output would outgrow the buffers
    out = 0
    capacity = ox_.shape[0]
    px, py, dp = xs[n - 1], ys[n - 1], ds[n - 1]
    for i in range(n):
        qx, qy, dq = xs[i], ys[i], ds[i]
        if out + 2 > capacity:
            return -1
        if dp <= 0.0:
            if dq <= 0.0:
                ox_[out], oy_[out] = qx, qy
                out += 1
                px, py, dp = qx, qy, dq
                continue
            t = dp / (dp - dq)
            ox_[out], oy_[out] = px + (qx - px) * t, py + (qy - py) * t
            out += 1
        elif dq <= 0.0:
            t = dp / (dp - dq)
            ox_[out], oy_[out] = px + (qx - px) * t, py + (qy - py) * t
            ox_[out + 1], oy_[out + 1] = qx, qy
            out += 2
        px, py, dp = qx, qy, dq
    if out > 0 and (ds[n - 1] <= 0.0) != (ds[0] <= 0.0):
        fx, fy = ox_[0], oy_[0]
        for i in range(out - 1):
            ox_[i], oy_[i] = ox_[i + 1], oy_[i + 1]
        ox_[out - 1], oy_[out - 1] = fx, fy
    return out


@numba.njit(cache=True, nogil=True)
def cuts_of(wx, wy, shell_end, cx, cy, radius, slack, keys, lo, hi, lines, cuts):  # pragma: no cover
    # _AffineNode._piece: -1 when the region leaves nothing of the part, else the number of cutting lines
    n_near = 0
    for j in range(lo, hi):
        key = keys[j]
        d = lines[key, 0] * cx + lines[key, 1] * cy - lines[key, 2]
        margin = radius + slack + 1e-12 * abs(lines[key, 2])
        if d > margin:
            return -1
        if d >= -margin:
            cuts[n_near] = key
            n_near += 1
    n_cuts = 0
    for j in range(n_near):
        key = cuts[j]
        dmax, dmin = -math.inf, math.inf
        for i in range(shell_end):
            d = lines[key, 0] * wx[i] + lines[key, 1] * wy[i] - lines[key, 2]
            dmax = max(dmax, d)
            dmin = min(dmin, d)
        if dmax > 0.0:
            if dmin >= 0.0:
                return -1
            cuts[n_cuts] = key
            n_cuts += 1
    return n_cuts


@numba.njit(cache=True, nogil=True)
def piece_moments(wx, wy, ring_start, cx, cy, cuts, n_cuts, lines, moments):  # pragma: no cover - compiled
    # PartAtPose.clipped_moments: every ring clipped by the cuts in order, then central_moments' raw sums;
    # False when a ring outgrew the buffers
    longest = 0
    for r in range(ring_start.shape[0] - 1):
        longest = max(longest, ring_start[r + 1] - ring_start[r])
    size = 2 * longest + 8
    ax, ay, bx, by, dist = np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size)
    moments[:] = 0.0
    for r in range(ring_start.shape[0] - 1):
        count = ring_start[r + 1] - ring_start[r]
        for i in range(count):
            ax[i], ay[i] = wx[ring_start[r] + i], wy[ring_start[r] + i]
        for j in range(n_cuts):
            key = cuts[j]
            for i in range(count):
                dist[i] = lines[key, 0] * ax[i] + lines[key, 1] * ay[i] - lines[key, 2]
            count = clip(ax, ay, dist, count, bx, by)
            if count < 0:
                return False
            if count < 3:
                count = 0
                break
            ax, bx = bx, ax
            ay, by = by, ay
        if count >= 3:
            ring_moments(ax, ay, count, cx, cy, moments)
    return True


@numba.njit(cache=True, nogil=True)
def affine_kernel(ring_x, ring_y, ring_start, floats, x, y, theta, laws, gains, key_start, keys, lines):  # pragma: no cover
    cx_l, cy_l, jxx_l, jyy_l, jxy_l, area, radius, extent = (floats[0], floats[1], floats[2], floats[3],
                                                             floats[4], floats[5], floats[6], floats[7])
    c, s = math.cos(theta), math.sin(theta)
    cx, cy = c * cx_l - s * cy_l + x, s * cx_l + c * cy_l + y
    cc, ss, cs = c * c, s * s, c * s
    wjxx = cc * jxx_l - 2.0 * cs * jxy_l + ss * jyy_l
    wjyy = ss * jxx_l + 2.0 * cs * jxy_l + cc * jyy_l
    wjxy = cs * (jxx_l - jyy_l) + (cc - ss) * jxy_l
    nv = ring_x.shape[0]
    wx, wy = np.empty(nv), np.empty(nv)
    for i in range(nv):
        wx[i] = c * ring_x[i] - s * ring_y[i] + x
        wy[i] = s * ring_x[i] + c * ring_y[i] + y
    slack = 1e-12 * (abs(x) + abs(y) + extent)
    cuts = np.empty(max(keys.shape[0], 1), dtype=np.int64)
    moments = np.zeros(6)
    fx_total = fy_total = t_total = 0.0
    for leaf in range(laws.shape[0]):
        gain = gains[leaf]
        if gain == 0.0:
            continue
        a00, a01, a10, a11, b0, b1 = (laws[leaf, 0], laws[leaf, 1], laws[leaf, 2], laws[leaf, 3], laws[leaf, 4],
                                      laws[leaf, 5])
        n_cuts = cuts_of(wx, wy, ring_start[1], cx, cy, radius, slack, keys, key_start[leaf],
                         key_start[leaf + 1], lines, cuts)
        if n_cuts < 0:
            continue
        if n_cuts == 0:
            fx = area * (a00 * cx + a01 * cy + b0)
            fy = area * (a10 * cx + a11 * cy + b1)
            torque = a10 * wjxx - a01 * wjyy + (a11 - a00) * wjxy
        else:
            if not piece_moments(wx, wy, ring_start, cx, cy, cuts, n_cuts, lines, moments):
                return math.nan, math.nan, math.nan
            p_area = moments[0]
            if p_area == 0.0:
                continue
            rx, ry = moments[1] / p_area, moments[2] / p_area
            pjxx = moments[3] - p_area * rx * rx
            pjyy = moments[4] - p_area * ry * ry
            pjxy = moments[5] - p_area * rx * ry
            px, py = cx + rx, cy + ry
            fx = p_area * (a00 * px + a01 * py + b0)
            fy = p_area * (a10 * px + a11 * py + b1)
            torque = (rx * fy - ry * fx) + a10 * pjxx - a01 * pjyy + (a11 - a00) * pjxy
        fx_total += fx * gain
        fy_total += fy * gain
        t_total += torque * gain
    return fx_total, fy_total, t_total
