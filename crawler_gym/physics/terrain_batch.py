"""The packed terrain batch: the row layout of segments and corners, and one terrain per crawler packed into padded
arrays with a spatial index, for the compiled queries (``terrain_query``) and the kernel.

``pack_terrains`` turns one terrain per crawler into padded arrays: ``segs`` (B, S, SEG_COLS) (the two flat
extensions included), ``corners`` (B, C, COR_COLS) and a uniform-x cell table ``cells`` (B, M): ``cells[b, i]`` is
the first segment that reaches cell ``i`` (``x >= x0[b] + i * CELL_WIDTH``). Since ``x`` is monotone, the segments
near a crawler are one contiguous index range found with one table lookup, so the cost per substep does not grow
with the course length. ``pack_steps`` packs the step task's terrains (a step, or flat ground) directly, bitwise as
``pack_terrains`` of the builders' terrains.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from .parameters import ContactLaw

if TYPE_CHECKING:
    from .terrain import Terrain

#: Open: the flat extensions beyond the first and last vertex reach this far [m] (10 km: no crawler gets there).
EXTENSION = 1.0e4
#: Open: width of a spatial-index cell [m]; a crawler's window (+/- 0.5 m) spans ~20 cells, a table row costs
#: 8 bytes per 5 cm of course.
CELL_WIDTH = 0.05
#: Open, calibrated: the points' smooth-minimum band at convex corners as a fraction of the width that would round
#: them like the arc (``terrain_query``). Constant-speed climb threshold (bisected, 1 ms): 1.0 -> 163.89 mm,
#: 0.5 -> 162.86 mm, 0.3 and 0.1 -> 162.65 mm (the sharp nearest-face normal's value): 0.3 is the widest that keeps
#: the calibration; at the 5 mm step edge the normal turns over |a - b| < 1.8 mm.
CORNER_BAND = 0.3
#: The turn angle of a right-angle corner as ``corner_rows`` computes it (``atan2(1, 0)``).
RIGHT_ANGLE = math.atan2(1.0, 0.0)

# Columns of a packed segment row.
# S_XIP: 1 where a point contact's tangential displacement is projected when its normal turns, 0 where it is kept
# (``Terrain.smooth_corners``).
S_AX, S_AZ, S_BX, S_BZ, S_TX, S_TZ, S_NX, S_NZ, S_LEN, S_MUS, S_MUD, S_P, S_CA, S_CB, S_XIP = range(15)
SEG_COLS = 15
# Columns of a packed corner row: arc centre and radius, vertex, normals before / after, turn angle, smooth-min
# width of the point query, segment ids before / after.
K_CX, K_CZ, K_R, K_VX, K_VZ, K_NAX, K_NAZ, K_NBX, K_NBZ, K_PHI, K_SMK, K_SA, K_SB = range(13)
COR_COLS = 13


# ---------------------------------------------------------------------------------------------------------------
# Rows of one terrain
# ---------------------------------------------------------------------------------------------------------------


def extended_vertices(v: np.ndarray) -> np.ndarray:
    """Vertices with the flat extensions before the first and after the last vertex."""
    return np.concatenate([[[v[0, 0] - EXTENSION, v[0, 1]]], v, [[v[-1, 0] + EXTENSION, v[-1, 1]]]])


def corner_rows(ve: np.ndarray, radius: float, smooth: bool = True) -> np.ndarray:
    """(C, COR_COLS) rounding arcs of the convex corners of the extended profile ``ve`` (``K_SMK`` -1: the v0
    rules); segment ids count the extension before the first vertex as segment 0."""
    rows = []
    d = np.diff(ve, axis=0)
    lengths = np.hypot(d[:, 0], d[:, 1])
    t = d / lengths[:, None]
    for i in range(1, len(ve) - 1):
        ta, tb = t[i - 1], t[i]
        cross = ta[0] * tb[1] - ta[1] * tb[0]
        # Straight (within the rounding of the cross product) or concave (counter-clockwise turn): nothing to round.
        if cross >= -1e-12:
            continue
        phi = math.atan2(-cross, float(ta @ tb))
        na, nb = np.array([-ta[1], ta[0]]), np.array([-tb[1], tb[0]])
        half = math.tan(0.5 * phi)
        rho = min(radius, 0.5 * min(lengths[i - 1], lengths[i]) / half) if half > 0 else 0.0
        bis = na + nb
        bis /= np.hypot(*bis)
        centre = ve[i] - bis * (rho / math.cos(0.5 * phi))
        k = CORNER_BAND * 4.0 * rho * (1.0 - math.cos(0.5 * phi)) if smooth else -1.0
        rows.append([*centre, rho, *ve[i], *na, *nb, phi, k, i - 1, i])
    return np.array(rows, dtype=float).reshape(-1, COR_COLS)


def segment_rows(terrain: Terrain) -> np.ndarray:
    """(K + 2, SEG_COLS) the packed segments of ``terrain``, the flat extensions included."""
    ve = extended_vertices(terrain.vertices)
    surf = (terrain.surfaces[0], *terrain.surfaces, terrain.surfaces[-1])
    rows = np.zeros((len(ve) - 1, SEG_COLS))
    for s in range(len(ve) - 1):
        (ax, az), (bx, bz) = ve[s], ve[s + 1]
        ln = math.hypot(bx - ax, bz - az)
        tx, tz = (bx - ax) / ln, (bz - az) / ln
        xip = 1.0 if terrain.smooth_corners else 0.0
        rows[s] = [ax, az, bx, bz, tx, tz, -tz, tx, ln, surf[s].mu_s, surf[s].mu_d, surf[s].p, -1.0, -1.0, xip]
    for c, row in enumerate(terrain.corners):
        rows[int(row[K_SA]), S_CB] = c
        rows[int(row[K_SB]), S_CA] = c
    return rows


# ---------------------------------------------------------------------------------------------------------------
# Batch packing
# ---------------------------------------------------------------------------------------------------------------


@dataclass
class TerrainBatch:
    """Padded arrays of one terrain per crawler (see the module docstring)."""

    segs: np.ndarray  # (B, S, SEG_COLS)
    nseg: np.ndarray  # (B,) int64
    corners: np.ndarray  # (B, C, COR_COLS)
    ncor: np.ndarray  # (B,) int64
    cells: np.ndarray  # (B, M) int64: first segment reaching each cell
    ncell: np.ndarray  # (B,) int64
    x0: np.ndarray  # (B,) x of cell 0 [m]
    zrange: np.ndarray  # (B, 2) lowest and highest vertex height [m] (the fall a crawler can make)


def _cell_row(rows: np.ndarray, x0: float, m: int) -> np.ndarray:
    starts = x0 + CELL_WIDTH * np.arange(m)
    # first segment with bx >= cell start (x monotone: bx is sorted)
    return np.searchsorted(rows[:, S_BX], starts, side="left").clip(0, len(rows) - 1)


def pack_terrains(
    terrains: Sequence[Terrain], min_segments: int = 0, min_corners: int = 0, min_cells: int = 0
) -> TerrainBatch:
    """Pack one terrain per crawler into padded arrays (capacities at least the ``min_*`` values)."""
    rows = [t.segment_rows() for t in terrains]
    cors = [t.corners for t in terrains]
    x0 = np.array([t.vertices[0, 0] for t in terrains])
    ncell = np.array([int(math.ceil((t.vertices[-1, 0] - t.vertices[0, 0]) / CELL_WIDTH)) + 1 for t in terrains])
    b = len(terrains)
    s_max = max(min_segments, max(len(r) for r in rows))
    c_max = max(min_corners, 1, max(len(c) for c in cors))
    m_max = max(min_cells, int(ncell.max()))
    out = TerrainBatch(
        segs=np.zeros((b, s_max, SEG_COLS)),
        nseg=np.array([len(r) for r in rows], dtype=np.int64),
        corners=np.zeros((b, c_max, COR_COLS)),
        ncor=np.array([len(c) for c in cors], dtype=np.int64),
        cells=np.zeros((b, m_max), dtype=np.int64),
        ncell=ncell.astype(np.int64),
        x0=x0,
        zrange=np.array([[t.vertices[:, 1].min(), t.vertices[:, 1].max()] for t in terrains]).reshape(b, 2),
    )
    for i in range(b):
        out.segs[i, : len(rows[i])] = rows[i]
        out.corners[i, : len(cors[i])] = cors[i]
        out.cells[i, : ncell[i]] = _cell_row(rows[i], x0[i], int(ncell[i]))
    return out


def pack_steps(
    step_x: np.ndarray,
    step_height: np.ndarray,
    ground: np.ndarray,
    step: np.ndarray,
    law: ContactLaw,
    corner_radius: float,
    smooth_corners: bool = True,
) -> TerrainBatch:
    """``pack_terrains`` of ``step_up(x, h, ground=..., step=...)`` per entry (``flat(ground)`` where h = 0), built
    compiled for the resets of the step task: bitwise the same arrays, without a ``Terrain`` per entry.

    ``ground``, ``step``: (K, 2) friction pairs (mu_s, mu_d), already validated."""
    sx = np.ascontiguousarray(step_x, dtype=float).reshape(-1)
    sh = np.ascontiguousarray(step_height, dtype=float).reshape(-1)
    segs, corners, ncell, x0, cells, zrange = _pack_steps(
        sx,
        sh,
        np.ascontiguousarray(ground, dtype=float),
        np.ascontiguousarray(step, dtype=float),
        float(law.p_ground),
        float(law.p_wall),
        float(corner_radius),
        bool(smooth_corners),
        _BISECTOR[0],
        _BISECTOR[1],
    )
    up = sh > 0.0
    return TerrainBatch(
        segs=segs,
        nseg=np.where(up, 5, 3).astype(np.int64),
        corners=corners,
        ncor=up.astype(np.int64),
        cells=cells,
        ncell=ncell,
        x0=x0,
        zrange=zrange,
    )


# The bisector of the step edge's 90 deg corner (face normal (-1, 0), top normal (0, 1)), normalized as
# ``corner_rows`` does it (NumPy's hypot).
_BISECTOR = np.array([-1.0, 1.0])
_BISECTOR /= np.hypot(*_BISECTOR)


@nb.njit(cache=True, error_model="numpy")
def _pack_steps(sx, sh, ground, step, p_ground, p_wall, corner_radius, smooth, bis_x, bis_z):
    """The arrays of ``pack_steps``: per entry the extended profile's vertices, step (x - 1 - EXT, 0), (x - 1, 0),
    (x, 0), (x, h), (x + 1, h), (x + 1 + EXT, h); flat (-1 - EXT, 0), (-1, 0), (1, 0), (1 + EXT, 0), exactly as the
    builders write them, and each value computed by the same operations as the builders (bitwise the same)."""
    k = sx.shape[0]
    segs = np.zeros((k, 5, SEG_COLS))
    corners = np.zeros((k, 1, COR_COLS))
    ncell = np.empty(k, np.int64)
    x0 = np.empty(k)
    zrange = np.zeros((k, 2))
    vx = np.empty(6)
    vz = np.empty(6)
    phi = RIGHT_ANGLE
    half = math.tan(0.5 * phi)
    cphi = math.cos(0.5 * phi)
    for e in range(k):
        x, h = sx[e], sh[e]
        up = h > 0.0
        xa, xe = x - 1.0, x + 1.0
        if up:
            vx[0], vx[1], vx[2], vx[3], vx[4], vx[5] = xa - EXTENSION, xa, x, x, xe, xe + EXTENSION
            vz[0], vz[1], vz[2], vz[3], vz[4], vz[5] = 0 * h, 0 * h, 0 * h, h, h, h
        nseg = 5 if up else 3
        if not up:
            vx[0], vx[1], vx[2], vx[3] = -1.0 - EXTENSION, -1.0, 1.0, 1.0 + EXTENSION
            vz[:] = 0.0
        sr = segs[e]
        for j in range(nseg):
            ax, az, bx, bz = vx[j], vz[j], vx[j + 1], vz[j + 1]
            ln = np.hypot(bx - ax, bz - az)
            tx, tz = (bx - ax) / ln, (bz - az) / ln
            sr[j, S_AX], sr[j, S_AZ], sr[j, S_BX], sr[j, S_BZ] = ax, az, bx, bz
            sr[j, S_TX], sr[j, S_TZ], sr[j, S_NX], sr[j, S_NZ], sr[j, S_LEN] = tx, tz, -tz, tx, ln
            # Surfaces: ground, ground, face (wall), top, top for a step; ground thrice for flat ground.
            fr = ground[e] if j < 2 or not up else step[e]
            sr[j, S_MUS], sr[j, S_MUD] = fr[0], fr[1]
            sr[j, S_P] = p_wall if (up and j == 2) else p_ground
            sr[j, S_CA] = sr[j, S_CB] = -1.0
            sr[j, S_XIP] = 1.0 if smooth else 0.0
        if up:
            # The step edge: the 90 deg convex corner between face (segment 2) and top (segment 3), as
            # ``corner_rows``.
            rho = min(corner_radius, 0.5 * min(sr[2, S_LEN], sr[3, S_LEN]) / half)
            t = rho / cphi
            c = corners[e, 0]
            c[K_CX], c[K_CZ], c[K_R] = x - bis_x * t, h - bis_z * t, rho
            c[K_VX], c[K_VZ] = x, h
            c[K_NAX], c[K_NAZ], c[K_NBX], c[K_NBZ] = -1.0, 0.0, -0.0, 1.0
            c[K_PHI] = phi
            c[K_SMK] = CORNER_BAND * 4.0 * rho * (1.0 - cphi) if smooth else -1.0
            c[K_SA], c[K_SB] = 2.0, 3.0
            sr[2, S_CB] = 0.0
            sr[3, S_CA] = 0.0
        x0[e] = xa if up else -1.0
        last = xe if up else 1.0
        ncell[e] = int(np.ceil((last - x0[e]) / CELL_WIDTH)) + 1
        zrange[e, 1] = max(h, 0.0)
    m = 0
    for e in range(k):
        m = max(m, ncell[e])
    # cells[e, c]: the first segment whose end is not before the cell's start (searchsorted(bx, start, "left")).
    cells = np.zeros((k, m), np.int64)
    for e in range(k):
        nseg = 5 if sh[e] > 0.0 else 3
        for c in range(ncell[e]):
            start = x0[e] + CELL_WIDTH * c
            n = 0
            for j in range(nseg):
                if segs[e, j, S_BX] < start:
                    n += 1
            cells[e, c] = min(n, nseg - 1)
    return segs, corners, ncell, x0, cells, zrange
