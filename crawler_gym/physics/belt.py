"""The belt seen by the compiled kernel: where a shoe is on the tabulated orbit, and how far a point is from the
belt surface.

Two forms of the same belt (``geometry.build_orbit``): the orbit table (rows of x, z, tx, tz at uniform arc length,
body frame) interpolated for the shoes' reference points, and the exact features (segments and arcs of the hull of
the wheels) for the terrain corners that meet the belt between reference points. The functions are inlined into the
compiled kernel (the same operations in the same order as written out there).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# Unsigned offsets into the flat orbit table (rows of 4: x, z, tx, tz).
U1, U2, U3, U4, U5, U6, U7 = (np.uint64(v) for v in range(1, 8))


@nb.njit(cache=True, inline="always")
def orbit_row(si: float, length: float, scale: float, m_tab: int) -> tuple[int, float, float]:
    """The orbit table's row ``j`` and linear weights ``(f, g = 1 - f)`` at arc position ``si`` in [0, 2 length)
    (a shoe's belt phase plus its offset along the belt, wrapped once). One home for the lookup that the kernel's
    culling refresh, its shoe kinematics and ``contact_depths`` share; inlined, so the same operations in the
    same order as if written out at each use."""
    if si >= length:
        si -= length
    ui = si * scale
    j = int(ui)
    if j >= m_tab:  # si just below length can round to ui == m_tab, past the last row
        j = m_tab - 1
    f = ui - j
    return j, f, 1.0 - f


@nb.njit(cache=True, inline="always")
def orbit_point(tf: np.ndarray, j: int, f: float, g: float, ox: float, oz: float) -> tuple[float, float]:
    """Body-frame belt point of orbit row ``j`` with weights ``(f, g)`` (``orbit_row``), shifted by the body
    offset ``(ox, oz)``. ``tf``: the orbit table flat (rows of 4: x, z, tx, tz), read at rows j, j + 1 through an
    unsigned offset (no negative-index wrap-around code), the same products as a 2-D read."""
    o = nb.uint64(j) * U4
    return tf[o] * g + tf[o + U4] * f + ox, tf[o + U1] * g + tf[o + U5] * f + oz


@nb.njit(cache=True, inline="always")
def orbit_tangent(tf: np.ndarray, j: int, f: float, g: float) -> tuple[float, float]:
    """The belt's travel direction (tx, tz) at orbit row ``j`` with weights ``(f, g)`` (as ``orbit_point``)."""
    o = nb.uint64(j) * U4
    return tf[o + U2] * g + tf[o + U6] * f, tf[o + U3] * g + tf[o + U7] * f


@nb.njit(cache=True, inline="always")
def belt_box(feats: np.ndarray) -> tuple[float, float, float, float]:
    """(xmin, xmax, zmin, zmax): a box around the belt surface (body frame less the body offset; an arc's whole
    circle), for ``belt_distance_bound``."""
    xmin = zmin = math.inf
    xmax = zmax = -math.inf
    for f in range(feats.shape[0]):
        if feats[f, 0] == 0.0:  # a segment: its end points
            for e in (1, 3):
                xmin, xmax = min(xmin, feats[f, e]), max(xmax, feats[f, e])
                zmin, zmax = min(zmin, feats[f, e + 1]), max(zmax, feats[f, e + 1])
        else:
            r = feats[f, 3]
            xmin, xmax = min(xmin, feats[f, 1] - r), max(xmax, feats[f, 1] + r)
            zmin, zmax = min(zmin, feats[f, 2] - r), max(zmax, feats[f, 2] + r)
    return xmin, xmax, zmin, zmax


@nb.njit(cache=True, inline="always")
def belt_distance_bound(
    qx: float, qz: float, feats: np.ndarray, xmin: float, xmax: float, zmin: float, zmax: float
) -> float:
    """A lower bound on the distance of body-frame point q (less the body offset) from the belt surface when q is
    outside it: the belt is convex (the hull of its wheels), so it lies behind each of its straight runs' lines and
    inside its box, and q is at least as far from it as from any of those lines it is in front of."""
    bound = max(qx - xmax, xmin - qx, qz - zmax, zmin - qz)
    for f in range(feats.shape[0]):
        if feats[f, 0] == 0.0:
            bound = max(bound, (qx - feats[f, 1]) * feats[f, 5] + (qz - feats[f, 2]) * feats[f, 6])
    return bound


@nb.njit(cache=True, inline="always")
def belt_closest(qx: float, qz: float, feats: np.ndarray) -> tuple[float, float, float, float, float, float, float]:
    """Signed distance of body-frame point q to the belt surface (positive outside), the belt's outward normal,
    the closest belt point and the belt's travel direction there."""
    best = 1e30
    inside = 1e30
    bnx = bnz = bpx = bpz = btx = btz = 0.0
    inx = inz = ipx = ipz = itx = itz = 0.0
    for f in range(feats.shape[0]):
        if feats[f, 0] == 0.0:  # segment a -> b, outward normal n, direction t
            ax, az = feats[f, 1], feats[f, 2]
            nx, nz, tx, tz, ln = feats[f, 5], feats[f, 6], feats[f, 7], feats[f, 8], feats[f, 9]
            along = (qx - ax) * tx + (qz - az) * tz
            off = (qx - ax) * nx + (qz - az) * nz
            if -off < inside:  # distance to the supporting line (interior points)
                inside = -off
                inx, inz, itx, itz = nx, nz, tx, tz
                ipx, ipz = qx - off * nx, qz - off * nz
            a = min(max(along, 0.0), ln)
            cx, cz = ax + a * tx, az + a * tz
            d = math.sqrt((qx - cx) ** 2 + (qz - cz) ** 2)
            if d < best:
                best = d
                bnx, bnz, bpx, bpz, btx, btz = nx, nz, cx, cz, tx, tz
        else:  # arc: centre c, radius r, clockwise from phi0 by sweep
            cx, cz, r, phi0, sweep = feats[f, 1], feats[f, 2], feats[f, 3], feats[f, 4], feats[f, 5]
            dx, dz = qx - cx, qz - cz
            dl = math.sqrt(dx * dx + dz * dz)
            if dl < 1e-12:  # at the arc's centre: no direction to it (a segment is nearer there anyway)
                continue
            ux, uz = dx / dl, dz / dl
            d = abs(dl - r)
            # The angle test (atan2) only where the arc would win: else neither candidate changes.
            wins = d < best
            wins_in = dl < r and r - dl < inside
            if not (wins or wins_in):
                continue
            off = (phi0 - math.atan2(uz, ux)) % (2.0 * math.pi)
            # 1e-9 rad: an arc's end, where it meets its run, counts as on the arc despite the angle's rounding.
            if off <= sweep + 1e-9:
                if wins:
                    best = d
                    bnx, bnz, bpx, bpz, btx, btz = ux, uz, cx + r * ux, cz + r * uz, uz, -ux
                if wins_in:
                    inside = r - dl
                    inx, inz, ipx, ipz, itx, itz = ux, uz, cx + r * ux, cz + r * uz, uz, -ux
    # Outside the convex belt: the nearest feature; inside: the nearest supporting feature. (Any one feature that
    # puts q outside decides: the segments' cheap tests first, then the arcs' angle tests.)
    is_in = True
    for f in range(feats.shape[0]):
        if feats[f, 0] == 0.0 and (qx - feats[f, 1]) * feats[f, 5] + (qz - feats[f, 2]) * feats[f, 6] > 0.0:
            is_in = False
            break
    for f in range(feats.shape[0]):
        if not is_in:
            break
        if feats[f, 0] != 0.0:
            dx, dz = qx - feats[f, 1], qz - feats[f, 2]
            ux, uz = dx, dz
            dl = math.sqrt(dx * dx + dz * dz)
            if dl > feats[f, 3]:
                off = (feats[f, 4] - math.atan2(uz, ux)) % (2.0 * math.pi)
                if off <= feats[f, 5] + 1e-9:
                    is_in = False
                    break
    if is_in:
        return -inside, inx, inz, ipx, ipz, itx, itz
    return best, bnx, bnz, bpx, bpz, btx, btz
