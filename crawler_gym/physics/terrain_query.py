"""The terrain's compiled queries (inlined into the kernel) and their NumPy reference.

Two queries meet the belt:

* **Points** (the belt's reference points): signed depth, outward normal and surface. Depth is the distance to the
  nearest segment, positive inside the solid. At a convex corner the two faces' depths ``a <= b`` are joined by the
  polynomial smooth minimum ``D = a - k h^2 / 4``, ``h = max(0, k - (b - a)) / k``, whose gradient gives the normal
  ``(1 - h/2) n_a + (h/2) n_b`` (normalised) and whose surface weights are the same ``h/2``: the normal turns
  continuously across the solid's interior diagonal (no 90 deg jump), and the depth is continuous everywhere (no
  jump from 0 to the face depth at the corner). The band ``k = CORNER_BAND * 4 rho (1 - cos(phi / 2))`` (turn angle
  ``phi``) is a fraction of the width whose zero level would pass through the rounding arc's bisector point; the
  arc itself meets the belt as the corner's edge contact (below), so the points need only the continuity. Concave
  corners need nothing: there the nearest feature is the vertex, whose normal turns continuously by itself.
  ``Terrain.smooth_corners=False`` keeps instead the rules ``CrawlerStep-v0`` was calibrated and recorded with
  (plain nearest face; no point contact inside a corner's rounding square; tangential displacement kept), which
  the step task's terrain uses until a versioned env change (both give the 162.65 mm threshold).
* **Corners** against the exact belt surface (the kernel's edge contacts): every convex corner is a circle of its
  radius; its depth into the belt is ``radius - distance(centre, belt surface)``. Its surface is the blend of its two
  segments' surfaces with weight ``sin^2(pi/2 * angle / phi)`` for the second, ``angle`` the contact normal's
  clockwise angle from the first segment's normal: at a 90 deg step edge exactly the ``n_z^2`` weighting of top and
  face the calibrated crawler was built with (not clamped to the arc: at the step edge clamping would move the climb
  threshold by +0.8 mm).

The queries read the packed rows of ``terrain_batch`` for the segments ``[lo, hi)`` near a crawler
(``segment_window``).
"""

# Formatting: the compiled kernels' long signatures and call sites (~20 arrays each; the contact laws' 16 values in
# and out) stay compact between ``# fmt: off`` / ``# fmt: on`` (signatures: ``# fmt: skip``): one argument a line,
# as ``ruff format`` writes them, would repeat the same 20 lines at every call site. Layout only: the arguments, their
# order and the compiled code are unchanged.

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .terrain_batch import (
    CELL_WIDTH,
    K_CX,
    K_CZ,
    K_NAX,
    K_NAZ,
    K_NBX,
    K_NBZ,
    K_PHI,
    K_R,
    K_SA,
    K_SB,
    K_SMK,
    RIGHT_ANGLE,
    S_AX,
    S_AZ,
    S_BX,
    S_BZ,
    S_CA,
    S_CB,
    S_LEN,
    S_MUD,
    S_MUS,
    S_NX,
    S_NZ,
    S_P,
    S_TX,
    S_TZ,
    TerrainBatch,
)

#: Open: how far beyond the belt's reach the point query looks for the nearest face [m]: depths beyond it are far
#: outside the contact law's meaningful range (the deepest contact of a 160 mm climb is ~50 mm).
DEPTH_WINDOW = 0.10


@nb.njit(cache=True, inline="always")
def segment_window(
    cells: np.ndarray, ncell: int, x0: float, nseg: int, segs: np.ndarray, xa: float, xb: float
) -> tuple[int, int]:
    """[lo, hi): the contiguous range of segments that overlap [xa, xb] (one cell-table lookup)."""
    c = int(math.floor((xa - x0) / CELL_WIDTH))
    if c < 0:
        lo = 0
    elif c >= ncell:
        lo = cells[ncell - 1]
    else:
        lo = cells[c]
    while lo < nseg - 1 and segs[lo, S_BX] < xa:
        lo += 1
    hi = lo + 1
    while hi < nseg and segs[hi, S_AX] <= xb:
        hi += 1
    return lo, hi


@nb.njit(cache=True, inline="always")
def window_top(segs: np.ndarray, lo: int, hi: int) -> float:
    """The highest vertex of segments [lo, hi)."""
    top = -1e300
    for s in range(lo, hi):
        su = nb.uint64(s)  # unsigned: no negative-index wrap-around code (lo >= 0)
        top = max(top, segs[su, S_AZ], segs[su, S_BZ])
    return top


@nb.njit(cache=True, inline="always")
def level_interior(d: float, px: float, ax: float, bx: float) -> bool:
    """A point at depth ``d`` below a plain level segment [ax, bx) (``plain_level_at``) at ``px`` is strictly
    nearer to its interior than to any other feature (they all lie beyond x = ax or x = bx; the margin is far above
    the rounding of the squared distances ``point_query`` compares)."""
    return d * (1.0 + 1e-9) + 1e-9 < min(px - ax, bx - px)


@nb.njit(cache=True, inline="always")
def level_shortcut(px: float, pz: float, ax: float, bx: float, az: float) -> float:
    """``point_query``'s answer for a point over a plain level segment [ax, bx) at height ``az``
    (``plain_level_at``), without its search: 0.0 if the point is free (on or above it), its depth ``az - pz`` if
    ``level_interior`` holds (normal, segment and surface then are that segment's), -1.0 where the full query is
    needed (not over it, or near enough to its ends for another feature to be nearer)."""
    if ax <= px < bx:
        if pz >= az:
            return 0.0
        d = az - pz
        if level_interior(d, px, ax, bx):
            return d
    return -1.0


@nb.njit(cache=True, inline="always")
def segment_at(segs: np.ndarray, lo: int, hi: int, x: float) -> int:
    """The segment of [lo, hi) over ``x`` (``ax <= x < bx``: the one ``point_query`` tests a point at ``x``
    against; never a vertical face), else -1. A point over it and on or above its higher end is free."""
    for s in range(lo, hi):
        su = nb.uint64(s)
        if segs[su, S_AX] <= x < segs[su, S_BX]:
            return s
    return -1


@nb.njit(cache=True, inline="always")
def plain_level(segs: np.ndarray, s: int) -> bool:
    """Whether segment ``s`` (>= 0) is plain level: rise exactly 0, normal exactly (+-0, 1), no convex corner at
    either end. Over it ``point_query`` answers by its level shortcut (depth ``az - pz`` where ``level_interior``,
    free above), so a caller that has found it once can answer the same for many points."""
    su = nb.uint64(s)
    return (
        segs[su, S_BZ] - segs[su, S_AZ] == 0.0
        and segs[su, S_CA] < 0.0
        and segs[su, S_CB] < 0.0
        and segs[su, S_NZ] == 1.0
    )


@nb.njit(cache=True, inline="always")
def plain_level_at(segs: np.ndarray, lo: int, hi: int, x: float) -> int:
    """The segment of [lo, hi) over ``x`` if it is plain level (``plain_level``), else -1."""
    s = segment_at(segs, lo, hi, x)
    return s if s >= 0 and plain_level(segs, s) else -1


@nb.njit(cache=True, inline="always")
def point_query(
    px: float, pz: float, segs: np.ndarray, cors: np.ndarray, lo: int, hi: int, ztop: float = 1e300
) -> tuple[float, float, float, int, float, float, float]:
    """Depth (> 0: in contact), outward normal (nx, nz), segment id, mu_s, mu_d, p of the point (px, pz) against
    segments [lo, hi) of one terrain (see the module docstring); ``ztop``: their highest vertex (a point above it
    is free at once)."""
    if pz >= ztop:
        return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
    # Inside? The non-vertical segment over px gives the height there.
    inside = False
    for s in range(lo, hi):
        su = nb.uint64(s)  # unsigned: no negative-index wrap-around code (lo >= 0)
        ax = segs[su, S_AX]
        bx = segs[su, S_BX]
        if ax <= px < bx:
            az = segs[su, S_AZ]
            rise = segs[su, S_BZ] - az
            if rise == 0.0:
                # A level segment's height is az exactly ((px - ax) * 0 / (bx - ax) = 0): no division.
                if pz >= az:
                    return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
                # Its interior is strictly nearer than every other feature (they all lie beyond x = ax or x = bx;
                # the margin is far above the rounding of the squared distances compared below) and no convex corner
                # ends it: the general search below would find exactly this (depth |pz - az|, normal (-0, 1)).
                d = az - pz
                plain = segs[su, S_CA] < 0.0 and segs[su, S_CB] < 0.0 and segs[su, S_NZ] == 1.0
                if plain and level_interior(d, px, ax, bx):
                    return d, segs[su, S_NX], segs[su, S_NZ], s, segs[su, S_MUS], segs[su, S_MUD], segs[su, S_P]
                inside = True
            else:
                inside = pz < az + (px - ax) * rise / (bx - ax)
            break
    if not inside:
        return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
    # Nearest feature: a segment's interior (its normal) or a vertex (the direction to it: concave corners).
    # Squared distances are compared; the one square root is taken for the winner.
    best = 1e300
    bs = -1
    vx = vz = 0.0  # offset from the nearest vertex (if a vertex wins)
    vert = False
    for s in range(lo, hi):
        su = nb.uint64(s)
        dx = px - segs[su, S_AX]
        dz = pz - segs[su, S_AZ]
        t = dx * segs[su, S_TX] + dz * segs[su, S_TZ]
        if t <= 0.0:
            d2 = dx * dx + dz * dz
            if d2 < best:
                best, bs, vert, vx, vz = d2, s, True, dx, dz
        elif t >= segs[su, S_LEN]:
            ex = px - segs[su, S_BX]
            ez = pz - segs[su, S_BZ]
            d2 = ex * ex + ez * ez
            if d2 < best:
                best, bs, vert, vx, vz = d2, s, True, ex, ez
        else:
            d = dx * segs[su, S_NX] + dz * segs[su, S_NZ]
            d2 = d * d
            if d2 < best:
                best, bs, vert, vx = d2, s, False, d
    if vert:
        best = math.sqrt(best)
        bnx, bnz = (-vx / best, -vz / best) if best > 0.0 else (segs[bs, S_NX], segs[bs, S_NZ])
    else:
        best = abs(vx)
        bnx, bnz = segs[bs, S_NX], segs[bs, S_NZ]
    depth = best
    mus = segs[bs, S_MUS]
    mud = segs[bs, S_MUD]
    pexp = segs[bs, S_P]
    # Convex corner next to the nearest face: smooth minimum with the other face's depth.
    hb = 0.0
    ob = -1
    kk = 0.0
    for end in range(2):
        cid = int(segs[bs, S_CB]) if end == 1 else int(segs[bs, S_CA])
        if cid < 0:
            continue
        o = bs + 1 if end == 1 else bs - 1
        k = cors[cid, K_SMK]
        b_o = (segs[o, S_AX] - px) * segs[o, S_NX] + (segs[o, S_AZ] - pz) * segs[o, S_NZ]
        if k < 0.0:  # the v0 rules: the corner's rounding square belongs to its edge contact alone
            r = cors[cid, K_R]
            if depth < r and b_o < r:
                return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
            continue
        if k == 0.0:
            continue
        h = (k - abs(b_o - depth)) / k
        if h > hb:
            hb, ob = h, o
            kk = k
    if ob >= 0:
        w = 0.5 * hb
        depth = depth - 0.25 * kk * hb * hb
        nx = (1.0 - w) * bnx + w * segs[ob, S_NX]
        nz = (1.0 - w) * bnz + w * segs[ob, S_NZ]
        ln = math.sqrt(nx * nx + nz * nz)
        bnx, bnz = nx / ln, nz / ln
        mus = (1.0 - w) * mus + w * segs[ob, S_MUS]
        mud = (1.0 - w) * mud + w * segs[ob, S_MUD]
        pexp = (1.0 - w) * pexp + w * segs[ob, S_P]
    if depth <= 0.0:
        return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
    return depth, bnx, bnz, bs, mus, mud, pexp


@nb.njit(cache=True, inline="always")
def corner_surface(cors: np.ndarray, segs: np.ndarray, cid: int, nx: float, nz: float) -> tuple[float, float, float]:
    """mu_s, mu_d, p of corner ``cid`` for a contact with terrain normal (nx, nz): its two segments' surfaces, the
    second weighted by ``sin^2(pi/2 * angle / phi)`` (see the module docstring)."""
    phi = cors[cid, K_PHI]
    if phi == RIGHT_ANGLE:  # there sin^2(angle) = (n . n_b)^2: computed so, bitwise the calibrated step edge's n_z^2
        wb = nx * cors[cid, K_NBX] + nz * cors[cid, K_NBZ]
        wb = wb * wb
    else:
        nax, naz = cors[cid, K_NAX], cors[cid, K_NAZ]
        ang = math.atan2(nx * naz - nz * nax, nax * nx + naz * nz)  # clockwise angle from n_a
        sb = math.sin(0.5 * math.pi * ang / phi)
        wb = sb * sb
    sa, sbb = int(cors[cid, K_SA]), int(cors[cid, K_SB])
    mus = (1.0 - wb) * segs[sa, S_MUS] + wb * segs[sbb, S_MUS]
    mud = (1.0 - wb) * segs[sa, S_MUD] + wb * segs[sbb, S_MUD]
    pexp = (1.0 - wb) * segs[sa, S_P] + wb * segs[sbb, S_P]
    return mus, mud, pexp


@nb.njit(cache=True)
def query_batch(
    segs: np.ndarray, nseg: np.ndarray, cors: np.ndarray, cells: np.ndarray, ncell: np.ndarray, x0: np.ndarray,
    b: int, px: np.ndarray, pz: np.ndarray, window: float = 0.5,
) -> np.ndarray:  # fmt: skip
    """The compiled point query for an array of points of crawler ``b`` (through the spatial index, each point
    with its own window of +/- ``window`` m): depth, nx, nz, seg, mu_s, mu_d, p arrays."""
    n = px.shape[0]
    out = np.zeros((n, 7))
    for i in range(n):
        lo, hi = segment_window(cells[b], ncell[b], x0[b], nseg[b], segs[b], px[i] - window, px[i] + window)
        top = window_top(segs[b], lo, hi)
        d, nx, nz, s, mus, mud, pe = point_query(px[i], pz[i], segs[b], cors[b], lo, hi, top)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5], out[i, 6] = d, nx, nz, s, mus, mud, pe
    return out


def query_reference(
    segs: np.ndarray, cors: np.ndarray, px: np.ndarray | float, pz: np.ndarray | float
) -> tuple[np.ndarray, ...]:
    """NumPy reference of ``point_query`` over all segments (vectorised over points)."""
    px = np.atleast_1d(np.asarray(px, dtype=float))
    pz = np.atleast_1d(np.asarray(pz, dtype=float))
    shape = np.broadcast(px, pz).shape
    px, pz = np.broadcast_to(px, shape).ravel(), np.broadcast_to(pz, shape).ravel()
    ax, az, bx, bz = (segs[:, c][None] for c in (S_AX, S_AZ, S_BX, S_BZ))
    tx, tz, nx, nz, ln = (segs[:, c][None] for c in (S_TX, S_TZ, S_NX, S_NZ, S_LEN))
    x, z = px[:, None], pz[:, None]
    over = (ax <= x) & (x < bx)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(over, az + (x - ax) * (bz - az) / (bx - ax), np.inf)
    inside = (over & (z < h)).any(axis=1)
    dx, dz = x - ax, z - az
    t = dx * tx + dz * tz
    cx = np.where(t <= 0, ax, np.where(t >= ln, bx, x - (dx * nx + dz * nz) * nx))
    cz = np.where(t <= 0, az, np.where(t >= ln, bz, z - (dx * nx + dz * nz) * nz))
    dist = np.hypot(x - cx, z - cz)
    interior = (t > 0) & (t < ln)
    dist = np.where(interior, np.abs(dx * nx + dz * nz), dist)
    bs = np.argmin(dist, axis=1)
    r = np.arange(len(px))
    depth = dist[r, bs]
    with np.errstate(divide="ignore", invalid="ignore"):
        vnx = np.where(depth > 0, (cx[r, bs] - px) / depth, segs[bs, S_NX])
        vnz = np.where(depth > 0, (cz[r, bs] - pz) / depth, segs[bs, S_NZ])
    onx = np.where(interior[r, bs], segs[bs, S_NX], vnx)
    onz = np.where(interior[r, bs], segs[bs, S_NZ], vnz)
    mus, mud, pe = segs[bs, S_MUS].copy(), segs[bs, S_MUD].copy(), segs[bs, S_P].copy()
    hb = np.zeros(len(px))
    ob = np.full(len(px), -1)
    kk = np.zeros(len(px))
    exempt = np.zeros(len(px), dtype=bool)
    for col, step in ((S_CA, -1), (S_CB, 1)):
        cid = segs[bs, col].astype(int)
        ok = cid >= 0
        o = np.clip(bs + step, 0, len(segs) - 1)
        k = np.where(ok, cors[np.clip(cid, 0, max(len(cors) - 1, 0))][:, K_SMK] if len(cors) else 0.0, 0.0)
        b_o = (segs[o, S_AX] - px) * segs[o, S_NX] + (segs[o, S_AZ] - pz) * segs[o, S_NZ]
        r = np.where(ok, cors[np.clip(cid, 0, max(len(cors) - 1, 0))][:, K_R] if len(cors) else 0.0, 0.0)
        exempt |= ok & (k < 0) & (depth < r) & (b_o < r)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(ok & (k > 0), (k - np.abs(b_o - depth)) / k, 0.0)
        take = h > hb
        hb, ob, kk = np.where(take, h, hb), np.where(take, o, ob), np.where(take, k, kk)
    w = 0.5 * hb
    o = np.clip(ob, 0, len(segs) - 1)
    has = ob >= 0
    depth = np.where(has, depth - 0.25 * kk * hb * hb, depth)
    bnx = np.where(has, (1 - w) * onx + w * segs[o, S_NX], onx)
    bnz = np.where(has, (1 - w) * onz + w * segs[o, S_NZ], onz)
    nrm = np.hypot(bnx, bnz)
    bnx, bnz = bnx / nrm, bnz / nrm
    mus = np.where(has, (1 - w) * mus + w * segs[o, S_MUS], mus)
    mud = np.where(has, (1 - w) * mud + w * segs[o, S_MUD], mud)
    pe = np.where(has, (1 - w) * pe + w * segs[o, S_P], pe)
    contact = inside & (depth > 0) & ~exempt
    res = (
        np.where(contact, depth, 0.0),
        np.where(contact, bnx, 0.0),
        np.where(contact, bnz, 1.0),
        np.where(contact, bs, -1),
        np.where(contact, mus, 0.0),
        np.where(contact, mud, 0.0),
        np.where(contact, pe, 0.0),
    )
    return tuple(a.reshape(shape) for a in res)


def corners_near(terrain_batch: TerrainBatch, b: int, x: float, z: float, reach: float) -> np.ndarray:
    """Ids of crawler ``b``'s convex corners whose rounding circle comes within ``reach`` of (x, z)."""
    c = terrain_batch.corners[b, : terrain_batch.ncor[b]]
    d = np.hypot(c[:, K_CX] - x, c[:, K_CZ] - z)
    return np.flatnonzero(d < reach + c[:, K_R])
