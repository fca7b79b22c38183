"""Batch simulator: owns the batch-first state arrays and calls the compiled kernel.

``BatchSimulator(B)`` holds ``B`` crawlers, each with its own terrain (``set_terrain``; by default the step task's
terrain: tile ground and a concrete step of its own position and height, see ``place``). The
Gymnasium env is a ``BatchSimulator(1)``; the vector env is a ``BatchSimulator(num_envs)``. ``settled_pose`` (the
nominal rest pose, found by a ``BatchSimulator`` run) lives here too: the simulator places crawlers with it.

What a flagged ``status`` raises: ``errors`` (re-exported here); the climb criterion: ``climb``. The rest is one
class whose set-up, terrain, stepping and read-out methods all work on the same arrays, hence one module longer than
the others.
"""

# Formatting: the compiled kernels' long signatures and call sites (~20 arrays each; the contact laws' 16 values in
# and out) stay compact between ``# fmt: off`` / ``# fmt: on`` (signatures: ``# fmt: skip``): one argument a line,
# as ``ruff format`` writes them, would repeat the same 20 lines at every call site. Layout only: the arguments, their
# order and the compiled code are unchanged.

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import replace

import numba as nb
import numpy as np

from . import kernel
from . import terrain as terrain_mod
from .climb import climb_criterion
from .errors import STATUS_EDGE_OVERFLOW as STATUS_EDGE_OVERFLOW
from .errors import STATUS_IMPLAUSIBLE as STATUS_IMPLAUSIBLE
from .errors import STATUS_NON_FINITE as STATUS_NON_FINITE
from .errors import STATUS_OK as STATUS_OK
from .errors import DivergenceError as DivergenceError
from .errors import EdgeSlotsExceededError as EdgeSlotsExceededError
from .errors import ImplausibleStateError as ImplausibleStateError
from .errors import NonFiniteStateError as NonFiniteStateError
from .errors import StabilityWarning, raise_diverged
from .geometry import Orbit, build_orbit
from .parameters import (
    CONTACT_RANGES,
    DEFAULT_PARAMS,
    GEOMETRY_RANGES,
    INERTIA_RANGE,
    MOTOR_RANGES,
    STABILITY_LIMIT,
    CrawlerParams,
    Friction,
    check_range,
    check_spec,
    stability_number,
)
from .terrain import Terrain, TerrainBatch

#: Batches at least this large run on all cores; smaller ones on one (thread start-up costs more than it saves).
PARALLEL_MIN_BATCH = 8
#: Open: edge-contact slots per crawler, for convex terrain corners touching one belt at once (a step: 1; stairs
#: with 0.25 m treads under the 0.66 m crawler: at most 3). More are flagged (status 3), never dropped.
EDGE_SLOTS = 4
#: The step task's terrain (``place``) keeps ``CrawlerStep-v0``'s calibrated v0 contact rules
#: (``Terrain.smooth_corners`` False: bitwise its recorded trajectories) until a versioned env change (-v1) turns
#: the smooth-corner rules on; the constant-speed threshold is 162.65 mm with either (tests/test_terrain_kernel.py).
SMOOTH_STEP_CORNERS = False
#: The ``cst`` columns that shape the rest pose (``BatchSimulator.rest_pose``): mass, k and the CG offset.
_REST_COLUMNS = np.array([kernel.C_MASS, kernel.C_K, kernel.C_OX, kernel.C_OZ])
#: Belt contact states (``BatchSimulator.contact``).
FREE, STICK, SLIP = kernel.FREE, kernel.STICK, kernel.SLIP
#: Per-crawler physics values of ``BatchSimulator.set_crawler`` -> their column of the constants ``cst``
#: (cg_forward / cg_up become the body offset columns).
CRAWLER_VALUES = {
    "mass": kernel.C_MASS,
    "inertia": kernel.C_INERTIA,
    "cg_forward": kernel.C_OX,
    "cg_up": kernel.C_OZ,
    "k": kernel.C_K,
    "b": kernel.C_B,
    "max_speed": kernel.C_UMAX,
    "max_accel": kernel.C_AMAX,
}


@nb.njit(cache=True)
def _differ(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> bool:
    """Whether float arrays ``a`` and ``b`` (or ``c`` and ``d``) of one shape differ anywhere, as their bytes would
    (the per-step stale test of ``advance``: one compiled pass instead of four byte copies): 0.0 and -0.0 differ,
    NaN equals NaN (any payload)."""
    return _differ_pair(a, b) or _differ_pair(c, d)


@nb.njit(cache=True)
def _differ_pair(a: np.ndarray, b: np.ndarray) -> bool:
    fa, fb = a.ravel(), b.ravel()  # views (no copies) of the C-contiguous arrays of ``__init__``
    for i in range(fa.size):
        x, y = fa[i], fb[i]
        if x != y:
            if x == x or y == y:  # not both NaN
                return True
        elif math.copysign(1.0, x) != math.copysign(1.0, y):
            return True
    return False


def _index(ids: np.ndarray) -> int | np.ndarray:
    """``ids``, or its one entry as a plain int (the usual reset is of one crawler): a write through a plain index
    is much cheaper than one through an index array."""
    return int(ids[0]) if len(ids) == 1 else ids


def _as_batch(value, batch: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(batch, float(arr))
    if arr.shape != (batch,):
        raise ValueError(f"{name} must be a scalar or have shape ({batch},), got shape {arr.shape}")
    return arr


class BatchSimulator:
    """``batch_size`` crawlers on flat ground, each before its own step.

    Args:
        batch_size: number of crawlers.
        params: physics parameters (default: the paper's crawler, ``DEFAULT_PARAMS``).
        incline: gravity tilted by this angle [rad] (positive: as if the ground rose in +x). Real slopes are terrain
            (``terrain.slope``); this stays for comparison.
        edge_slots: contact slots per crawler for convex terrain corners touching its belt at once (``EDGE_SLOTS``).
        smooth_step_corners: the contact rules of the step task's terrain (``Terrain.smooth_corners``); None:
            ``SMOOTH_STEP_CORNERS`` (off: ``CrawlerStep-v0``'s v0 rules, bitwise).

    Terrain: each crawler has its own. ``place(step_x, step_height, ...)`` gives the step task's terrain (tile ground,
    a concrete step whose face is at ``step_x``, flat ground for height 0; frictions from ``set_friction``) and keeps
    ``scen`` = (step x, step height) for the env code; ``set_terrain(terrains, idx)`` gives any ``Terrain``.
    """

    def __init__(
        self,
        batch_size: int = 1,
        params: CrawlerParams | None = None,
        incline: float = 0.0,
        edge_slots: int = EDGE_SLOTS,
        smooth_step_corners: bool | None = None,
    ) -> None:
        if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}")
        self.params = params or DEFAULT_PARAMS
        if not isinstance(self.params, CrawlerParams):
            raise ValueError(f"params must be a CrawlerParams, got {type(self.params).__name__}")
        incline = check_range("incline", incline, -math.pi / 2, math.pi / 2, low_open=True, high_open=True)
        self.batch_size = int(batch_size)
        self.orbit: Orbit = build_orbit(self.params.geometry)
        self.n_shoes = self.params.geometry.n_shoes
        self._radius = float(np.hypot(*self.orbit.table[:, :2].T).max())
        row = kernel.pack_constants(self.params, self.orbit.length, self._radius, incline)
        # Per-crawler constants (B, N_CONST): every row the nominal crawler until ``set_crawler`` overrides it.
        self.cst = np.ascontiguousarray(np.tile(row, (self.batch_size, 1)))
        self._nominal = row.copy()
        # (params, settled_pose(params)) of ``_nominal_rest``: looked up again if ``params`` is another object.
        self._rest_cache: tuple[CrawlerParams, tuple[float, float]] | None = None
        g = self.params.geometry
        self._cg_nominal = np.array([g.cg_forward, g.cg_up])
        self._cg = np.tile(self._cg_nominal, (self.batch_size, 1))  # per-crawler CG in the belt geometry's frame
        # Track shoes at belt phase 0 in the nominal body frame (the static rest solve of ``place``).
        self._pts0 = np.ascontiguousarray(
            self.orbit.sample(self.orbit.length / self.n_shoes * np.arange(self.n_shoes))[0]
        )
        self._check_stability(np.arange(self.batch_size))
        self.table = np.ascontiguousarray(self.orbit.table)
        self.feats = np.ascontiguousarray(self.orbit.features)
        if isinstance(edge_slots, bool) or not isinstance(edge_slots, (int, np.integer)) or not 1 <= edge_slots <= 62:
            raise ValueError(f"edge_slots must be an int in [1, 62], got {edge_slots!r}")
        b, n, e = self.batch_size, self.n_shoes, int(edge_slots)
        self.smooth_step_corners = bool(SMOOTH_STEP_CORNERS if smooth_step_corners is None else smooth_step_corners)
        self.edge_slots = e
        self.state = np.zeros((b, 6))  # x, z, pitch, vx, vz, omega (CG, world frame)
        self.belt = np.zeros((b, 3))  # phase [m], speed [m/s], command [m/s]
        # Contact slots: the N track shoes (one reference point each), then ``edge_slots`` convex terrain corners
        # against the belt surface.
        self.xi = np.zeros((b, n + e))  # tangential displacement of each contact [m]
        self.contact = np.zeros((b, n + e), dtype=np.int8)
        self.contact_normal = np.zeros((b, n + e, 2))  # terrain normal of each point contact at its last substep
        self.edge_corner = np.full((b, e), -1, dtype=np.int64)  # the corner each edge slot holds (-1: free)
        self.scen = np.zeros((b, 2))  # step face x [m], step height [m] (see ``place`` and ``set_terrain``)
        self.fric = np.zeros((b, 3, 2))  # (ground, step top, step face) x (mu_s, mu_d) of the step terrain
        self.out = np.zeros((b, n + e, kernel.N_OUT))
        self.status = np.zeros(b, dtype=np.int8)
        self.time = np.zeros(b)
        self.terrains: list[Terrain | None] = [None] * b  # None: the step terrain of ``scen`` and ``fric``
        # (scen, fric) each step terrain was packed from: written directly (e.g. a restored env state), they are
        # packed again before the next substep.
        self._key_scen = np.zeros((b, 2))
        self._key_fric = np.zeros((b, 3, 2))
        c = self.params.contact
        self.tb: TerrainBatch = terrain_mod.pack_steps(
            self.scen[:, 0],
            self.scen[:, 1],
            self.fric[:, 0],
            self.fric[:, 1],
            c,
            c.corner_radius,
            self.smooth_step_corners,
        )
        self.set_friction(self.params.ground_friction, self.params.step_friction)

    # ------------------------------------------------------------------------------------------------- set-up
    @property
    def dt(self) -> float:
        return self.params.dt

    @property
    def n_points(self) -> int:
        """Alias of ``n_shoes`` (the former name, still read by ``envs/rendering.py``)."""
        return self.n_shoes

    def _ids(self, idx) -> np.ndarray:
        if idx is None:
            return np.arange(self.batch_size)
        arr = np.asarray(idx)
        if isinstance(idx, slice) or arr.dtype == bool:  # a slice or a boolean mask over the batch
            ids = np.arange(self.batch_size)[idx]
        else:
            ids = arr.astype(int).reshape(-1)
        if ((ids < 0) | (ids >= self.batch_size)).any():  # the method: cheaper than np.any on a small array
            raise ValueError(f"idx must index crawlers 0..{self.batch_size - 1}, got {ids.tolist()}")
        return ids

    def set_crawler(
        self, idx: np.ndarray | Sequence[int] | slice | None = None, **overrides: float | np.ndarray
    ) -> None:
        """Per-crawler physics values for crawlers ``idx`` (default all); they persist until set again.

        Keywords (scalars or arrays of len(idx)), validated with the ranges of the ``CrawlerParams`` fields:
        ``mass`` [kg], ``inertia`` (pitch, about the CG) [kg m^2], ``cg_forward``, ``cg_up`` [m] (the CG in the belt
        geometry's frame, as in ``CrawlerGeometry``), ``k``, ``b`` (contact law, Table 2 units), ``max_speed``
        [m/s], ``max_accel`` [m/s^2]. The values are independent: a new ``mass`` keeps the inertia. A CG moved by
        ``(dx, dz)`` shifts the belt by ``body_offset = -(dx, dz)`` in the body frame (the body frame stays at the
        CG). Takes effect from the next ``advance``; call ``place`` to rest the crawler in its new pose."""
        ids = self._ids(idx)
        unknown = sorted(set(overrides) - set(CRAWLER_VALUES))
        if unknown:
            raise ValueError(f"set_crawler: unknown value {unknown[0]!r}; allowed: {', '.join(CRAWLER_VALUES)}")
        g = self.params.geometry
        specs = {
            "mass": GEOMETRY_RANGES["mass"],
            "inertia": INERTIA_RANGE,
            "cg_forward": (0.0, g.wheelbase),
            "cg_up": GEOMETRY_RANGES["cg_up"],
            "k": CONTACT_RANGES["k"],
            "b": CONTACT_RANGES["b"],
            "max_speed": MOTOR_RANGES["max_speed"],
            "max_accel": MOTOR_RANGES["max_accel"],
        }
        vals = {}
        for name, value in overrides.items():
            arr = _as_batch(value, len(ids), name)
            for v in arr:
                check_spec(name, v, specs[name])
            vals[name] = arr
        for name, arr in vals.items():
            if name in ("cg_forward", "cg_up"):
                j = 0 if name == "cg_forward" else 1
                self._cg[ids, j] = arr
                # Nominal CG -> offset exactly 0.0 (bitwise the nominal crawler).
                self.cst[ids, CRAWLER_VALUES[name]] = self._cg_nominal[j] - arr
            else:
                self.cst[ids, CRAWLER_VALUES[name]] = arr
        off = self.cst[ids][:, [kernel.C_OX, kernel.C_OZ]]
        self.cst[ids, kernel.C_RMAX] = self._radius + np.hypot(off[:, 0], off[:, 1])  # orbit radius about the CG
        if "mass" in vals or "k" in vals:
            self._check_stability(ids)

    def stability_numbers(self) -> np.ndarray:
        """(B,) ``parameters.stability_number`` of each crawler (its mass and k, the shared dt)."""
        c, p = self.params.contact, self.params
        pairs, inverse = np.unique(self.cst[:, [kernel.C_MASS, kernel.C_K]], axis=0, return_inverse=True)
        vals = np.array([stability_number(m, k, c.n, c.length_unit, p.gravity, p.dt) for m, k in pairs])
        return vals[inverse.reshape(-1)]

    def _check_stability(self, ids: np.ndarray) -> None:
        s = self.stability_numbers()[ids]
        if np.any(s > STABILITY_LIMIT):
            j = int(np.argmax(s))
            m, k = self.cst[ids[j], kernel.C_MASS], self.cst[ids[j], kernel.C_K]
            warnings.warn(
                f"stability number dt * sqrt(n g / d_1) = {s[j]:.3g} > STABILITY_LIMIT = {STABILITY_LIMIT:g} "
                f"(dt = {self.dt:g} s, k = {k:g}, mass = {m:g} kg): beyond the measured range of the integrator; "
                f"lower dt (or k). Runs that gain impossible energy are flagged (status 2).",
                StabilityWarning,
                stacklevel=3,
            )

    def crawler_values(self, name: str) -> np.ndarray:
        """(B,) current value of the per-crawler quantity ``name`` (see ``set_crawler``)."""
        if name not in CRAWLER_VALUES:
            raise ValueError(f"crawler_values: unknown value {name!r}; allowed: {', '.join(CRAWLER_VALUES)}")
        if name in ("cg_forward", "cg_up"):
            return self._cg[:, 0 if name == "cg_forward" else 1].copy()
        return self.cst[:, CRAWLER_VALUES[name]].copy()

    @property
    def body_offset(self) -> np.ndarray:
        """(B, 2) shift of the belt geometry relative to the nominal CG frame [m] (0 for the nominal crawler):
        add it to body-frame positions of the nominal geometry (wheels, orbit) to get this crawler's."""
        return self.cst[:, [kernel.C_OX, kernel.C_OZ]].copy()

    def rest_pose(self, ids: np.ndarray) -> np.ndarray:
        """(len(ids), 2) (CG height, pitch) at rest on flat ground with the belt stopped, per crawler: the nominal
        crawler's 10 s settle (``settled_pose``) where the values that shape the rest pose (mass, k, CG) are
        nominal, else a compiled static-equilibrium solve started from it (``kernel.static_rest``)."""
        ids = np.asarray(ids, dtype=int).reshape(-1)
        pose = np.empty((len(ids), 2))
        pose[:] = self._nominal_rest()
        # ids[:, None] with the columns: the (len(ids), 4) block that np.ix_ would select, without its set-up cost
        odd = (self.cst[ids[:, None], _REST_COLUMNS] != self._nominal[_REST_COLUMNS]).any(axis=1)
        if odd.any():
            sub = np.ascontiguousarray(pose[odd])
            kernel.static_rest(self._pts0, self.cst, np.ascontiguousarray(ids[odd]), sub)
            pose[odd] = sub
        return pose

    def _nominal_rest(self) -> tuple[float, float]:
        """``settled_pose(self.params)``, looked up once per ``params`` object (its cache key, a
        ``dataclasses.replace`` that validates a new ``CrawlerParams``, and its hash are too costly for every
        ``place``). Kept with the very object it belongs to, so it cannot go stale: ``CrawlerParams`` is frozen, its
        fields floats and frozen dataclasses, and a ``params`` replaced by another object is looked up afresh."""
        cached = self._rest_cache
        if cached is None or cached[0] is not self.params:
            cached = self._rest_cache = (self.params, settled_pose(self.params))
        return cached[1]

    def set_friction(
        self,
        ground: Friction | tuple[float, float],
        step: Friction | tuple[float, float],
        idx: np.ndarray | slice | None = None,
    ) -> None:
        """Friction pairs of the ground and of the step (top and face) for crawlers ``idx`` (default all)."""
        g = Friction.coerce(ground, "ground_friction")
        s = Friction.coerce(step, "step_friction")
        sel = slice(None) if idx is None else idx
        self.fric[sel, 0] = (g.mu_s, g.mu_d)
        self.fric[sel, 1] = (s.mu_s, s.mu_d)
        self.fric[sel, 2] = (s.mu_s, s.mu_d)
        self._write_terrains([int(i) for i in self._ids(idx) if self.terrains[int(i)] is None])

    # ------------------------------------------------------------------------------------------------ terrain
    def _step_terrain(self, i: int) -> Terrain:
        """The step task's terrain of crawler ``i`` (from ``scen`` and ``fric``): flat ground for height 0."""
        sx, sh = float(self.scen[i, 0]), float(self.scen[i, 1])
        c = self.params.contact
        ground, step = tuple(self.fric[i, 0]), tuple(self.fric[i, 1])
        if sh <= 0.0:
            return terrain_mod.flat(
                ground, corner_radius=c.corner_radius, law=c, smooth_corners=self.smooth_step_corners
            )
        return terrain_mod.step_up(
            sx,
            sh,
            ground=ground,
            step=step,
            corner_radius=c.corner_radius,
            law=c,
            smooth_corners=self.smooth_step_corners,
        )

    def _write_terrains(self, ids: Sequence[int]) -> None:
        """Pack the terrains of crawlers ``ids`` into the padded arrays, growing them when a terrain needs more."""
        if len(ids) == 0:
            return
        steps = [i for i in ids if self.terrains[i] is None]
        other = [i for i in ids if self.terrains[i] is not None]
        if steps:  # the step task's resets: vectorised, bitwise what the builders give
            c = self.params.contact
            sel = np.asarray(steps, dtype=int)
            self._put(
                sel,
                terrain_mod.pack_steps(
                    self.scen[sel, 0],
                    self.scen[sel, 1],
                    self.fric[sel, 0],
                    self.fric[sel, 1],
                    c,
                    c.corner_radius,
                    self.smooth_step_corners,
                ),
            )
        if other:
            self._put(
                np.asarray(other, dtype=int),
                terrain_mod.pack_terrains([t for i in other if (t := self.terrains[i]) is not None]),
            )

    def _put(self, sel: np.ndarray, new: TerrainBatch) -> None:
        """Write packed terrains ``new`` into rows ``sel`` of the padded arrays, growing them if needed."""
        rows = _index(sel)  # for the row copies and the writes of scalars
        self._key_scen[rows] = self.scen[rows]
        self._key_fric[rows] = self.fric[rows]
        tb = self.tb
        for name in ("segs", "corners", "cells"):
            old, add = getattr(tb, name), getattr(new, name)
            if add.shape[1] > old.shape[1]:
                wide = np.zeros((self.batch_size, add.shape[1], *old.shape[2:]), dtype=old.dtype)
                wide[:, : old.shape[1]] = old
                setattr(tb, name, wide)
        for name in ("segs", "corners", "cells"):
            arr, add = getattr(tb, name), getattr(new, name)
            if add.shape[1] == arr.shape[1]:  # as wide (the step terrains of a step task): one write
                arr[sel] = add
            else:
                arr[sel] = 0
                arr[sel, : add.shape[1]] = add
        tb.nseg[sel], tb.ncor[sel], tb.ncell[sel], tb.x0[sel] = new.nseg, new.ncor, new.ncell, new.x0
        tb.zrange[sel] = new.zrange
        self.edge_corner[rows] = -1  # corner ids of an old terrain mean nothing on the new one
        self.contact[rows, self.n_shoes :] = FREE

    def set_terrain(self, terrains: Terrain | Sequence[Terrain], idx: np.ndarray | Sequence[int] | None = None) -> None:
        """Give crawlers ``idx`` (default all) general terrains: one ``Terrain`` for all of them or one each.

        Their ``scen`` becomes (x, rise) of the terrain's first rising vertical face, or (``terrain.MAX_COORD``, 0)
        if it has none, so that the step task's read-outs stay defined. Contacts restart; put the crawlers where
        they should be with ``place(..., keep_terrain=True)`` or by setting ``state``."""
        ids = self._ids(idx)
        if not isinstance(terrains, (Terrain, list, tuple)):
            raise ValueError(f"set_terrain: terrains must be Terrain objects, got {type(terrains).__name__}")
        ters = [terrains] * len(ids) if isinstance(terrains, Terrain) else list(terrains)
        if len(ters) != len(ids):
            raise ValueError(f"set_terrain: terrains must be one Terrain or {len(ids)} of them, got {len(ters)}")
        for t in ters:
            if not isinstance(t, Terrain):
                raise ValueError(f"set_terrain: terrains must be Terrain objects, got {type(t).__name__}")
        for i, t in zip(ids, ters, strict=True):
            self.terrains[int(i)] = t
            d = np.diff(t.vertices, axis=0)
            up = np.flatnonzero((d[:, 0] == 0.0) & (d[:, 1] > 0.0))
            self.scen[i] = (t.vertices[up[0], 0], d[up[0], 1]) if len(up) else (terrain_mod.MAX_COORD, 0.0)
        self._write_terrains([int(i) for i in ids])
        self.contact[ids] = FREE
        self.xi[ids] = 0.0

    def terrain(self, i: int) -> Terrain:
        """Crawler ``i``'s terrain (the step task's, built from ``scen`` and ``fric``, unless ``set_terrain``)."""
        return self.terrains[i] or self._step_terrain(i)

    def place(
        self,
        step_x: float | np.ndarray,
        step_height: float | np.ndarray,
        idx: np.ndarray | Sequence[int] | None = None,
        x0: float | np.ndarray = 0.0,
        z0: float | np.ndarray | None = None,
        pitch0: float | np.ndarray | None = None,
        keep_terrain: bool = False,
    ) -> None:
        """Put crawlers ``idx`` at rest, CG at ``x0``, before a step whose face is at ``step_x`` (step height
        ``step_height``, 0 for none). Default pose: each crawler's own rest pose on flat ground (``rest_pose``).

        ``keep_terrain=True``: keep the terrains given by ``set_terrain`` (``step_x`` and ``step_height`` are then
        ignored and may be None) and only put the crawlers at rest at ``x0`` (the default pose assumes flat ground
        at z = 0 under them; elsewhere pass ``z0`` and ``pitch0``)."""
        ids = self._ids(idx)
        k = len(ids)
        if not keep_terrain:
            step_x = _as_batch(step_x, k, "step_x")
            step_height = _as_batch(step_height, k, "step_height")
            for h in step_height:
                check_range("step_height", h, 0.0, 1.0)
            for sx in step_x:
                check_range("step_x", sx, -terrain_mod.MAX_COORD + 2.0, terrain_mod.MAX_COORD - 2.0)  # as step_up
        rest = self.rest_pose(ids) if z0 is None or pitch0 is None else None
        sel = _index(ids)  # for the writes of scalars
        self.state[sel] = 0.0
        self.state[ids, 0] = _as_batch(x0, k, "x0")
        self.state[ids, 1] = rest[:, 0] if z0 is None else _as_batch(z0, k, "z0")  # type: ignore[index]
        self.state[ids, 2] = rest[:, 1] if pitch0 is None else _as_batch(pitch0, k, "pitch0")  # type: ignore[index]
        self.belt[sel] = 0.0
        self.xi[sel] = 0.0
        self.contact[sel] = FREE
        self.out[sel] = 0.0
        self.status[sel] = 0
        self.time[sel] = 0.0
        self.cst[sel, kernel.C_ZREF] = self.state[sel, 1]  # a fall may start from here (kernel.energy_cap)
        if not keep_terrain:
            self.scen[ids, 0] = step_x
            self.scen[ids, 1] = step_height
            for i in ids:
                self.terrains[int(i)] = None
        self._write_terrains([int(i) for i in ids])

    def set_command(self, speed: float | np.ndarray, idx: np.ndarray | None = None) -> None:
        """Belt speed command [m/s]; must be finite and within +/- each crawler's ``max_speed``."""
        sel = slice(None) if idx is None else idx
        umax = self.cst[sel, kernel.C_UMAX]
        cmd = _as_batch(speed, len(umax), "speed")
        if not np.all(np.isfinite(cmd)):
            raise ValueError(f"speed command must be finite, got {cmd}")
        if np.any(np.abs(cmd) > umax * (1 + 1e-12)):
            bad = np.flatnonzero(np.abs(cmd) > umax * (1 + 1e-12))[0]
            raise ValueError(f"speed command must be in [-{umax[bad]:g}, {umax[bad]:g}] m/s (max_speed), got {cmd}")
        self.belt[sel, 2] = cmd

    # ---------------------------------------------------------------------------------------------- stepping
    def advance(self, n_substeps: int = 1, check: bool = True) -> None:
        """Advance every crawler ``n_substeps`` substeps of ``dt`` (one compiled call)."""
        if isinstance(n_substeps, bool) or not isinstance(n_substeps, (int, np.integer)) or n_substeps < 1:
            raise ValueError(f"n_substeps must be an int >= 1, got {n_substeps!r}")
        if _differ(self.scen, self._key_scen, self.fric, self._key_fric):
            # scen / fric written directly (e.g. a restored env state): pack those step terrains again
            rows = (self.scen != self._key_scen).any(axis=1) | (self.fric != self._key_fric).any(axis=(1, 2))
            stale = [int(i) for i in np.flatnonzero(rows)]
            self._key_scen[stale] = self.scen[stale]
            self._key_fric[stale] = self.fric[stale]
            # The edge-slot contact state was written together with scen / fric (a restored state), so it belongs
            # to the re-packed terrain: keep it (``_put`` frees the slots of a new terrain).
            corners, edge_contact = self.edge_corner[stale].copy(), self.contact[stale, self.n_shoes :].copy()
            self._write_terrains([i for i in stale if self.terrains[i] is None])
            self.edge_corner[stale], self.contact[stale, self.n_shoes :] = corners, edge_contact
        kernel.check_belts(self.belt, self.cst, self.status)  # a belt state written from outside, made safe
        if self.batch_size >= PARALLEL_MIN_BATCH:
            kernel.advance_parallel(int(n_substeps), *self.kernel_arrays(), nb.get_num_threads())  # type: ignore[arg-type, call-arg]
        else:
            kernel.advance_serial(int(n_substeps), *self.kernel_arrays())
        self.time += n_substeps * self.dt
        if check and np.any(self.status):
            raise_diverged(self.status)

    # -------------------------------------------------------------------------------------------- read-outs
    def _to_world(self, body_pts: np.ndarray) -> np.ndarray:
        """(B, K, 2) world positions of body-frame points (K, 2), or per crawler (B, K, 2)."""
        pts = body_pts if body_pts.ndim == 3 else body_pts[None]
        c, s = np.cos(self.state[:, 2])[:, None], np.sin(self.state[:, 2])[:, None]
        x = self.state[:, 0:1] + c * pts[..., 0] - s * pts[..., 1]
        z = self.state[:, 1:2] + s * pts[..., 0] + c * pts[..., 1]
        return np.stack([x, z], axis=-1)

    @property
    def cog(self) -> np.ndarray:
        """(B, 2) CG positions [m]."""
        return self.state[:, :2].copy()

    @property
    def pitch(self) -> np.ndarray:
        """(B,) pitch [rad], positive nose-up."""
        return self.state[:, 2].copy()

    @property
    def rear_sprocket(self) -> np.ndarray:
        return self._to_world(self.orbit.rear_axle[None] + self.body_offset[:, None])[:, 0]

    @property
    def front_sprocket(self) -> np.ndarray:
        return self._to_world(self.orbit.front_axle[None] + self.body_offset[:, None])[:, 0]

    def point_offsets(self) -> np.ndarray:
        """(B, N) arc lengths of the track shoes along the orbit."""
        spacing = self.orbit.length / self.n_shoes
        return (self.belt[:, :1] + spacing * np.arange(self.n_shoes)[None]) % self.orbit.length

    def points_world(self) -> np.ndarray:
        """(B, N, 2) world positions of the track shoes (their reference points)."""
        pos, _ = self.orbit.sample(self.point_offsets())
        pos = pos + self.body_offset[:, None]
        c, s = np.cos(self.state[:, 2])[:, None], np.sin(self.state[:, 2])[:, None]
        x = self.state[:, 0:1] + c * pos[..., 0] - s * pos[..., 1]
        z = self.state[:, 1:2] + s * pos[..., 0] + c * pos[..., 1]
        return np.stack([x, z], axis=-1)

    def outline_world(self, n: int = 256) -> np.ndarray:
        """(B, n, 2) world polyline of the belt orbit (for drawing and geometric checks)."""
        body = self.orbit.table[:: max(1, (self.orbit.table.shape[0] - 1) // n), :2]
        return self._to_world(body[None] + self.body_offset[:, None])

    @property
    def normal_forces(self) -> np.ndarray:
        """(B, N + 1) normal contact forces of the last substep [N] (track shoes, then the step edge)."""
        return self.out[:, :, kernel.O_FN].copy()

    @property
    def tangential_forces(self) -> np.ndarray:
        return self.out[:, :, kernel.O_FT].copy()

    def contact_forces_world(self) -> np.ndarray:
        """(B, N + 1, 2) world contact force vectors of the last substep [N] (track shoes, then the edge)."""
        o = self.out
        fn, ft, nx, nz = o[..., kernel.O_FN], o[..., kernel.O_FT], o[..., kernel.O_NX], o[..., kernel.O_NZ]
        return np.stack([fn * nx + ft * nz, fn * nz - ft * nx], axis=-1)

    def total_contact_force(self) -> np.ndarray:
        """(B, 2) summed contact force of the last substep [N]."""
        return self.contact_forces_world().sum(axis=1)

    def contact_depths(self) -> np.ndarray:
        """(B, N + E) contact depths of the current state [m] (track shoes, then the edge slots; <= 0: none)."""
        depth = np.zeros((self.batch_size, self.n_shoes + self.edge_slots))
        tb = self.tb
        kernel.check_belts(self.belt, self.cst, self.status)
        # fmt: off
        kernel.contact_depths(
            self.state, self.belt, self.edge_corner, tb.segs, tb.nseg, tb.corners, tb.cells, tb.ncell, tb.x0,
            self.table, self.feats, self.cst, depth,
        )
        # fmt: on
        return depth

    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays the compiled kernels take after ``n_sub`` (``kernel.advance_*``), in their order, up to
        ``status``: state, belt, contact state and the terrain arrays, orbit, constants, output."""
        tb = self.tb
        # fmt: off
        return (
            self.state, self.belt, self.xi, self.contact, self.contact_normal, self.edge_corner, tb.segs, tb.nseg,
            tb.corners, tb.cells, tb.ncell, tb.x0, tb.zrange, self.table, self.feats, self.cst, self.out, self.status,
        )
        # fmt: on

    def mechanical_energy(self) -> np.ndarray:
        """(B,) kinetic + gravitational + elastic energy [J] of the current state, all taken after the last substep:
        the normal springs at the current contact depths, the tangential springs of the contacts that stay closed
        (their ``xi`` carries on; a contact that opens or is new has none). Belt stopped, it never rises except by
        a bounded, dt-shrinking amount on a substep in which a contact opens (tests/test_physics_energy.py)."""
        cst = self.cst
        m, inertia = cst[:, kernel.C_MASS], cst[:, kernel.C_INERTIA]
        v = self.state[:, 3:6]
        kin = 0.5 * m * (v[:, 0] ** 2 + v[:, 1] ** 2) + 0.5 * inertia * v[:, 2] ** 2
        grav = -m * (cst[:, kernel.C_GX] * self.state[:, 0] + cst[:, kernel.C_GZ] * self.state[:, 1])
        k, n, unit = cst[:, kernel.C_K, None], self.params.contact.n, self.params.contact.length_unit
        depth = self.contact_depths()
        active = depth > 0.0
        held = active & (self.contact != FREE)
        # Energy of the law k (d / unit)^n integrated over d: k unit / (n + 1) (d / unit)^(n + 1).
        normal = np.where(active, k * unit / (n + 1) * (np.abs(depth) / unit) ** (n + 1), 0.0)
        tang = np.where(held, k * unit / (n + 1) * (np.abs(self.xi) / unit) ** (n + 1), 0.0)
        return kin + grav + (normal + tang).sum(axis=1)

    def climb_outline(self) -> np.ndarray:
        """(B, K, 2) body-frame belt outline that the climb criterion tests (128 segments of the orbit)."""
        return self._outline_sample()[None] + self.body_offset[:, None]

    def _outline_sample(self) -> np.ndarray:
        """(K, 2) the nominal crawler's outline sample (``climb_outline`` without the per-crawler CG offset)."""
        return self.orbit.table[:: max(1, (self.orbit.table.shape[0] - 1) // 128), :2]

    def climbed(self, tol: float = 0.03, idx: np.ndarray | None = None) -> np.ndarray:
        """(B,) bool, or (len(idx),) for crawlers ``idx``: the ``Trajectory.climbed`` criterion (see ``simulate``)."""
        rows = slice(None) if idx is None else np.asarray(idx, dtype=int)
        st = self.state[rows]
        return climb_criterion(
            self._outline_sample()[None],
            st[:, 0],
            st[:, 1],
            st[:, 2],
            st[:, 4],
            st[:, 5],
            self.scen[rows, 0],
            self.scen[rows, 1],
            tol,
            offset=self.body_offset[rows],
        )


_SETTLED: dict[CrawlerParams, tuple[float, float]] = {}


def settled_pose(params: CrawlerParams | None = None) -> tuple[float, float]:
    """(CG height, pitch) of the crawler at rest on flat ground with the belt stopped (cached per parameters).

    Found by dropping it from first touch and letting the contacts settle for 10 s, eleven times the contact law's
    relaxation time b / (n k) = 0.9 s (belt phase 0)."""
    p = params or DEFAULT_PARAMS
    key = replace(p, ground_friction=DEFAULT_PARAMS.ground_friction, step_friction=DEFAULT_PARAMS.step_friction)
    if key in _SETTLED:
        return _SETTLED[key]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)  # the simulator asking for this pose has warned already
        sim = BatchSimulator(1, key)
    z_touch = -float(sim.orbit.table[:, 1].min())
    sim.state[:] = 0.0
    sim.state[0, 1] = z_touch
    sim.set_terrain(terrain_mod.flat(key.ground_friction, law=key.contact))
    sim.advance(int(round(10.0 / p.dt)))
    pose = (float(sim.state[0, 1]), float(sim.state[0, 2]))
    _SETTLED[key] = pose
    return pose
