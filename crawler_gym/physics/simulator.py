"""Batch simulator: owns the batch-first state arrays and calls the compiled kernel.

``BatchSimulator(B)`` holds ``B`` crawlers, each with its own step (position, height) and friction pairs. The
Gymnasium env is a ``BatchSimulator(1)``; the vector env is a ``BatchSimulator(num_envs)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from . import kernel
from .geometry import Orbit, build_orbit
from .parameters import DEFAULT_PARAMS, CrawlerParams, Friction, check_range

#: Batches at least this large run on all cores; smaller ones on one (thread start-up costs more than it saves).
PARALLEL_MIN_BATCH = 8
#: Belt contact states (``BatchSimulator.contact``).
FREE, STICK, SLIP = kernel.FREE, kernel.STICK, kernel.SLIP


class NonFiniteStateError(FloatingPointError):
    """Raised when a crawler's state turned NaN or infinite (the kernel froze it)."""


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
        incline: ground slope [rad], gravity tilted by it (positive: the ground rises in +x). Tests only need it.
    """

    def __init__(self, batch_size: int = 1, params: CrawlerParams | None = None, incline: float = 0.0) -> None:
        if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be an int >= 1, got {batch_size!r}")
        self.params = params or DEFAULT_PARAMS
        if not isinstance(self.params, CrawlerParams):
            raise ValueError(f"params must be a CrawlerParams, got {type(self.params).__name__}")
        incline = check_range("incline", incline, -math.pi / 2, math.pi / 2, low_open=True, high_open=True)
        self.batch_size = int(batch_size)
        self.orbit: Orbit = build_orbit(self.params.geometry)
        self.n_points = self.params.geometry.n_points
        radius = float(np.hypot(*self.orbit.table[:, :2].T).max())
        self.cst = kernel.pack_constants(self.params, self.orbit.length, radius, incline)
        self.table = np.ascontiguousarray(self.orbit.table)
        self.feats = np.ascontiguousarray(self.orbit.features)
        b, n = self.batch_size, self.n_points
        self.state = np.zeros((b, 6))  # x, z, pitch, vx, vz, omega (CG, world frame)
        self.belt = np.zeros((b, 3))  # phase [m], speed [m/s], command [m/s]
        # Contact slots: the N reference points, then the step edge against the belt surface.
        self.xi = np.zeros((b, n + 1))  # tangential displacement of each contact [m]
        self.contact = np.zeros((b, n + 1), dtype=np.int8)
        self.scen = np.zeros((b, 2))  # step face x [m], step height [m]
        self.fric = np.zeros((b, 3, 2))  # (ground, step top, step face) x (mu_s, mu_d)
        self.out = np.zeros((b, n + 1, kernel.N_OUT))
        self.status = np.zeros(b, dtype=np.int8)
        self.time = np.zeros(b)
        self.set_friction(self.params.ground_friction, self.params.step_friction)

    # ------------------------------------------------------------------------------------------------- set-up
    @property
    def dt(self) -> float:
        return self.params.dt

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

    def place(
        self,
        step_x: float | np.ndarray,
        step_height: float | np.ndarray,
        idx: np.ndarray | Sequence[int] | None = None,
        x0: float | np.ndarray = 0.0,
        z0: float | np.ndarray | None = None,
        pitch0: float | np.ndarray | None = None,
    ) -> None:
        """Put crawlers ``idx`` at rest, CG at ``x0``, before a step whose face is at ``step_x`` (step height
        ``step_height``, 0 for none). Default pose: settled on flat ground (see ``settled_pose``)."""
        ids = np.arange(self.batch_size) if idx is None else np.asarray(idx, dtype=int).reshape(-1)
        k = len(ids)
        step_x = _as_batch(step_x, k, "step_x")
        step_height = _as_batch(step_height, k, "step_height")
        for h in step_height:
            check_range("step_height", h, 0.0, 1.0)
        for sx in step_x:
            check_range("step_x", sx, -1e3, 1e3)
        z_rest, th_rest = settled_pose(self.params)
        self.state[ids] = 0.0
        self.state[ids, 0] = _as_batch(x0, k, "x0")
        self.state[ids, 1] = z_rest if z0 is None else _as_batch(z0, k, "z0")
        self.state[ids, 2] = th_rest if pitch0 is None else _as_batch(pitch0, k, "pitch0")
        self.belt[ids] = 0.0
        self.xi[ids] = 0.0
        self.contact[ids] = FREE
        self.out[ids] = 0.0
        self.status[ids] = 0
        self.time[ids] = 0.0
        self.scen[ids, 0] = step_x
        self.scen[ids, 1] = step_height

    def set_command(self, speed: float | np.ndarray, idx: np.ndarray | None = None) -> None:
        """Belt speed command [m/s]; must be finite and within +/- ``max_speed``."""
        umax = self.params.motor.max_speed
        sel = slice(None) if idx is None else idx
        n = self.batch_size if idx is None else len(np.arange(self.batch_size)[sel])
        cmd = _as_batch(speed, n, "speed")
        if not np.all(np.isfinite(cmd)):
            raise ValueError(f"speed command must be finite, got {cmd}")
        if np.any(np.abs(cmd) > umax * (1 + 1e-12)):
            raise ValueError(f"speed command must be in [-{umax:g}, {umax:g}] m/s (max_speed), got {cmd}")
        self.belt[sel, 2] = cmd

    # ---------------------------------------------------------------------------------------------- stepping
    def advance(self, n_substeps: int = 1, check: bool = True) -> None:
        """Advance every crawler ``n_substeps`` substeps of ``dt`` (one compiled call)."""
        if isinstance(n_substeps, bool) or not isinstance(n_substeps, (int, np.integer)) or n_substeps < 1:
            raise ValueError(f"n_substeps must be an int >= 1, got {n_substeps!r}")
        fn = kernel.advance_parallel if self.batch_size >= PARALLEL_MIN_BATCH else kernel.advance_serial
        fn(
            int(n_substeps), self.state, self.belt, self.xi, self.contact, self.scen, self.fric, self.table,
            self.feats, self.cst, self.out, self.status,
        )  # fmt: skip
        self.time += n_substeps * self.dt
        if check and np.any(self.status):
            bad = np.flatnonzero(self.status).tolist()
            raise NonFiniteStateError(f"crawler state became non-finite in batch entries {bad}")

    # -------------------------------------------------------------------------------------------- read-outs
    def _to_world(self, body_pts: np.ndarray) -> np.ndarray:
        """(B, K, 2) world positions of body-frame points (K, 2)."""
        c, s = np.cos(self.state[:, 2])[:, None], np.sin(self.state[:, 2])[:, None]
        x = self.state[:, 0:1] + c * body_pts[None, :, 0] - s * body_pts[None, :, 1]
        z = self.state[:, 1:2] + s * body_pts[None, :, 0] + c * body_pts[None, :, 1]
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
        return self._to_world(self.orbit.rear_axle[None])[:, 0]

    @property
    def front_sprocket(self) -> np.ndarray:
        return self._to_world(self.orbit.front_axle[None])[:, 0]

    def point_offsets(self) -> np.ndarray:
        """(B, N) arc lengths of the reference points along the orbit."""
        spacing = self.orbit.length / self.n_points
        return (self.belt[:, :1] + spacing * np.arange(self.n_points)[None]) % self.orbit.length

    def points_world(self) -> np.ndarray:
        """(B, N, 2) world positions of the belt reference points."""
        pos, _ = self.orbit.sample(self.point_offsets())
        c, s = np.cos(self.state[:, 2])[:, None], np.sin(self.state[:, 2])[:, None]
        x = self.state[:, 0:1] + c * pos[..., 0] - s * pos[..., 1]
        z = self.state[:, 1:2] + s * pos[..., 0] + c * pos[..., 1]
        return np.stack([x, z], axis=-1)

    def outline_world(self, n: int = 256) -> np.ndarray:
        """(B, n, 2) world polyline of the belt orbit (for drawing and geometric checks)."""
        body = self.orbit.table[:: max(1, (self.orbit.table.shape[0] - 1) // n), :2]
        return self._to_world(body)

    @property
    def normal_forces(self) -> np.ndarray:
        """(B, N + 1) normal contact forces of the last substep [N] (reference points, then the step edge)."""
        return self.out[:, :, kernel.O_FN].copy()

    @property
    def tangential_forces(self) -> np.ndarray:
        return self.out[:, :, kernel.O_FT].copy()

    def contact_forces_world(self) -> np.ndarray:
        """(B, N + 1, 2) world contact force vectors of the last substep [N] (reference points, then the edge)."""
        o = self.out
        fn, ft, nx, nz = o[..., kernel.O_FN], o[..., kernel.O_FT], o[..., kernel.O_NX], o[..., kernel.O_NZ]
        return np.stack([fn * nx + ft * nz, fn * nz - ft * nx], axis=-1)

    def total_contact_force(self) -> np.ndarray:
        """(B, 2) summed contact force of the last substep [N]."""
        return self.contact_forces_world().sum(axis=1)

    def mechanical_energy(self) -> np.ndarray:
        """(B,) kinetic + gravitational + elastic (normal and tangential contact springs) energy [J]."""
        g = self.params.geometry
        v = self.state[:, 3:6]
        kin = 0.5 * g.mass * (v[:, 0] ** 2 + v[:, 1] ** 2) + 0.5 * g.pitch_inertia * v[:, 2] ** 2
        grav = -g.mass * (self.cst[kernel.C_GX] * self.state[:, 0] + self.cst[kernel.C_GZ] * self.state[:, 1])
        k, n = self.params.contact.k, self.params.contact.n
        active = self.out[..., kernel.O_DEPTH] > 0
        el = k / (n + 1) * (
            np.abs(self.out[..., kernel.O_DEPTH]) ** (n + 1) + np.abs(self.out[..., kernel.O_XI]) ** (n + 1)
        )
        return kin + grav + np.where(active, el, 0.0).sum(axis=1)

    def climbed(self, tol: float = 0.03) -> np.ndarray:
        """(B,) bool: the ``Trajectory.climbed`` criterion (see ``simulate``)."""
        outline = self.outline_world(128)
        sx, sh = self.scen[:, 0], self.scen[:, 1]
        beyond = outline[..., 0].min(axis=1) > sx
        on_top = outline[..., 1].min(axis=1) > sh - tol
        level = np.abs(self.state[:, 2]) < math.radians(6.0)
        settled = (np.abs(self.state[:, 5]) < 0.3) & (np.abs(self.state[:, 4]) < 0.05)
        return beyond & on_top & level & settled & (sh > 0)


_SETTLED: dict[CrawlerParams, tuple[float, float]] = {}


def settled_pose(params: CrawlerParams | None = None) -> tuple[float, float]:
    """(CG height, pitch) of the crawler at rest on flat ground with the belt stopped (cached per parameters).

    Found by dropping it from first touch and letting the contacts settle for 10 s, eleven times the contact law's
    relaxation time b / (n k) = 0.9 s (belt phase 0)."""
    p = params or DEFAULT_PARAMS
    key = replace(p, ground_friction=DEFAULT_PARAMS.ground_friction, step_friction=DEFAULT_PARAMS.step_friction)
    if key in _SETTLED:
        return _SETTLED[key]
    sim = BatchSimulator(1, key)
    z_touch = -float(sim.orbit.table[:, 1].min())
    sim.state[:] = 0.0
    sim.state[0, 1] = z_touch
    sim.scen[0] = (1e3, 0.0)
    sim.advance(int(round(10.0 / p.dt)))
    pose = (float(sim.state[0, 1]), float(sim.state[0, 2]))
    _SETTLED[key] = pose
    return pose
