"""The crawler substep, compiled: belt contacts against the terrain, forces, rigid-body update.

All arrays are batch-first (``B`` crawlers, ``N`` track shoes each: the paper's crawler track elements, one
reference point per shoe, Sec. 2 and Fig. 1; their columns: ``layout``). ``advance_range`` advances a range of
crawlers by ``n_sub`` substeps of ``dt``; the entry points (``kernel``: serial, recording; ``parallel``: threaded)
call it. One crawler is a batch of one, so the single env and the vector env share this code.

Per substep and crawler (paper Fig. 4 flowchart):

1. belt speed follows the command, rate-limited (``max_accel``) and bounded (``max_speed``);
2. the shoes' reference points ``i`` sit at arc length ``phase + i L / N`` on the orbit; world position
   ``r0 + A r_i`` (Eq. 1), velocity ``v0 + omega x (A r_i) + u A t_i`` (Eq. 2, the rigid-body term taken about the CG);
3. contacts against each crawler's own terrain (``terrain.py``: a profile of straight segments, padded across the
   batch, the segments near the crawler found with one cell-table lookup): every reference point by the terrain's
   point query (depth, normal and surface of the nearest face; smooth at convex corners, so the normal never jumps
   across a solid's diagonal); plus one contact per convex corner (rounded with its radius) that touches the belt,
   against the exact belt surface (``belt``: a corner meets the belt between reference points, with the belt's
   normal). A point contact's tangential displacement is projected onto the new tangent when its normal turns;
4. per contact, the normal and tangential forces of Eqs. 5-7 (``contact_laws``);
5. forces and torques about the CG are summed (Eqs. 8-11) and the planar equations of motion (Eq. 12) are
   integrated by linearly implicit Euler: ``(M + dt D + dt^2 K) dv = dt (F - dt K v_c)`` with ``D`` and ``K`` the
   summed damping and stiffness of the active contacts and ``v_c`` their current closing speeds; then positions
   move with the new velocities. The stiff, heavily damped contacts are thereby stable at the paper's 1 ms.

A crawler whose state turns non-finite (``status`` 1, ``NON_FINITE``) or physically impossible (``status`` 2,
``IMPLAUSIBLE``: a kinetic energy above ``energy_cap``, more than the drive and the deepest fall in the scene can
give, the sign of an integrator that lost stability) is frozen at the state it had at the start of the call and
flagged, never propagated. More convex corners touching one belt than it has edge slots is flagged too (``status``
3, ``EDGE_OVERFLOW``), never silently dropped.

The contact laws, the belt and the terrain queries are inlined into ``advance_range`` and compiled with its options.
numba's cache checks only the file of the cached function itself: after editing one of those modules, clear
``NUMBA_CACHE_DIR`` (or touch this file) or the cached kernel keeps the old code.

Longer than the other modules: the substep is one function (``_advance_one``) whose loop cannot be cut into
separately compiled calls without changing its compiled code.
"""

# Formatting: the compiled kernels' long signatures and call sites (~20 arrays each; the contact laws' 16 values in
# and out) stay compact between ``# fmt: off`` / ``# fmt: on`` (signatures: ``# fmt: skip``): one argument a line,
# as ``ruff format`` writes them, would repeat the same 20 lines at every call site. Layout only: the arguments, their
# order and the compiled code are unchanged.

from __future__ import annotations

import math
import warnings

import numba as nb
import numpy as np
from numba.core.errors import NumbaPerformanceWarning

from .belt import belt_box, belt_closest, belt_distance_bound, orbit_point, orbit_row, orbit_tangent
from .contact_laws import contact_terms, level_contact_terms
from .layout import (
    C_AMAX,
    C_B,
    C_DT,
    C_GX,
    C_GZ,
    C_INERTIA,
    C_K,
    C_LEN,
    C_MASS,
    C_N,
    C_OX,
    C_OZ,
    C_RMAX,
    C_UMAX,
    C_UNIT,
    C_ZREF,
    EDGE_OVERFLOW,
    FREE,
    IMPLAUSIBLE,
    N_OUT,
    NON_FINITE,
    O_DEPTH,
    O_FN,
    O_FT,
    O_NX,
    O_NZ,
    O_X,
    O_XI,
    O_Z,
)
from .terrain_batch import K_CX, K_CZ, K_R, S_AX, S_AZ, S_BX, S_CB, S_MUD, S_MUS, S_NX, S_P, S_XIP
from .terrain_query import (
    DEPTH_WINDOW,
    corner_surface,
    level_shortcut,
    plain_level_at,
    point_query,
    segment_window,
    window_top,
)

# Shoe culling (``_advance_one``): the shoes' reference positions are refreshed every SHOE_REFRESH substeps; a shoe
# is culled when it lies above the window's highest vertex, or inside the plain level segment under the CG and above
# it, by more than its possible travel since plus CULL_MARGIN [m] (far above the rounding of the positions, ~1e-13 m
# at 1 km). Open: 20 substeps (one env control step; the refresh then costs one interpolation per shoe and call).
SHOE_REFRESH = 20
CULL_MARGIN = 1e-6
# A terrain corner is skipped when a lower bound on its distance from the belt exceeds its radius by this [m] (the
# rounding of the bound and of the exact distance, ~1e-16 m at the belt's size, far below).
CORNER_CLEAR_MARGIN = 1e-9

# Fast-math without no-NaN/no-inf (the finiteness check must survive) and without reassociation (a sum's order then
# depends on the vectorization the target chooses). With FMA contraction ("contract": a * b + c rounded once, as
# accurate or more, and faster): the recorded trajectories move by <= 1e-14 in the state with the float32
# observations unchanged (tests/reference_trajectory.py). The serial, the parallel and the recording build call the
# same compiled ``advance_range`` (int64 bounds in all three: one compilation of the crawler step, not three);
# serial == parallel byte for byte is tested all the same (tests/test_terrain_kernel.py). The literal Table 2 path of
# the level law may fuse differently from the general-argument one (in the last bits of a few contacts), chosen per
# crawler, so as reproducible. A CPU without FMA3 (x86 before ~2013), or NUMBA_CPU_NAME=generic, rounds differently
# (the byte-for-byte reference tests would then fail).
_FAST = {"nsz", "arcp", "afn", "contract"}

# ``advance_range`` is built by the parallel pipeline without a prange in it (why: there); numba would warn.
warnings.filterwarnings(
    "ignore", message="(?s).*parallel=True' was specified but no transformation", category=NumbaPerformanceWarning
)


@nb.njit(cache=True, inline="always")
def _belt_travel_bound(u: float, umax: float, dumax: float, dt: float) -> float:
    """How far [m] a shoe can move along the belt in the next SHOE_REFRESH substeps, from belt speed ``u``: the
    speed after j rate-limited updates is at most min(umax, |u| + j dumax) (any u: the update bounds it by umax)."""
    travel = 0.0
    au = abs(u)
    for j in range(1, SHOE_REFRESH + 1):
        travel += min(umax, au + j * dumax)
    return travel * dt


@nb.njit(cache=True, inline="always")
def _record(out, b: int, i: int, fn, ft, nx, nz, depth, xi, px, pz) -> None:
    """Contact ``i`` of crawler ``b`` into the output channels (last substep of a call)."""
    out[b, i, O_FN] = fn
    out[b, i, O_FT] = ft
    out[b, i, O_NX] = nx
    out[b, i, O_NZ] = nz
    out[b, i, O_DEPTH] = depth
    out[b, i, O_XI] = xi
    out[b, i, O_X] = px
    out[b, i, O_Z] = pz


@nb.njit(cache=True, inline="always")
def edge_slot(eslot: np.ndarray, b: int, n_edge: int, cid: int, used: int) -> int:
    """The edge slot of crawler ``b`` that holds corner ``cid`` (it keeps its tangential state), else the first free
    slot not yet taken this substep (bit set in ``used``), else -1 (more touching corners than slots)."""
    for q in range(n_edge):
        if eslot[b, q] == cid:
            return q
    for q in range(n_edge):
        if eslot[b, q] < 0 and not (used >> q) & 1:
            return q
    return -1


@nb.njit(cache=True, inline="always")
def energy_cap(m: float, umax: float, g: float, step_height: float, z_ref: float, radius: float) -> float:
    """The largest kinetic energy [J] a crawler can physically have: the whole body at twice the belt's top speed
    (the drive accelerates the body through friction up to the belt speed; twice for rotation and rebounds) plus a
    fall from the highest place in the scene (the CG an orbit radius above the step top, or where it was placed)
    to an orbit radius below the ground. Contacts and slip only dissipate (tests/test_physics_analytic.py)."""
    return 0.5 * m * (2.0 * umax) ** 2 + m * g * (max(step_height + radius, z_ref) + radius)


# Inlined into ``advance_range``, whose compile options it runs with (fastmath, error model).
@nb.njit(cache=True, inline="always")
def _advance_one(
    b, n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table, feats, cst, out,
    status, kin, cull, box,
):  # fmt: skip
    if status[b] != 0:
        return
    cb = cst[b]
    m = cb[C_MASS]
    inertia = cb[C_INERTIA]
    k = cb[C_K]
    bd = cb[C_B]
    nexp = cb[C_N]
    length = cb[C_LEN]
    umax = cb[C_UMAX]
    dt = cb[C_DT]
    unit = cb[C_UNIT]
    dumax = cb[C_AMAX] * dt
    ox = cb[C_OX]
    oz = cb[C_OZ]
    grav = math.sqrt(cb[C_GX] ** 2 + cb[C_GZ] ** 2)
    # The terrain's highest vertex is where a fall can start; below the ground (a drop, a ditch) it can go deeper.
    e_cap = energy_cap(m, umax, grav, zr[b, 1], cb[C_ZREF], cb[C_RMAX]) + m * grav * max(0.0, -zr[b, 0])
    n_edge = eslot.shape[1]
    n_pts = contact.shape[1] - n_edge  # then one slot per convex terrain corner touching the belt
    rmax = cb[C_RMAX]
    bxmin, bxmax, bzmin, bzmax = box  # ``belt_box(feats)``, one per batch: taken once per call of the range
    m_tab = table.shape[0] - 1
    scale = m_tab / length
    spacing = length / n_pts
    # Table 2's stiffness exponent and lengths in metres (every crawler unless the contact law is changed): the level
    # law then runs with them as literals (x * 1.0 and the exponent tests fold away; the same operations, fused by FMA
    # contraction a little differently: see ``_FAST``).
    table2 = nexp == 1.5 and unit == 1.0

    x, z, th, vx, vz, w = state[b, 0], state[b, 1], state[b, 2], state[b, 3], state[b, 4], state[b, 5]
    phase, u, cmd = belt[b, 0], belt[b, 1], belt[b, 2]
    # The belt state must be finite with the phase in [0, 2 length) (the orbit lookup wraps once): ``check_belts``
    # makes it so before every call of the simulator, once per call instead of here.
    sg = segs[b]
    cr = cors[b]
    xb = xis[b]  # this crawler's rows (views): cheaper addressing in the shoe loops
    ctb = contact[b]
    cnb = cnrm[b]
    # Culling: every SHOE_REFRESH substeps the shoes' body-frame positions are kept in ``ref``; until the next
    # refresh a shoe is at most ``reach`` from there (``_belt_travel_bound`` from the belt speed at the refresh; the
    # tabulated orbit's chords are no longer than their arcs), so a shoe whose lowest possible world height is above
    # every terrain vertex of the window is free without interpolating its position (``point_query`` would return
    # at its first test). ``cull``'s rows: the refreshed positions (x, z), this substep's world heights of them and
    # their x relative to the CG.
    refx = cull[0]
    refz = cull[1]
    hz = cull[2]
    hx = cull[3]
    tf = table.reshape(table.size)  # (x, z, tx, tz) rows, flat (a view)
    # ``kin``: this substep's kinematics of the shoes not culled, computed in one branch-light pass before the
    # contact pass (independent iterations the processor overlaps), one row per kept shoe in shoe order: relative
    # position (rx, rz), world height, belt tangent, shoe index. The contact pass then runs over the kept shoes only.
    reach = math.inf

    for it in range(n_sub):
        last = it == n_sub - 1
        if it % SHOE_REFRESH == 0:
            # The bound needs the phase in [0, length) (where the kernel keeps it; a phase written from outside is
            # wrapped by the first substep, which the tabulated positions do not follow): else no culling until
            # the next refresh.
            reach = _belt_travel_bound(u, umax, dumax, dt) + CULL_MARGIN if 0.0 <= phase < length else math.inf
            for i in range(n_pts):
                j, f, g = orbit_row(phase + i * spacing, length, scale, m_tab)
                refx[i], refz[i] = orbit_point(tf, j, f, g, ox, oz)
        du = cmd - u
        if du > dumax:
            du = dumax
        elif du < -dumax:
            du = -dumax
        u = min(max(u + du, -umax), umax)
        c = math.cos(th)
        s = math.sin(th)
        fx = fz = tq = m00 = m01 = m02 = m11 = m12 = m22 = prx = prz = prt = 0.0
        # The segments any belt point or corner can touch: one contiguous range (x is monotone along the profile).
        lo, hi = segment_window(
            cells[b], ncell[b], x0[b], nseg[b], sg, x - rmax - DEPTH_WINDOW, x + rmax + DEPTH_WINDOW
        )
        ztop = window_top(sg, lo, hi)
        # The plain level segment under the CG, if any: the shoes over it are answered as point_query's level
        # shortcut would answer them, without its search (same numbers; most shoe contacts are there).
        lv = plain_level_at(sg, lo, hi, x)
        lax, lbx = (sg[lv, S_AX], sg[lv, S_BX]) if lv >= 0 else (math.inf, -math.inf)
        laz = sg[lv, S_AZ] if lv >= 0 else 0.0
        lnx = sg[lv, S_NX] if lv >= 0 else 0.0
        lmus = sg[lv, S_MUS] if lv >= 0 else 0.0
        lmud = sg[lv, S_MUD] if lv >= 0 else 0.0
        lp = sg[lv, S_P] if lv >= 0 else 0.0

        zcull = ztop + reach
        # A shoe that stays over the plain level segment under the CG and on or above it is free as well
        # (level_shortcut's first answer): culled when its refreshed position is more than ``reach`` inside the
        # segment's x range and above it (no such segment: an empty range). Before a step most of the shoes below
        # its top are so. Only the level segment's: the same bound for any segment under the CG (slopes, the step
        # top) was slower (more live values in the shoe loops).
        zlev = laz + reach
        xlo = lax + reach - x
        xhi = lbx - reach - x
        for i in range(n_pts):  # a loop of its own, so that it is vectorized
            hz[i] = z + (s * refx[i] + c * refz[i])
            hx[i] = c * refx[i] - s * refz[i]
        if last:  # the shoes' outputs: zero unless in contact (the contact pass records those)
            for i in range(n_pts):
                for q in range(N_OUT):
                    out[b, i, q] = 0.0
        nk = 0  # kept shoes
        for i in range(n_pts):
            if hz[i] >= zcull or (hz[i] >= zlev and xlo <= hx[i] < xhi):
                ctb[i] = FREE  # culled: free, as point_query would find at its first test
                continue
            j, f, g = orbit_row(phase + i * spacing, length, scale, m_tab)
            lx, lz = orbit_point(tf, j, f, g, ox, oz)
            rz = s * lx + c * lz
            kin[nk, 0] = c * lx - s * lz
            kin[nk, 1] = rz
            kin[nk, 2] = z + rz
            kin[nk, 3], kin[nk, 4] = orbit_tangent(tf, j, f, g)
            kin[nk, 5] = i
            nk += 1
        for q in range(nk):
            i = int(kin[q, 5])
            pz = kin[q, 2]
            rx = kin[q, 0]
            rz = kin[q, 1]
            if pz >= ztop:
                depth = 0.0
            else:
                px = x + rx
                d = level_shortcut(px, pz, lax, lbx, laz)
                if d >= 0.0:  # the plain level segment's answer (d = 0: free)
                    depth, nx, nz, _seg, mus, mud, pexp = d, lnx, 1.0, lv, lmus, lmud, lp
                else:
                    depth, nx, nz, _seg, mus, mud, pexp = point_query(px, pz, sg, cr, lo, hi, ztop)
            if depth <= 0.0:
                ctb[i] = FREE
                continue
            ltx = kin[q, 3]
            ltz = kin[q, 4]
            pvx = vx - w * rz + u * (c * ltx - s * ltz)
            pvz = vz + w * rx + u * (s * ltx + c * ltz)
            xi = xb[i]
            if ctb[i] != FREE and sg[_seg, S_XIP] != 0.0:
                # The tangential spring is anchored in the terrain: where the surface under the point turns, keep its
                # projection on the new tangent (a flat face: factor exactly 1; a sudden 90 deg turn: reset to 0).
                xi *= cnb[i, 0] * nx + cnb[i, 1] * nz
            cnb[i, 0] = nx
            cnb[i, 1] = nz
            if nx == 0.0 and nz == 1.0 and table2:  # Table 2's n and unit as constants the compiler folds
                # fmt: off
                fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = level_contact_terms(
                    depth, rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, 1.5, 1.0, dt, fx, fz, tq, m00, m01,
                    m02, m11, m12, m22, prx, prz, prt,
                )
                # fmt: on
            elif nx == 0.0 and nz == 1.0:
                # fmt: off
                fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = level_contact_terms(
                    depth, rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, nexp, unit, dt, fx, fz, tq, m00, m01,
                    m02, m11, m12, m22, prx, prz, prt,
                )
                # fmt: on
            else:
                # fmt: off
                fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = contact_terms(
                    depth, nx, nz, rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, nexp, unit, dt, fx, fz, tq,
                    m00, m01, m02, m11, m12, m22, prx, prz, prt,
                )
                # fmt: on
            xb[i] = xi
            ctb[i] = st
            if last:
                _record(out, b, i, fn, ft, nx, nz, depth, xi, x + rx, pz)

        # Convex terrain corners (circles of their rounding radius) against the exact belt surface: one slot each
        # while they touch; a corner keeps its slot, and with it its tangential state, for as long as it touches.
        used = 0
        for sidx in range(lo, hi):
            cid = int(sg[sidx, S_CB])
            if cid < 0:
                continue
            rho = cr[cid, K_R]
            ccx = cr[cid, K_CX] - x
            ccz = cr[cid, K_CZ] - z
            if ccx * ccx + ccz * ccz >= (rmax + rho) ** 2:  # out of the belt's reach
                continue
            qx = c * ccx + s * ccz - ox  # corner centre in the belt geometry's frame
            qz = -s * ccx + c * ccz - oz
            # Within the belt's reach but clear of it by more than its radius (a corner ahead of the crawler, or
            # above its belt): no contact, as the exact distance below would find, without computing it.
            if belt_distance_bound(qx, qz, feats, bxmin, bxmax, bzmin, bzmax) > rho + CORNER_CLEAR_MARGIN:
                continue
            dist, bnx, bnz, bpx, bpz, btx, btz = belt_closest(qx, qz, feats)
            depth = rho - dist
            if depth <= 0.0:
                continue
            bpx += ox  # the closest belt point, back in the body frame
            bpz += oz
            j = edge_slot(eslot, b, n_edge, cid, used)
            if j < 0:  # more corners touch than there are slots: flagged and frozen, never silently dropped
                status[b] = EDGE_OVERFLOW
                return
            eslot[b, j] = cid
            used |= 1 << j
            ie = n_pts + j
            nx = -(c * bnx - s * bnz)  # terrain normal = the belt's inward normal, in the world
            nz = -(s * bnx + c * bnz)
            rx = c * bpx - s * bpz
            rz = s * bpx + c * bpz
            pvx = vx - w * rz + u * (c * btx - s * btz)
            pvz = vz + w * rx + u * (s * btx + c * btz)
            mus, mud, pexp = corner_surface(cr, sg, cid, nx, nz)
            # fmt: off
            fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = contact_terms(
                depth, nx, nz, rx, rz, pvx, pvz, xb[ie], ctb[ie], pexp, mus, mud, k, bd, nexp, unit, dt, fx, fz, tq,
                m00, m01, m02, m11, m12, m22, prx, prz, prt,
            )
            # fmt: on
            xb[ie] = xi
            ctb[ie] = st
            if last:
                _record(out, b, ie, fn, ft, nx, nz, depth, xi, x + rx, z + rz)
        for q in range(n_edge):
            if not (used >> q) & 1:
                eslot[b, q] = -1
                ctb[n_pts + q] = FREE
                if last:
                    for r in range(N_OUT):
                        out[b, n_pts + q, r] = 0.0

        # (M + dt D + dt^2 K) dv = dt (F + predictor), symmetric 3x3 solved by cofactors.
        a00 = m + dt * m00
        a01 = dt * m01
        a02 = dt * m02
        a11 = m + dt * m11
        a12 = dt * m12
        a22 = inertia + dt * m22
        r0 = dt * (fx + m * cb[C_GX] + prx)
        r1 = dt * (fz + m * cb[C_GZ] + prz)
        r2 = dt * (tq + prt)
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        det = a00 * c00 + a01 * c01 + a02 * c02
        vx += (c00 * r0 + c01 * r1 + c02 * r2) / det
        vz += (c01 * r0 + c11 * r1 + c12 * r2) / det
        w += (c02 * r0 + c12 * r1 + c22 * r2) / det
        x += dt * vx
        z += dt * vz
        th += dt * w
        phase += u * dt
        phase -= length * math.floor(phase / length)
        if not (math.isfinite(x) and math.isfinite(z) and math.isfinite(th) and math.isfinite(vx + vz + w)):
            status[b] = NON_FINITE
            return
        if 0.5 * (m * (vx * vx + vz * vz) + inertia * w * w) > e_cap:
            status[b] = IMPLAUSIBLE
            return

    state[b, 0] = x
    state[b, 1] = z
    state[b, 2] = th
    state[b, 3] = vx
    state[b, 4] = vz
    state[b, 5] = w
    belt[b, 0] = phase
    belt[b, 1] = u


# One compiled call per range of crawlers, the crawler step inlined into its loop: a compiled call takes a reference
# on each of its 20 array arguments on entry and drops it on return (numba's reference counts: 40 atomic updates),
# which a call per crawler would pay for every crawler.
# ``parallel=True`` though nothing in it runs in parallel: numba's parallel pipeline compiles the crawler step into
# much faster code than its plain one. error_model "numpy": no zero-divisor checks (a zero divisor gives inf / NaN,
# which the finiteness check flags as NON_FINITE, instead of an exception out of the compiled loop).
@nb.njit(cache=True, fastmath=_FAST, parallel=True, error_model="numpy")
def advance_range(
    b0: int, b1: int, n_sub: int, state: np.ndarray, belt: np.ndarray, xis: np.ndarray, contact: np.ndarray,
    cnrm: np.ndarray, eslot: np.ndarray, segs: np.ndarray, nseg: np.ndarray, cors: np.ndarray, cells: np.ndarray,
    ncell: np.ndarray, x0: np.ndarray, zr: np.ndarray, table: np.ndarray, feats: np.ndarray, cst: np.ndarray,
    out: np.ndarray, status: np.ndarray, kin: np.ndarray, cull: np.ndarray,
) -> None:  # fmt: skip
    """``_advance_one`` for crawlers ``b0 .. b1 - 1``."""
    box = belt_box(feats)  # the batch's one belt geometry (per-crawler CG offsets are applied to the query point)
    for b in range(b0, b1):
        # fmt: off
        _advance_one(
            b, n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table, feats,
            cst, out, status, kin, cull, box,
        )
        # fmt: on


@nb.njit(cache=True, inline="always")
def scratch_arrays(contact: np.ndarray, eslot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The scratch arrays of ``_advance_one``: ``kin`` (N, 6) and ``cull`` (4, N), N shoes. Allocated by its callers
    once per call, not per crawler (an allocation is a large part of a quiet crawler's step); in ``advance_parallel``,
    one pair per thread's share of the prange (numba allocates it there)."""
    n_pts = contact.shape[1] - eslot.shape[1]
    return np.empty((n_pts, 6)), np.empty((4, n_pts))
