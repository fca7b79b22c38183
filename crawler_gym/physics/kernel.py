"""The compiled kernel's entry points, and the one import for the kernel's names.

Entry points: ``advance_serial`` (a batch on one thread), ``advance_parallel`` (on numba's threads, ``parallel``),
``advance_record`` (one crawler, recording its pose: ``simulate``), ``check_belts`` (belt states written from
outside made safe before a call), ``contact_depths`` (diagnostics) and ``static_rest`` (rest pose on flat ground).
All take the batch-first arrays of ``BatchSimulator.kernel_arrays``.

The kernel's parts: the array layout (``layout``: ``cst`` columns, ``out`` channels, status codes, contact states),
the contact law (``contact_laws``), the belt's geometry and distance (``belt``), the crawler substep that uses them
(``substep``: the algorithm, culling, divergence checks) and its threaded driver (``parallel``). The layout, the
energy cap and the entry points are re-exported here (``kernel.C_MASS``, ``kernel.O_FN``, ``kernel.energy_cap``).
"""

# Formatting: the compiled kernels' long signatures and call sites (~20 arrays each; the contact laws' 16 values in
# and out) stay compact between ``# fmt: off`` / ``# fmt: on`` (signatures: ``# fmt: skip``): one argument a line,
# as ``ruff format`` writes them, would repeat the same 20 lines at every call site. Layout only: the arguments, their
# order and the compiled code are unchanged.

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .belt import belt_closest, orbit_point, orbit_row

# Compact as well (the names re-exported below; one a line they repeat substep's import list).
# isort: off
# fmt: off
from .layout import (
    C_AMAX, C_B, C_DT, C_GX, C_GZ, C_INERTIA, C_K, C_LEN, C_MASS, C_N, C_OX, C_OZ, C_PG, C_PW, C_RHO, C_RMAX, C_UMAX,
    C_UNIT, C_ZREF, EDGE_OVERFLOW, FREE, IMPLAUSIBLE, N_CONST, N_OUT, NON_FINITE, O_DEPTH, O_FN, O_FT, O_NX, O_NZ,
    O_X, O_XI, O_Z, OK, SLIP, STICK, pack_constants,
)
# fmt: on
# isort: on

from .parallel import advance_parallel
from .substep import advance_range, edge_slot, energy_cap, scratch_arrays
from .terrain_batch import K_CX, K_CZ, K_R, S_CB
from .terrain_query import DEPTH_WINDOW, point_query, segment_window, window_top

__all__ = [
    "C_AMAX",
    "C_B",
    "C_DT",
    "C_GX",
    "C_GZ",
    "C_INERTIA",
    "C_K",
    "C_LEN",
    "C_MASS",
    "C_N",
    "C_OX",
    "C_OZ",
    "C_PG",
    "C_PW",
    "C_RHO",
    "C_RMAX",
    "C_UMAX",
    "C_UNIT",
    "C_ZREF",
    "EDGE_OVERFLOW",
    "FREE",
    "IMPLAUSIBLE",
    "NON_FINITE",
    "N_CONST",
    "N_OUT",
    "OK",
    "O_DEPTH",
    "O_FN",
    "O_FT",
    "O_NX",
    "O_NZ",
    "O_X",
    "O_XI",
    "O_Z",
    "SLIP",
    "STICK",
    "advance_parallel",
    "advance_record",
    "advance_serial",
    "check_belts",
    "contact_depths",
    "energy_cap",
    "pack_constants",
    "static_rest",
]


@nb.njit(cache=True)
def check_belts(belt: np.ndarray, cst: np.ndarray, status: np.ndarray) -> None:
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


@nb.njit(cache=True)
def advance_serial(
    n_sub: int, state: np.ndarray, belt: np.ndarray, xis: np.ndarray, contact: np.ndarray, cnrm: np.ndarray,
    eslot: np.ndarray, segs: np.ndarray, nseg: np.ndarray, cors: np.ndarray, cells: np.ndarray, ncell: np.ndarray,
    x0: np.ndarray, zr: np.ndarray, table: np.ndarray, feats: np.ndarray, cst: np.ndarray, out: np.ndarray,
    status: np.ndarray,
) -> None:  # fmt: skip
    """Advance all crawlers ``n_sub`` substeps on one thread (no thread start-up cost for small batches)."""
    kin, cull = scratch_arrays(contact, eslot)
    # fmt: off
    advance_range(
        np.int64(0), np.int64(state.shape[0]), n_sub, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells,
        ncell, x0, zr, table, feats, cst, out, status, kin, cull,
    )
    # fmt: on


@nb.njit(cache=True)
def advance_record(
    n_rec: int, every: int, state: np.ndarray, belt: np.ndarray, xis: np.ndarray, contact: np.ndarray,
    cnrm: np.ndarray, eslot: np.ndarray, segs: np.ndarray, nseg: np.ndarray, cors: np.ndarray, cells: np.ndarray,
    ncell: np.ndarray, x0: np.ndarray, zr: np.ndarray, table: np.ndarray, feats: np.ndarray, cst: np.ndarray,
    out: np.ndarray, status: np.ndarray, rec: np.ndarray, max_pitch: float,
) -> int:  # fmt: skip
    """Crawler 0: ``n_rec`` times advance ``every`` substeps and record (x, z, pitch, vx, vz, omega, belt speed)
    into ``rec[i]``; stops after a record with |pitch| > ``max_pitch`` or when the crawler diverges (its record
    is then not written). Returns the number of records written. (``simulate``'s loop, without Python per
    record.)"""
    kin, cull = scratch_arrays(contact, eslot)
    for i in range(n_rec):
        # fmt: off
        advance_range(
            np.int64(0), np.int64(1), every, state, belt, xis, contact, cnrm, eslot, segs, nseg, cors, cells, ncell,
            x0, zr, table, feats, cst, out, status, kin, cull,
        )
        # fmt: on
        if status[0] != 0:
            return i
        for q in range(6):
            rec[i, q] = state[0, q]
        rec[i, 6] = belt[0, 1]
        if abs(state[0, 2]) > max_pitch:
            return i + 1
    return n_rec


@nb.njit(cache=True)
def contact_depths(
    state: np.ndarray, belt: np.ndarray, eslot: np.ndarray, segs: np.ndarray, nseg: np.ndarray, cors: np.ndarray,
    cells: np.ndarray, ncell: np.ndarray, x0: np.ndarray, table: np.ndarray, feats: np.ndarray, cst: np.ndarray,
    depth: np.ndarray,
) -> None:  # fmt: skip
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
        lo, hi = segment_window(
            cells[b], ncell[b], x0[b], nseg[b], sg, x - rmax - DEPTH_WINDOW, x + rmax + DEPTH_WINDOW
        )
        ztop = window_top(sg, lo, hi)
        for i in range(n_pts):
            j, f, g = orbit_row(belt[b, 0] + i * spacing, length, scale, m_tab)
            lx, lz = orbit_point(tf, j, f, g, cb[C_OX], cb[C_OZ])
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
            d = cr[cid, K_R] - belt_closest(qx, qz, feats)[0]
            if d <= 0.0:
                continue
            j = edge_slot(eslot, b, n_edge, cid, used)
            if j >= 0:
                used |= 1 << j
                depth[b, n_pts + j] = d


@nb.njit(cache=True)
def static_rest(pts: np.ndarray, cst: np.ndarray, ids: np.ndarray, pose: np.ndarray) -> None:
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
        for _ in range(200):  # bounded steps: 200 reach any rest pose within 2 m and 10 rad of the start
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
            if j11 == 0.0:  # airborne: lower until the belt touches (in steps below the bounded Newton step)
                z -= 0.005
                continue
            det = j11 * j22 - j12 * j12
            dz = -(j22 * f1 - j12 * f2) / det
            dth = -(j11 * f2 - j12 * f1) / det
            dz = min(max(dz, -0.01), 0.01)  # a bounded step keeps the active set from jumping
            dth = min(max(dth, -0.05), 0.05)
            z += dz
            th += dth
            if abs(dz) < 1e-14 and abs(dth) < 1e-13:  # converged to the rounding of the pose
                break
        pose[j, 0] = z
        pose[j, 1] = th
