"""The layout of the arrays the compiled kernel shares with the simulator: which column holds what.

* ``cst`` (B, N_CONST): one row of constants per crawler (``C_*`` columns, filled by ``pack_constants``);
* ``out`` (B, N + E, N_OUT): per-contact outputs of a call's last substep (``O_*`` channels);
* ``status`` (B,): health codes (``OK``, ``NON_FINITE``, ``IMPLAUSIBLE``, ``EDGE_OVERFLOW``; see ``kernel``);
* ``contact`` (B, N + E): contact states (``FREE``, ``STICK``, ``SLIP``).

Plain integers: the compiled functions read them as constants.
"""

from __future__ import annotations

import math

import numpy as np

from .parameters import CrawlerParams

# Columns of the per-crawler constants ``cst``. C_OX, C_OZ: the body offset, the shift of the belt geometry
# relative to the nominal CG frame (0 for the nominal crawler). C_ZREF: the CG height the crawler was placed at [m]
# (the highest point a fall can start from, besides the terrain).
C_MASS, C_INERTIA, C_GX, C_GZ, C_K, C_B, C_N, C_PG, C_PW, C_RHO = range(10)
C_LEN, C_UMAX, C_AMAX, C_DT, C_UNIT, C_RMAX, C_OX, C_OZ, C_ZREF = range(10, 19)
N_CONST = 19

# Codes of ``status``: healthy, non-finite state, physically impossible state, more touching corners than edge
# slots.
OK, NON_FINITE, IMPLAUSIBLE, EDGE_OVERFLOW = 0, 1, 2, 3

# Channels of the per-contact output ``out`` (written on the last substep of a call).
O_FN, O_FT, O_NX, O_NZ, O_DEPTH, O_XI, O_X, O_Z = range(8)
N_OUT = 8

# Contact states of ``contact``.
FREE, STICK, SLIP = 0, 1, 2


def pack_constants(params: CrawlerParams, orbit_length: float, orbit_radius: float, incline: float = 0.0) -> np.ndarray:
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
