"""The contact law of one belt contact (paper Eqs. 5-7): its forces and the terms the implicit integrator needs.

Per contact: normal force ``f_n = max(0, k d^n + b d^p d_dot)`` (Eq. 5; clamped: the over-damped contact would
pull); tangential stick force ``-(k |xi|^n sgn xi + b |xi|^p xi_dot)`` on the displacement ``xi`` since contact
began (Eq. 6); above ``mu_s f_n`` the contact slips at ``mu_d f_n`` (Eq. 7) and ``xi`` is reset so the spring alone
equals ``mu_d f_n`` (a reversal then leaves slip at once). Lengths enter the law in ``length_unit``.

Each contact adds its force and torque about the CG and, for the linearly implicit Euler step of ``substep``, its
damping and stiffness along its directions (the implicit matrix) and a predictor (the springs at the end of the
step see the current closing speed). The functions are inlined into the compiled substep and run with its compile
options; called from Python they compile on their own (without its fast-math flags).
"""

# Formatting: the compiled kernels' long signatures and call sites (~20 arrays each; the contact laws' 16 values in
# and out) stay compact between ``# fmt: off`` / ``# fmt: on`` (signatures: ``# fmt: skip``): one argument a line,
# as ``ruff format`` writes them, would repeat the same 20 lines at every call site. Layout only: the arguments, their
# order and the compiled code are unchanged.

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .layout import SLIP, STICK

# Accumulator slots of ``contact_force`` (force, torque, damping+stiffness matrix, predictor).
A_FX, A_FZ, A_TQ, A_M00, A_M01, A_M02, A_M11, A_M12, A_M22, A_PX, A_PZ, A_PT = range(12)
N_ACC = 12

#: What ``contact_terms`` returns: fn, ft, the new xi, the new contact state, then the 12 accumulators.
ContactTerms = tuple[
    float, float, float, int, float, float, float, float, float, float, float, float, float, float, float, float
]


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
def _add_outer(coef, ux, uz, ug, m00, m01, m02, m11, m12, m22):
    """The implicit matrix's six distinct entries (symmetric 3x3) plus ``coef u u^T`` for a contact direction
    ``u = (ux, uz, ug)`` (force x, force z, torque arm). Each entry is ``m + coef * a * b`` evaluated left to
    right (as accumulating statements would be) and inlined: bitwise the same as the statements written out."""
    return (
        m00 + coef * ux * ux,
        m01 + coef * ux * uz,
        m02 + coef * ux * ug,
        m11 + coef * uz * uz,
        m12 + coef * uz * ug,
        m22 + coef * ug * ug,
    )


@nb.njit(cache=True, inline="always")
def normal_law(
    depth: float, vn: float, pexp: float, k: float, bd: float, nexp: float, inv_u: float
) -> tuple[float, float, float]:
    """Eq. 5 of one contact at ``depth`` with closing speed ``-vn``: the normal force ``fn`` (not yet clamped),
    its damping ``cn`` [N s/m] and stiffness ``kn`` [N/m]. One home for the formulas of both accumulation forms
    (``contact_terms``, ``level_contact_terms``); inlined, so the same operations in the same order."""
    du = depth * inv_u
    rd = math.sqrt(du)
    sq = _pow_r(du, rd, nexp - 1.0) if nexp != 1.5 else rd
    cn = bd * _pow_r(du, rd, pexp) * inv_u
    fel = k * du * sq
    fn = fel - cn * vn
    kn = nexp * k * sq * inv_u
    return fn, cn, kn


@nb.njit(cache=True, inline="always")
def tangential_law(
    xi: float, vt: float, fc: float, pexp: float, mus: float, mud: float, k: float, bd: float, nexp: float,
    unit: float, inv_u: float, dt: float,
) -> tuple[float, float, int, float, bool, float]:  # fmt: skip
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
        # |v_t| floored at 0.1 mm/s: a finite damper where the sliding reverses.
        cs = mud * fc / max(abs(vt), 1e-4) if opposing else 0.0
        return ft, xi_new, SLIP, cs, opposing, 0.0
    kt = nexp * k * _pow_r(xu, rxu, nexp - 1.0) * inv_u if axi > 0.0 else 0.0
    return ft, xi, STICK, ct + dt * kt, True, -dt * kt * vt


@nb.njit(cache=True, inline="always")
def contact_terms(
    depth: float, nx: float, nz: float, rx: float, rz: float, pvx: float, pvz: float, xi: float, state: int,
    pexp: float, mus: float, mud: float, k: float, bd: float, nexp: float, unit: float, dt: float, fx: float,
    fz: float, tq: float, m00: float, m01: float, m02: float, m11: float, m12: float, m22: float, prx: float,
    prz: float, prt: float,
) -> ContactTerms:  # fmt: skip
    """Forces of one contact (Eqs. 5-7) on the crawler, added with their implicit terms to the accumulators.

    (nx, nz): terrain outward normal; (rx, rz): contact point relative to the CG; (pvx, pvz): velocity of the belt
    material there; xi: tangential displacement so far (state FREE starts it at 0). Accumulators: force (fx, fz),
    torque tq, the implicit matrix m.. (``coef g g^T`` per direction ``g = (ux, uz, g2)``) and the predictor pr..;
    scalars (registers, not memory), each updated in a fixed order. Returns fn, ft, new xi, new state,
    then the 12 accumulators."""
    inv_u = 1.0 / unit
    vn = pvx * nx + pvz * nz  # closing speed is -vn
    fn, cn, kn = normal_law(depth, vn, pexp, k, bd, nexp, inv_u)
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

    ft, xi_new, new_state, coef, implicit, pr = tangential_law(xi, vt, fn, pexp, mus, mud, k, bd, nexp, unit, inv_u, dt)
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
def level_contact_terms(
    depth: float, rx: float, rz: float, pvx: float, pvz: float, xi: float, state: int, pexp: float, mus: float,
    mud: float, k: float, bd: float, nexp: float, unit: float, dt: float, fx: float, fz: float, tq: float, m00: float,
    m01: float, m02: float, m11: float, m12: float, m22: float, prx: float, prz: float, prt: float,
) -> ContactTerms:  # fmt: skip
    """``contact_terms`` for the terrain normal ``(nx, nz) = (+-0, 1)`` (a level face: most shoe contacts): the
    same law (``normal_law``, ``tangential_law``) with the accumulations' products by 0 and 1 left out. What is
    left out adds a zero or multiplies by one (exact for finite values): the results are the same values, up to the
    sign of a zero (tests/test_kernel_level_law.py compares both on random contacts). A non-finite input ends the
    crawler NON_FINITE either way, with the same frozen state (its contact outputs may differ)."""
    inv_u = 1.0 / unit
    vn = pvz  # pvx * nx + pvz * nz
    fn, cn, kn = normal_law(depth, vn, pexp, k, bd, nexp, inv_u)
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

    ft, xi_new, new_state, coef, implicit, pr = tangential_law(xi, vt, fn, pexp, mus, mud, k, bd, nexp, unit, inv_u, dt)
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
def contact_force(
    depth: float, nx: float, nz: float, rx: float, rz: float, pvx: float, pvz: float, xi: float, state: int,
    pexp: float, mus: float, mud: float, k: float, bd: float, nexp: float, unit: float, dt: float, acc: np.ndarray,
) -> tuple[float, float, float, int]:  # fmt: skip
    """``contact_terms`` with the accumulators in the array ``acc`` (slots A_*). Returns fn, ft, new xi, new
    state."""
    # fmt: off
    (
        fn, ft, xi, st, acc[A_FX], acc[A_FZ], acc[A_TQ], acc[A_M00], acc[A_M01], acc[A_M02], acc[A_M11], acc[A_M12],
        acc[A_M22], acc[A_PX], acc[A_PZ], acc[A_PT],
    ) = contact_terms(
        depth, nx, nz, rx, rz, pvx, pvz, xi, state, pexp, mus, mud, k, bd, nexp, unit, dt, acc[A_FX], acc[A_FZ],
        acc[A_TQ], acc[A_M00], acc[A_M01], acc[A_M02], acc[A_M11], acc[A_M12], acc[A_M22], acc[A_PX], acc[A_PZ],
        acc[A_PT],
    )
    # fmt: on
    return fn, ft, xi, st
