"""The compiled substep loop: belt contacts against the terrain, forces, rigid-body update.

All arrays are batch-first (``B`` crawlers, ``N`` track shoes each: the paper's crawler track elements, one
reference point per shoe, Sec. 2 and Fig. 1). One call advances every crawler by
``n_sub`` substeps of ``dt``; one crawler is a batch of one, so the single env and the vector env share this code.

Per substep and crawler (paper Fig. 4 flowchart):

1. belt speed follows the command, rate-limited (``max_accel``) and bounded (``max_speed``);
2. the shoes' reference points ``i`` sit at arc length ``phase + i L / N`` on the orbit; world position
   ``r0 + A r_i`` (Eq. 1), velocity ``v0 + omega x (A r_i) + u A t_i`` (Eq. 2, the rigid-body term taken about the CG);
3. contacts against each crawler's own terrain (``terrain.py``: a profile of straight segments, padded across the
   batch, the segments near the crawler found with one cell-table lookup): every reference point by the terrain's
   point query (depth, normal and surface of the nearest face; smooth at convex corners, so the normal never jumps
   across a solid's diagonal); plus one contact per convex corner (rounded with its radius) that touches the belt,
   against the exact belt surface (a corner meets the belt between reference points, with the belt's normal). A
   point contact's tangential displacement is projected onto the new tangent when its normal turns;
4. per contact, normal force ``f_n = max(0, k d^n + b d^p d_dot)`` (Eq. 5; clamped: the over-damped contact would
   pull); tangential stick force ``-(k |xi|^n sgn xi + b |xi|^p xi_dot)`` on the displacement ``xi`` since contact
   began (Eq. 6); above ``mu_s f_n`` the contact slips at ``mu_d f_n`` (Eq. 7) and ``xi`` is reset so the spring
   alone equals ``mu_d f_n`` (a reversal then leaves slip at once). Lengths enter the law in ``length_unit``;
5. forces and torques about the CG are summed (Eqs. 8-11) and the planar equations of motion (Eq. 12) are
   integrated by linearly implicit Euler: ``(M + dt D + dt^2 K) dv = dt (F - dt K v_c)`` with ``D`` and ``K`` the
   summed damping and stiffness of the active contacts and ``v_c`` their current closing speeds; then positions
   move with the new velocities. The stiff, heavily damped contacts are thereby stable at the paper's 1 ms.

A crawler whose state turns non-finite (``status`` 1, ``NON_FINITE``) or physically impossible (``status`` 2,
``IMPLAUSIBLE``: a kinetic energy above ``energy_cap``, more than the drive and the deepest fall in the scene can
give, the sign of an integrator that lost stability) is frozen at the state it had at the start of the call and
flagged, never propagated. More convex corners touching one belt than it has edge slots is flagged too (``status``
3, ``EDGE_OVERFLOW``), never silently dropped.
"""

from __future__ import annotations

import math
import warnings

import numba as nb
import numpy as np
from numba.core import cgutils, types
from numba.core.errors import NumbaPerformanceWarning
from numba.extending import intrinsic

from .terrain import (
    DEPTH_WINDOW,
    K_CX,
    K_CZ,
    K_R,
    S_AX,
    S_AZ,
    S_BX,
    S_CB,
    S_MUD,
    S_MUS,
    S_NX,
    S_P,
    S_XIP,
    corner_surface,
    level_shortcut,
    plain_level_at,
    point_query,
    segment_window,
    window_top,
)

# Columns of the per-crawler constants ``cst`` (B, N_CONST) (see ``pack_constants``). C_OX, C_OZ: the body offset,
# the shift of the belt geometry relative to the nominal CG frame (0 for the nominal crawler).
(C_MASS, C_INERTIA, C_GX, C_GZ, C_K, C_B, C_N, C_PG, C_PW, C_RHO, C_LEN, C_UMAX, C_AMAX, C_DT, C_UNIT,
 C_RMAX, C_OX, C_OZ, C_ZREF) = range(19)
N_CONST = 19
# C_ZREF: the CG height the crawler was placed at [m] (the highest point a fall can start from, besides the step).

# Codes of ``status``: healthy, non-finite state, physically impossible state (see the module docstring).
OK, NON_FINITE, IMPLAUSIBLE, EDGE_OVERFLOW = 0, 1, 2, 3

# Channels of the per-contact output ``out`` (written on the last substep of a call).
O_FN, O_FT, O_NX, O_NZ, O_DEPTH, O_XI, O_X, O_Z = range(8)
N_OUT = 8

# Shoe culling (``_advance_one``): the shoes' reference positions are refreshed every SHOE_REFRESH substeps; a shoe
# is culled when it lies above the window's highest vertex, or inside the plain level segment under the CG and above
# it, by more than its possible travel since plus CULL_MARGIN [m] (far above the rounding of the positions, ~1e-13 m
# at 1 km). Open: 20 substeps (one env control step; the refresh then costs one interpolation per shoe and call).
SHOE_REFRESH = 20
CULL_MARGIN = 1e-6
# A terrain corner is skipped when a lower bound on its distance from the belt exceeds its radius by this [m] (the
# rounding of the bound and of the exact distance, ~1e-16 m at the belt's size, far below).
CORNER_CLEAR_MARGIN = 1e-9

# Unsigned offsets into the flat orbit table (rows of 4: x, z, tx, tz).
U1, U2, U3, U4, U5, U6, U7 = (np.uint64(v) for v in range(1, 8))

# Contact states of ``contact``.
FREE, STICK, SLIP = 0, 1, 2

# Accumulator slots (force, torque, damping+stiffness matrix, predictor).
A_FX, A_FZ, A_TQ, A_M00, A_M01, A_M02, A_M11, A_M12, A_M22, A_PX, A_PZ, A_PT = range(12)
N_ACC = 12


@nb.njit(cache=True, inline="always")
def _pow_r(x: float, r: float, e: float) -> float:
    """``x**e`` given ``r = sqrt(x)`` (one square root serves the several powers of a contact)."""
    # Table 2's exponents are 0.5 and 1.5: sqrt is several times cheaper than a general pow.
    if e == 0.5:
        return r
    if e == 1.5:
        return x * r
    if e == 1.0:
        return x
    if e == 0.0:
        return 1.0
    return x**e


@nb.njit(cache=True, inline="always")
def _orbit_row(si: float, length: float, scale: float, m_tab: int):
    """The orbit table's row ``j`` and linear weights ``(f, g = 1 - f)`` at arc position ``si`` in [0, 2 length)
    (a shoe's belt phase plus its offset along the belt, wrapped once). One home for the lookup that the kernel's
    culling refresh, its shoe kinematics and ``contact_depths`` share; inlined, so the same operations in the
    same order as written out (bitwise unchanged)."""
    if si >= length:
        si -= length
    ui = si * scale
    j = int(ui)
    if j >= m_tab:  # si just below length can round to ui == m_tab, past the last row
        j = m_tab - 1
    f = ui - j
    return j, f, 1.0 - f


@nb.njit(cache=True, inline="always")
def _orbit_point(tf, j: int, f: float, g: float, ox: float, oz: float):
    """Body-frame belt point of orbit row ``j`` with weights ``(f, g)`` (``_orbit_row``), shifted by the body
    offset ``(ox, oz)``. ``tf``: the orbit table flat (rows of 4: x, z, tx, tz), read at rows j, j + 1 through an
    unsigned offset (no negative-index wrap-around code), the same products as a 2-D read."""
    o = nb.uint64(j) * U4
    return tf[o] * g + tf[o + U4] * f + ox, tf[o + U1] * g + tf[o + U5] * f + oz


@nb.njit(cache=True, inline="always")
def _orbit_tangent(tf, j: int, f: float, g: float):
    """The belt's travel direction (tx, tz) at orbit row ``j`` with weights ``(f, g)`` (as ``_orbit_point``)."""
    o = nb.uint64(j) * U4
    return tf[o + U2] * g + tf[o + U6] * f, tf[o + U3] * g + tf[o + U7] * f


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
def _edge_slot(eslot, b: int, n_edge: int, cid: int, used: int) -> int:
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
def _belt_box(feats):
    """(xmin, xmax, zmin, zmax): a box around the belt surface (body frame less the body offset; an arc's whole
    circle), for ``_belt_distance_bound``."""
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
def _belt_distance_bound(qx: float, qz: float, feats, xmin: float, xmax: float, zmin: float, zmax: float) -> float:
    """A lower bound on the distance of body-frame point q (less the body offset) from the belt surface when q is
    outside it: the belt is convex (the hull of its wheels), so it lies behind each of its straight runs' lines and
    inside its box, and q is at least as far from it as from any of those lines it is in front of."""
    bound = max(qx - xmax, xmin - qx, qz - zmax, zmin - qz)
    for f in range(feats.shape[0]):
        if feats[f, 0] == 0.0:
            bound = max(bound, (qx - feats[f, 1]) * feats[f, 5] + (qz - feats[f, 2]) * feats[f, 6])
    return bound


@nb.njit(cache=True, inline="always")
def _belt_closest(qx: float, qz: float, feats):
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
            if dl < 1e-12:
                continue
            ux, uz = dx / dl, dz / dl
            d = abs(dl - r)
            # The angle test (atan2) only where the arc would win: else neither candidate changes.
            wins = d < best
            wins_in = dl < r and r - dl < inside
            if not (wins or wins_in):
                continue
            off = (phi0 - math.atan2(uz, ux)) % (2.0 * math.pi)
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


@nb.njit(cache=True, inline="always")
def energy_cap(m: float, umax: float, g: float, step_height: float, z_ref: float, radius: float) -> float:
    """The largest kinetic energy [J] a crawler can physically have: the whole body at twice the belt's top speed
    (the drive accelerates the body through friction up to the belt speed; twice for rotation and rebounds) plus a
    fall from the highest place in the scene (the CG an orbit radius above the step top, or where it was placed)
    to an orbit radius below the ground. Contacts and slip only dissipate (tests/test_physics_analytic.py)."""
    return 0.5 * m * (2.0 * umax) ** 2 + m * g * (max(step_height + radius, z_ref) + radius)


@nb.njit(cache=True, inline="always")
def _add_outer(coef, ux, uz, ug, m00, m01, m02, m11, m12, m22):
    """The implicit matrix's six distinct entries (symmetric 3x3) plus ``coef u u^T`` for a contact direction
    ``u = (ux, uz, ug)`` (force x, force z, torque arm). Each entry is ``m + coef * a * b`` evaluated left to
    right, as the accumulating statements it replaces were, and inlined: results are bitwise the same."""
    return (m00 + coef * ux * ux, m01 + coef * ux * uz, m02 + coef * ux * ug, m11 + coef * uz * uz,
            m12 + coef * uz * ug, m22 + coef * ug * ug)  # fmt: skip


@nb.njit(cache=True, inline="always")
def _normal_law(depth, vn, pexp, k, bd, nexp, inv_u):
    """Eq. 5 of one contact at ``depth`` with closing speed ``-vn``: the normal force ``fn`` (not yet clamped),
    its damping ``cn`` [N s/m] and stiffness ``kn`` [N/m]. One home for the formulas of both accumulation forms
    (``_contact_terms``, ``_level_contact_terms``); inlined, so the same operations in the same order."""
    du = depth * inv_u
    rd = math.sqrt(du)
    sq = _pow_r(du, rd, nexp - 1.0) if nexp != 1.5 else rd
    cn = bd * _pow_r(du, rd, pexp) * inv_u
    fel = k * du * sq
    fn = fel - cn * vn
    kn = nexp * k * sq * inv_u
    return fn, cn, kn


@nb.njit(cache=True, inline="always")
def _tangential_law(xi, vt, fc, pexp, mus, mud, k, bd, nexp, unit, inv_u, dt):
    """Eqs. 6-7 of one closed contact: displacement ``xi``, tangential speed ``vt``, Coulomb bound on ``fc``.
    Returns the tangential force ``ft``, the new ``xi`` (before this substep's travel), the new state (STICK /
    SLIP), the coefficient of the implicit term along the tangent and whether it applies, and the predictor (STICK
    only)."""
    axi = abs(xi)
    xu = axi * inv_u
    rxu = math.sqrt(xu)
    sgn = 1.0 if xi > 0.0 else (-1.0 if xi < 0.0 else 0.0)
    ct = bd * _pow_r(xu, rxu, pexp) * inv_u
    ft = -(sgn * k * _pow_r(xu, rxu, nexp) + ct * vt)
    # Coulomb bound on the whole normal force, damper included: with Table 2's law (relaxation time b / (n k) =
    # 0.9 s) the damper carries a real share of the load whenever the body moves.
    if abs(ft) > mus * fc:
        fsgn = 1.0 if ft > 0.0 else -1.0
        ft = fsgn * mud * fc
        # Move the anchor so the spring is at most mud f_n (a reversal then leaves slip at once), never stretching
        # it: slip releases stored energy, it cannot add any.
        target = unit * (mud * fc / k) ** (1.0 / nexp)
        xi_new = -fsgn * min(target, axi) if xi * fsgn < 0.0 else 0.0
        # Slip opposing the sliding speed is applied as the damper mud f_n / |v_t| (implicit): an explicit
        # Coulomb force could reverse the sliding within one step and pump energy.
        opposing = fsgn * vt < 0.0
        cs = mud * fc / max(abs(vt), 1e-4) if opposing else 0.0
        return ft, xi_new, SLIP, cs, opposing, 0.0
    kt = nexp * k * _pow_r(xu, rxu, nexp - 1.0) * inv_u if axi > 0.0 else 0.0
    return ft, xi, STICK, ct + dt * kt, True, -dt * kt * vt


@nb.njit(cache=True, inline="always")
def _contact_terms(
    depth, nx, nz, rx, rz, pvx, pvz, xi, state, pexp, mus, mud, k, bd, nexp, unit, dt,
    fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt,
):  # fmt: skip
    """Forces of one contact (Eqs. 5-7) on the crawler, added with their implicit terms to the accumulators.

    (nx, nz): terrain outward normal; (rx, rz): contact point relative to the CG; (pvx, pvz): velocity of the belt
    material there; xi: tangential displacement so far (state FREE starts it at 0). Accumulators: force (fx, fz),
    torque tq, the implicit matrix m.. (``coef g g^T`` per direction ``g = (ux, uz, g2)``) and the predictor pr..;
    scalars (registers, not memory), each updated in the same order as ever. Returns fn, ft, new xi, new state,
    then the 12 accumulators."""
    inv_u = 1.0 / unit
    vn = pvx * nx + pvz * nz  # closing speed is -vn
    fn, cn, kn = _normal_law(depth, vn, pexp, k, bd, nexp, inv_u)
    ex, ez = nz, -nx
    vt = pvx * ex + pvz * ez
    if state == 0:
        xi = 0.0
    if fn <= 0.0:
        return 0.0, 0.0, xi + vt * dt, 1, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt
    g2 = rx * nz - rz * nx
    ceff = cn + dt * kn
    fx += fn * nx
    fz += fn * nz
    tq += fn * g2
    m00, m01, m02, m11, m12, m22 = _add_outer(ceff, nx, nz, g2, m00, m01, m02, m11, m12, m22)
    # Predictor: the spring at the end of the step sees the current closing speed.
    pr = -dt * kn * vn
    prx += pr * nx
    prz += pr * nz
    prt += pr * g2

    ft, xi_new, new_state, coef, implicit, pr = _tangential_law(xi, vt, fn, pexp, mus, mud, k, bd, nexp, unit, inv_u,
                                                                dt)  # fmt: skip
    g2 = rx * ez - rz * ex
    if implicit:
        m00, m01, m02, m11, m12, m22 = _add_outer(coef, ex, ez, g2, m00, m01, m02, m11, m12, m22)
    if new_state == STICK:
        prx += pr * ex
        prz += pr * ez
        prt += pr * g2
    fx += ft * ex
    fz += ft * ez
    tq += ft * g2
    return fn, ft, xi_new + vt * dt, new_state, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt


@nb.njit(cache=True, inline="always")
def _level_contact_terms(
    depth, rx, rz, pvx, pvz, xi, state, pexp, mus, mud, k, bd, nexp, unit, dt,
    fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt,
):  # fmt: skip
    """``_contact_terms`` for the terrain normal ``(nx, nz) = (+-0, 1)`` (a level face: most shoe contacts): the
    same law (``_normal_law``, ``_tangential_law``) with the accumulations' products by 0 and 1 left out. What is
    left out adds a zero or multiplies by one (exact for finite values): the results are the same values, up to the
    sign of a zero (tests/test_kernel_level_law.py compares both on random contacts). A non-finite input ends the
    crawler NON_FINITE either way, with the same frozen state (its contact outputs may differ)."""
    inv_u = 1.0 / unit
    vn = pvz  # pvx * nx + pvz * nz
    fn, cn, kn = _normal_law(depth, vn, pexp, k, bd, nexp, inv_u)
    vt = pvx  # pvx * ex + pvz * ez, (ex, ez) = (1, -+0)
    if state == 0:
        xi = 0.0
    if fn <= 0.0:
        return 0.0, 0.0, xi + vt * dt, 1, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt
    g2 = rx  # rx * nz - rz * nx
    ceff = cn + dt * kn
    fz += fn
    tq += fn * g2
    m11 += ceff
    m12 += ceff * g2
    m22 += ceff * g2 * g2
    pr = -dt * kn * vn
    prz += pr
    prt += pr * g2

    ft, xi_new, new_state, coef, implicit, pr = _tangential_law(xi, vt, fn, pexp, mus, mud, k, bd, nexp, unit, inv_u,
                                                                dt)  # fmt: skip
    g2 = -rz  # rx * ez - rz * ex
    if implicit:
        m00 += coef
        m02 += coef * g2
        m22 += coef * g2 * g2
    if new_state == STICK:
        prx += pr
        prt += pr * g2
    fx += ft
    tq += ft * g2
    return fn, ft, xi_new + vt * dt, new_state, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt


@nb.njit(cache=True, inline="always")
def _contact_force(
    depth, nx, nz, rx, rz, pvx, pvz, xi, state, pexp, mus, mud, k, bd, nexp, unit, dt, acc
):
    """``_contact_terms`` with the accumulators in the array ``acc`` (slots A_*). Returns fn, ft, new xi, new
    state."""
    (fn, ft, xi, st, acc[A_FX], acc[A_FZ], acc[A_TQ], acc[A_M00], acc[A_M01], acc[A_M02], acc[A_M11], acc[A_M12],
     acc[A_M22], acc[A_PX], acc[A_PZ], acc[A_PT]) = _contact_terms(
        depth, nx, nz, rx, rz, pvx, pvz, xi, state, pexp, mus, mud, k, bd, nexp, unit, dt, acc[A_FX], acc[A_FZ],
        acc[A_TQ], acc[A_M00], acc[A_M01], acc[A_M02], acc[A_M11], acc[A_M12], acc[A_M22], acc[A_PX], acc[A_PZ],
        acc[A_PT],
    )  # fmt: skip
    return fn, ft, xi, st


# Fast-math without no-NaN/no-inf (the finiteness check must survive) and without reassociation (a sum's order then
# depends on the vectorization the target chooses). With FMA contraction ("contract": a * b + c rounded once, as
# accurate or more): measured +6-7 % at make_vec(256), and the recorded trajectories move by <= 1e-14 in the state with
# the float32 observations unchanged (tests/reference_trajectory.py). The serial, the parallel and the recording build
# call the same compiled ``_advance_range`` (int64 bounds in all three: one compilation of the crawler step, not three);
# serial == parallel byte for byte is tested all the same (tests/test_terrain_kernel.py). The literal Table 2 path of
# the level law may fuse differently from the general-argument one (measured: <= 1.1e-15 relative in 25 of 456
# contacts), chosen per crawler, so as reproducible. A CPU without FMA3 (x86 before ~2013), or NUMBA_CPU_NAME=generic,
# rounds differently (the byte-for-byte reference tests would then fail).
_FAST = {"nsz", "arcp", "afn", "contract"}


# ``_advance_range`` is built by the parallel pipeline without a prange in it (why: there); numba would warn.
warnings.filterwarnings(
    "ignore", message="(?s).*parallel=True' was specified but no transformation", category=NumbaPerformanceWarning
)


# Inlined into ``_advance_range``, whose compile options it runs with (fastmath, error model).
@nb.njit(cache=True, inline="always")
def _advance_one(b, n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table,
                 feats, cst, out, status, kin, cull, box):  # fmt: skip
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
    bxmin, bxmax, bzmin, bzmax = box  # ``_belt_box(feats)``, one per batch: taken once per call of the range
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
    # makes it so before every call of the simulator (measured: the same test here cost the kernel 3-4 %).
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
    # position (rx, rz), world height, belt tangent, shoe index. The contact pass then runs over the kept shoes only
    # (a culled shoe cost it ~1.2 ns, ~30 of them a substep on the ground, 48 in the air).
    reach = math.inf

    for it in range(n_sub):
        last = it == n_sub - 1
        if it % SHOE_REFRESH == 0:
            # The bound needs the phase in [0, length) (where the kernel keeps it; a phase written from outside is
            # wrapped by the first substep, which the tabulated positions do not follow): else no culling until
            # the next refresh.
            reach = _belt_travel_bound(u, umax, dumax, dt) + CULL_MARGIN if 0.0 <= phase < length else math.inf
            for i in range(n_pts):
                j, f, g = _orbit_row(phase + i * spacing, length, scale, m_tab)
                refx[i], refz[i] = _orbit_point(tf, j, f, g, ox, oz)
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
        lo, hi = segment_window(cells[b], ncell[b], x0[b], nseg[b], sg, x - rmax - DEPTH_WINDOW,
                                x + rmax + DEPTH_WINDOW)  # fmt: skip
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
        # its top are so (13 % of the benchmark's crawlers have the face in their window: 40 shoes below the top,
        # 15 in contact). Measured: the same bound for any segment under the CG (slopes, the step top) was 2-3 %
        # slower on that state (more live values in the shoe loops), so only the level segment's.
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
            j, f, g = _orbit_row(phase + i * spacing, length, scale, m_tab)
            lx, lz = _orbit_point(tf, j, f, g, ox, oz)
            rz = s * lx + c * lz
            kin[nk, 0] = c * lx - s * lz
            kin[nk, 1] = rz
            kin[nk, 2] = z + rz
            kin[nk, 3], kin[nk, 4] = _orbit_tangent(tf, j, f, g)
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
                fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = _level_contact_terms(
                    depth, rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, 1.5, 1.0, dt,
                    fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt,
                )  # fmt: skip
            elif nx == 0.0 and nz == 1.0:
                fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = _level_contact_terms(
                    depth, rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, nexp, unit, dt,
                    fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt,
                )  # fmt: skip
            else:
                fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = _contact_terms(
                    depth, nx, nz, rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, nexp, unit, dt,
                    fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt,
                )  # fmt: skip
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
            # above its belt): no contact, as the exact distance below would find (measured: the serial kernel
            # 3.6 % faster on make_vec(256) states after 60 and 600 random steps; bitwise).
            if _belt_distance_bound(qx, qz, feats, bxmin, bxmax, bzmin, bzmax) > rho + CORNER_CLEAR_MARGIN:
                continue
            dist, bnx, bnz, bpx, bpz, btx, btz = _belt_closest(qx, qz, feats)
            depth = rho - dist
            if depth <= 0.0:
                continue
            bpx += ox  # the closest belt point, back in the body frame
            bpz += oz
            j = _edge_slot(eslot, b, n_edge, cid, used)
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
            fn, ft, xi, st, fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt = _contact_terms(
                depth, nx, nz, rx, rz, pvx, pvz, xb[ie], ctb[ie], pexp, mus, mud, k, bd, nexp, unit, dt,
                fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt,
            )  # fmt: skip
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
# measured ~240 ns a crawler per call when it was a call per crawler (a batch of 256 frozen crawlers: 62 -> 2.4 us a
# call, serial; a call of 0 substeps, parallel: 35 -> 20 us).
# ``parallel=True`` though nothing in it runs in parallel: numba's parallel pipeline builds the crawler step 2.5x
# faster than its plain one (measured, serial build on a step: 16 vs 40-80 us per 20 substeps). error_model "numpy":
# no zero-divisor checks (a zero divisor gives inf / NaN, which the finiteness check flags as NON_FINITE, instead of
# an exception out of the compiled loop).
@nb.njit(cache=True, fastmath=_FAST, parallel=True, error_model="numpy")
def _advance_range(b0, b1, n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr,
                   table, feats, cst, out, status, kin, cull):  # fmt: skip
    """``_advance_one`` for crawlers ``b0 .. b1 - 1``."""
    box = _belt_box(feats)  # the batch's one belt geometry (per-crawler CG offsets are applied to the query point)
    for b in range(b0, b1):
        _advance_one(b, n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table,
                     feats, cst, out, status, kin, cull, box)  # fmt: skip


# ``advance_parallel`` splits the batch into at most this many ranges of crawlers. Open: enough for 64 threads; 256
# crawlers then go 4 a call (~250 ns of call overhead per range; at the end of a call one thread may finish a range,
# ~30 us of work, while the other waits).
MAX_RANGES = 64


# An intrinsic (the compiled code's own atomic instruction), not numba's thread-pool functions: those are reached
# through pointers numba cannot cache (``numba.get_num_threads`` or ``get_thread_id`` in a kernel: "Cannot cache ...
# dynamic globals"; the first import would compile it for minutes).
@intrinsic
def _fetch_add(typingctx, counters, idx, inc):
    """``counters[idx] += inc`` as one atomic read-modify-write (no bounds check); returns the value before it."""
    if not (isinstance(counters, types.Array) and counters.dtype == types.int64 and counters.ndim == 1
            and counters.mutable and isinstance(idx, types.Integer) and isinstance(inc, types.Integer)):  # fmt: skip
        return None

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        i = context.cast(builder, args[1], signature.args[1], types.intp)
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], arr, [i])
        step = context.cast(builder, args[2], signature.args[2], types.int64)
        return builder.atomic_rmw("add", ptr, step, "monotonic")

    return types.int64(counters, idx, inc), codegen


@nb.njit(cache=True, inline="always")
def _claim(tickets, seg: int, lo: int, hi: int, from_back: bool) -> int:
    """The next range of segment ``seg`` (ranges ``lo .. hi - 1``) to advance, or -1 when all are taken: from its
    front (lo, lo + 1, ...: its own thread) or from its back (hi - 1, ...: a thread that has finished its own).
    ``tickets[seg]`` counts the front's claims in its low 32 bits and the back's in its high ones, so one atomic add
    both draws a ticket and tells how many were drawn before it from either end."""
    old = _fetch_add(tickets, seg, (1 << 32) if from_back else 1)
    front = old & 0xFFFFFFFF
    back = old >> 32
    if front + back >= hi - lo:
        return -1
    return hi - 1 - back if from_back else lo + front


@nb.njit(cache=True)
def check_belts(belt, cst, status) -> None:
    """Make every belt state safe for the kernels' orbit lookup (``BatchSimulator`` calls it before each kernel
    call): a non-finite phase, speed or command (written from outside: ``set_state`` does not check values; the lookup
    would index outside its table) flags the crawler NON_FINITE, which the kernels then leave frozen; a phase outside
    [0, 2 length) is wrapped into [0, length] (the lookup wraps once). What the kernels write is left as it is."""
    for b in range(belt.shape[0]):
        if status[b] != 0:
            continue
        phase = belt[b, 0]
        if not (math.isfinite(phase) and math.isfinite(belt[b, 1]) and math.isfinite(belt[b, 2])):
            status[b] = NON_FINITE
            continue
        length = cst[b, C_LEN]
        if not 0.0 <= phase < 2.0 * length:
            belt[b, 0] = phase - length * math.floor(phase / length)


@nb.njit(cache=True, inline="always")
def _scratch(contact, eslot):
    """The scratch arrays of ``_advance_one``: ``kin`` (N, 6) and ``cull`` (4, N), N shoes. Allocated by its callers,
    not per crawler (measured: a call of 0 substeps on 256 crawlers, serial, 128 -> 90 us); in ``advance_parallel``,
    one pair per thread's share of the prange (numba allocates it there)."""
    n_pts = contact.shape[1] - eslot.shape[1]
    return np.empty((n_pts, 6)), np.empty((4, n_pts))


@nb.njit(cache=True, parallel=True)
def advance_parallel(n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table,
                     feats, cst, out, status, n_threads):  # fmt: skip
    """Advance all crawlers ``n_sub`` substeps, crawlers spread over ``n_threads`` threads (``numba.get_num_threads()``)
    with work stealing: the batch's ranges of crawlers are split into one contiguous segment per thread; a thread
    advances its own segment from the front, then takes what is left of the others' from their backs.

    Why not numba's own split of the prange: it hands each thread a fixed share up front, so a call lasts as long as
    the slower core needs for its share, and on a shared host one core's speed can drop for seconds at a time while
    the other's does not (README, Benchmarks: measured there). Why segments and not one shared queue of ranges: a
    thread then advances the same crawlers call after call, whose rows stay in its core's cache (a shared queue
    measured slower on a quiet host).
    Which thread advances a crawler does not change its numbers (a crawler's step reads and writes only its own rows):
    serial == parallel byte for byte."""
    n = state.shape[0]
    n_ranges = min(n, MAX_RANGES)
    n_seg = max(1, min(n_threads, n_ranges))
    # Zeroed by a plain loop: under parallel=True, np.zeros would be a parallel loop of its own (a second start and
    # join of the threads a call, and a loop numba could one day fuse with the one below, zeroing a segment's count
    # after another thread had drawn from it).
    tickets = np.empty(n_seg, np.int64)
    for v in range(n_seg):
        tickets[v] = 0
    # One worker per thread (numba gives each thread a contiguous share of the prange: with n_seg <= threads, one
    # each; were a thread given two, its first worker would drain every segment before the second starts: still
    # every range once).
    for worker in nb.prange(n_seg):
        kin, cull = _scratch(contact, eslot)
        t = np.int64(worker)  # prange's index is unsigned
        for k in range(n_seg):  # its own segment first (k = 0), then the next ones' backs
            v = (t + k) % n_seg
            lo = v * n_ranges // n_seg
            hi = (v + 1) * n_ranges // n_seg
            r = _claim(tickets, v, lo, hi, k > 0)
            while r >= 0:
                _advance_range(r * n // n_ranges, (r + 1) * n // n_ranges, n_sub, state, belt, xis, contact, cnrm,
                               eslot, segs, nseg, cors, cells, ncell, x0, zr, table, feats, cst, out, status, kin,
                               cull)  # fmt: skip
                r = _claim(tickets, v, lo, hi, k > 0)


@nb.njit(cache=True)
def advance_serial(n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table,
                   feats, cst, out, status):  # fmt: skip
    """Advance all crawlers ``n_sub`` substeps on one thread (no thread start-up cost for small batches)."""
    kin, cull = _scratch(contact, eslot)
    _advance_range(np.int64(0), np.int64(state.shape[0]), n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg,
                   cors, cells, ncell, x0, zr, table, feats, cst, out, status, kin, cull)  # fmt: skip


@nb.njit(cache=True)
def advance_record(n_rec, every, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell, x0, zr, table,
                   feats, cst, out, status, rec, max_pitch):  # fmt: skip
    """Crawler 0: ``n_rec`` times advance ``every`` substeps and record (x, z, pitch, vx, vz, omega, belt speed)
    into ``rec[i]``; stops after a record with |pitch| > ``max_pitch`` or when the crawler diverges (its record
    is then not written). Returns the number of records written. (``simulate``'s loop, without Python per
    record.)"""
    kin, cull = _scratch(contact, eslot)
    for i in range(n_rec):
        _advance_range(np.int64(0), np.int64(1), every, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells,
                       ncell, x0, zr, table, feats, cst, out, status, kin, cull)  # fmt: skip
        if status[0] != 0:
            return i
        for q in range(6):
            rec[i, q] = state[0, q]
        rec[i, 6] = belt[0, 1]
        if abs(state[0, 2]) > max_pitch:
            return i + 1
    return n_rec


@nb.njit(cache=True)
def contact_depths(state, belt, eslot, segs, nseg, cors, cells, ncell, x0, table, feats, cst, depth):
    """(B, N + E) contact depths [m] of the current state, with the kernel's geometry: the shoes at their current
    belt phase, then the edge slots (a slot's corner, or a corner that touches now and would take that free slot,
    as the next substep assigns them); <= 0 is no contact. For diagnostics (``mechanical_energy``)."""
    m_tab = table.shape[0] - 1
    tf = table.reshape(table.size)
    n_edge = eslot.shape[1]
    n_pts = depth.shape[1] - n_edge
    for b in range(state.shape[0]):
        cb = cst[b]
        length = cb[C_LEN]
        scale = m_tab / length
        spacing = length / n_pts
        rmax = cb[C_RMAX]
        if not 0.0 <= belt[b, 0] < 2.0 * length:  # a non-finite phase (``check_belts``): depths left at 0
            continue
        x, z, th = state[b, 0], state[b, 1], state[b, 2]
        c, s = math.cos(th), math.sin(th)
        sg = segs[b]
        cr = cors[b]
        lo, hi = segment_window(cells[b], ncell[b], x0[b], nseg[b], sg, x - rmax - DEPTH_WINDOW,
                                x + rmax + DEPTH_WINDOW)  # fmt: skip
        ztop = window_top(sg, lo, hi)
        for i in range(n_pts):
            j, f, g = _orbit_row(belt[b, 0] + i * spacing, length, scale, m_tab)
            lx, lz = _orbit_point(tf, j, f, g, cb[C_OX], cb[C_OZ])
            depth[b, i] = point_query(x + c * lx - s * lz, z + s * lx + c * lz, sg, cr, lo, hi, ztop)[0]
        for q in range(n_edge):
            depth[b, n_pts + q] = 0.0
        used = 0
        for sidx in range(lo, hi):
            cid = int(sg[sidx, S_CB])
            if cid < 0:
                continue
            ccx, ccz = cr[cid, K_CX] - x, cr[cid, K_CZ] - z
            if ccx * ccx + ccz * ccz >= (rmax + cr[cid, K_R]) ** 2:
                continue
            qx = c * ccx + s * ccz - cb[C_OX]
            qz = -s * ccx + c * ccz - cb[C_OZ]
            d = cr[cid, K_R] - _belt_closest(qx, qz, feats)[0]
            if d <= 0.0:
                continue
            j = _edge_slot(eslot, b, n_edge, cid, used)
            if j >= 0:
                used |= 1 << j
                depth[b, n_pts + j] = d


@nb.njit(cache=True)
def static_rest(pts, cst, ids, pose):
    """Rest pose on flat ground, belt stopped, of crawlers ``ids``: the (CG height, pitch) at which the normal
    springs of the reference points (body-frame positions ``pts`` (N, 2) of the nominal belt geometry, shifted by
    each crawler's body offset) carry the weight with no torque about the CG, ``sum f_i = m g`` and
    ``sum f_i r_x,i = 0``, with ``f_i = k (d_i / unit)^n`` (dampers and tangential springs are unloaded at rest).
    Newton's method from ``pose[j]`` (the nominal rest pose); writes the result into ``pose`` (len(ids), 2)."""
    n_pts = pts.shape[0]
    for j in range(ids.shape[0]):
        cb = cst[ids[j]]
        mg = cb[C_MASS] * math.sqrt(cb[C_GX] ** 2 + cb[C_GZ] ** 2)
        k, nexp, unit, ox, oz = cb[C_K], cb[C_N], cb[C_UNIT], cb[C_OX], cb[C_OZ]
        z, th = pose[j, 0], pose[j, 1]
        for _ in range(200):
            c, s = math.cos(th), math.sin(th)
            f1 = -mg
            f2 = j11 = j12 = j22 = 0.0
            for i in range(n_pts):
                lx, lz = pts[i, 0] + ox, pts[i, 1] + oz
                rx, rz = c * lx - s * lz, s * lx + c * lz
                d = -(z + rz)
                if d <= 0.0:
                    continue
                f = k * (d / unit) ** nexp
                fp = nexp * k * (d / unit) ** (nexp - 1.0) / unit  # df/dd; dd/dz = -1, dd/dth = -rx
                f1 += f
                f2 += f * rx
                j11 -= fp
                j12 -= fp * rx
                j22 -= fp * rx * rx + f * rz
            if j11 == 0.0:  # airborne: lower until the belt touches
                z -= 0.005
                continue
            det = j11 * j22 - j12 * j12
            dz = -(j22 * f1 - j12 * f2) / det
            dth = -(j11 * f2 - j12 * f1) / det
            dz = min(max(dz, -0.01), 0.01)  # a bounded step keeps the active set from jumping
            dth = min(max(dth, -0.05), 0.05)
            z += dz
            th += dth
            if abs(dz) < 1e-14 and abs(dth) < 1e-13:
                break
        pose[j, 0] = z
        pose[j, 1] = th


def pack_constants(params, orbit_length: float, orbit_radius: float, incline: float = 0.0) -> np.ndarray:
    """The constants row of ``params`` (N_CONST,); ``incline`` tilts gravity (rad, positive = ground rising
    forward). The simulator tiles it to (B, N_CONST) and overrides columns per crawler."""
    g = params.geometry
    cst = np.zeros(N_CONST)
    cst[C_MASS] = g.mass
    cst[C_INERTIA] = g.pitch_inertia
    cst[C_GX] = -params.gravity * math.sin(incline)
    cst[C_GZ] = -params.gravity * math.cos(incline)
    cst[C_K] = params.contact.k
    cst[C_B] = params.contact.b
    cst[C_N] = params.contact.n
    cst[C_PG] = params.contact.p_ground
    cst[C_PW] = params.contact.p_wall
    cst[C_RHO] = params.contact.corner_radius
    cst[C_LEN] = orbit_length
    cst[C_UMAX] = params.motor.max_speed
    cst[C_AMAX] = params.motor.max_accel
    cst[C_DT] = params.dt
    cst[C_UNIT] = params.contact.length_unit
    cst[C_RMAX] = orbit_radius
    return cst
