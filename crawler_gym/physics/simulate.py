"""Constant-speed runs of one crawler into one step: the paper's Sec. 4 simulation examination."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import kernel
from .climb import climb_criterion
from .errors import raise_diverged
from .parameters import DEFAULT_PARAMS, CrawlerParams, Friction, check_range
from .simulator import BatchSimulator

#: Gap between the crawler's front and the step face at the start [m] (the paper does not give it).
DEFAULT_START_GAP = 0.20
#: Pitch beyond which a run counts as tipped over [rad].
TIPPED_PITCH = math.radians(100.0)


@dataclass
class Trajectory:
    """One run, sampled every ``record_dt``; positions in metres (x forward, z up), step face at ``step_x``.

    ``climbed`` is the geometric success criterion: every point of the belt is beyond the step face and above
    ``step_height - 3 cm``, the crawler is level (|pitch| < 6 deg) and settled (|pitch rate| < 0.3 rad/s,
    |vertical speed| < 0.05 m/s), i.e. it rests on the step top."""

    t: np.ndarray
    cog: np.ndarray
    front_sprocket: np.ndarray
    rear_sprocket: np.ndarray
    pitch: np.ndarray
    belt_speed: np.ndarray
    climbed: bool
    step_height: float
    step_x: float
    speed: float
    climb_time: float | None = None
    params: CrawlerParams = field(default=DEFAULT_PARAMS, repr=False)

    @property
    def max_pitch(self) -> float:
        return float(np.max(self.pitch))

    def to_csv(self, path: str | Path) -> None:
        """Write t, CG, front and rear sprocket positions, pitch and belt speed, one row per sample."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(
                [
                    "t_s",
                    "cog_x_m",
                    "cog_z_m",
                    "front_x_m",
                    "front_z_m",
                    "rear_x_m",
                    "rear_z_m",
                    "pitch_rad",
                    "belt_speed_m_s",
                ]
            )
            for row in zip(
                self.t,
                *self.cog.T,
                *self.front_sprocket.T,
                *self.rear_sprocket.T,
                self.pitch,
                self.belt_speed,
                strict=True,
            ):
                w.writerow([f"{v:.6g}" for v in row])


def _check_height(name: str, h: float) -> float:
    """A step height of ``simulate`` / ``climbs``: in (0, 1] m (0 m is flat ground, there is nothing to climb)."""
    try:
        return check_range(name, h, 0.0, 1.0, low_open=True)
    except ValueError as exc:
        raise ValueError(f"{exc} (a 0 m step is flat ground: there is nothing to climb)") from None


def _with_dt(params: CrawlerParams | None, dt: float) -> CrawlerParams:
    p = params or DEFAULT_PARAMS
    return p if dt == p.dt else replace(p, dt=dt)


def _start_run(
    heights: np.ndarray, speed: float, p: CrawlerParams, start_gap: float, step_friction, ground_friction
) -> BatchSimulator:
    """Crawlers at rest, their fronts ``start_gap`` before steps of ``heights``, belts commanded to ``speed``
    (already checked by the caller)."""
    check_range("start_gap", start_gap, 0.0, 10.0)
    sim = BatchSimulator(len(heights), p)
    sim.set_friction(ground_friction or p.ground_friction, step_friction or p.step_friction)
    front = float(sim.orbit.table[:, 0].max())  # the belt's front-most point, body frame
    sim.place(step_x=front + start_gap, step_height=heights, x0=0.0)
    sim.set_command(speed)
    return sim


def default_duration(speed: float, params: CrawlerParams = DEFAULT_PARAMS, gap: float = DEFAULT_START_GAP) -> float:
    """Time to drive the gap plus two body lengths at ``speed``, plus 5 s to settle [s]."""
    return (gap + 2.0 * params.geometry.length) / abs(speed) + 5.0


def simulate(
    step_height: float,
    speed: float | None = None,
    duration: float | None = None,
    dt: float = DEFAULT_PARAMS.dt,
    step_friction: Friction | tuple[float, float] | None = None,
    ground_friction: Friction | tuple[float, float] | None = None,
    params: CrawlerParams | None = None,
    start_gap: float = DEFAULT_START_GAP,
    record_dt: float = 0.01,
    stop_on_climb: bool = True,
) -> Trajectory:
    """Run the crawler at constant belt speed from rest on the ground into a step.

    Args:
        step_height: step height [m], in (0, 1]. A 0 m step is no step (flat ground, nothing to climb) and is
            refused: run ``BatchSimulator.place(step_height=0)`` for flat-ground runs.
        speed: belt speed command [m/s], in (0, max_speed]; None: ``params.baseline_speed``.
        duration: simulated time [s]; None: ``default_duration(speed)``.
        dt: physics step [s] (the paper's 1 ms by default).
        step_friction, ground_friction: (mu_s, mu_d) of the step (concrete) and the ground (tile); None: the
            paper's values from ``params``.
        params: physics parameters (default ``DEFAULT_PARAMS``).
        start_gap: distance from the crawler's front to the step face at the start [m].
        record_dt: sampling period of the returned trajectory [s] (a multiple of ``dt``).
        stop_on_climb: end the run one second after the crawler meets the climb criterion.
    """
    p = _with_dt(params, dt)
    speed = p.baseline_speed if speed is None else speed
    check_range("speed", speed, 0.0, p.motor.max_speed, low_open=True)  # before it divides the duration
    _check_height("step_height", step_height)
    duration = default_duration(speed, p, start_gap) if duration is None else duration
    check_range("duration", duration, 0.0, 1e5, low_open=True)
    check_range("record_dt", record_dt, p.dt, 10.0)
    every = max(1, int(round(record_dt / p.dt)))

    sim = _start_run(np.array([step_height]), speed, p, start_gap, step_friction, ground_friction)
    n = int(math.ceil(duration / (every * p.dt)))
    # The compiled loop records every ``every`` substeps; the climb criterion is evaluated on the recorded poses
    # chunk by chunk (1 s of records), the same criterion ``BatchSimulator.climbed`` applies to the live state.
    raw = np.empty((n + 1, 7))  # x, z, pitch, vx, vz, omega, belt speed
    raw[0, :6] = sim.state[0]
    raw[0, 6] = sim.belt[0, 1]
    t = np.concatenate([[0.0], np.cumsum(np.full(n, every * p.dt))])  # as advance() accumulates sim.time
    outline = sim.climb_outline()
    sx, sh = sim.scen[0, 0], sim.scen[0, 1]
    chunk = max(1, int(round(1.0 / (every * p.dt))))
    climb_time = None
    k_end = n
    done = 0  # records written after the initial one
    while done < n:
        m = min(chunk, n - done)
        got = kernel.advance_record(m, every, *sim.kernel_arrays(), raw[1 + done :], TIPPED_PITCH)  # type: ignore[arg-type, call-arg]
        if sim.status[0] != 0:
            raise_diverged(sim.status)
        rows = raw[1 + done : 1 + done + got]
        ids = np.arange(1 + done, 1 + done + got)
        if climb_time is None:
            ok = climb_criterion(outline, rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 4], rows[:, 5], sx, sh)
            if ok.any():
                climb_time = float(t[ids[np.argmax(ok)]])
        end = None
        if stop_on_climb and climb_time is not None:
            late = t[ids] >= climb_time + 1.0
            if late.any():
                end = int(ids[np.argmax(late)])
        if got < m or (got and abs(rows[-1, 2]) > TIPPED_PITCH):  # tipped at the last record written
            end = int(ids[-1]) if end is None else min(end, int(ids[-1]))
        done += got
        if end is not None:
            k_end = end
            break
    raw = raw[: k_end + 1]
    x, z, th = raw[:, 0:1], raw[:, 1:2], raw[:, 2]
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]

    def world(axle: np.ndarray) -> np.ndarray:
        pts = (axle[None] + sim.body_offset[:, None])[0]  # (1, 2): the axle of this crawler, body frame
        return np.concatenate([x + c * pts[:, 0] - s * pts[:, 1], z + s * pts[:, 0] + c * pts[:, 1]], axis=1)

    last = raw[-1:]
    final_ok = bool(climb_criterion(outline, last[:, 0], last[:, 1], last[:, 2], last[:, 4], last[:, 5], sx, sh)[0])
    return Trajectory(
        t=t[: k_end + 1].copy(),
        cog=raw[:, 0:2].copy(),
        front_sprocket=world(sim.orbit.front_axle),
        rear_sprocket=world(sim.orbit.rear_axle),
        pitch=th.copy(),
        belt_speed=raw[:, 6].copy(),
        climbed=final_ok or climb_time is not None and stop_on_climb,
        step_height=float(step_height),
        step_x=float(sx),
        speed=float(speed),
        climb_time=climb_time,
        params=p,
    )


def climbs(
    step_heights: np.ndarray,
    speed: float | None = None,
    params: CrawlerParams | None = None,
    dt: float = DEFAULT_PARAMS.dt,
    **kw,
) -> np.ndarray:
    """(len(step_heights),) bool: does the constant-speed crawler climb each height (batched run)."""
    p = _with_dt(params, dt)
    speed = p.baseline_speed if speed is None else speed
    hs = np.atleast_1d(np.asarray(step_heights, dtype=float))
    for h in hs:
        _check_height("step_heights", h)
    gap = kw.get("start_gap", DEFAULT_START_GAP)
    check_range("speed", speed, 0.0, p.motor.max_speed, low_open=True)
    sim = _start_run(hs, speed, p, gap, kw.get("step_friction"), kw.get("ground_friction"))
    duration = kw.get("duration") or default_duration(speed, p, gap)
    every = max(1, int(round(0.05 / p.dt)))  # sampled every 50 ms: a climbed crawler drives on, still level, on the top
    done = np.zeros(len(hs), dtype=bool)
    for _ in range(int(math.ceil(duration / (every * p.dt)))):
        sim.advance(every, check=False)
        done |= sim.climbed()
    if np.any(sim.status):
        raise_diverged(sim.status, "the runs (step heights [m]) " + str(hs.tolist()) + ", entries")
    return done


def climb_threshold(
    speed: float | None = None,
    lo: float = 0.10,
    hi: float = 0.25,
    tol: float = 0.0005,
    params: CrawlerParams | None = None,
    dt: float = DEFAULT_PARAMS.dt,
    **kw,
) -> float:
    """Bisected constant-speed climb threshold [m]: the lowest step height that is not climbed, to ``tol``.

    ``lo`` must be climbed and ``hi`` not (the bracket), both in (0, 1] m: a 0 m step is no step, so there is no
    threshold at 0; a bracket that does not hold raises ``ValueError`` ("not bracketed") instead of returning an
    end of it. Each round evaluates 8 heights in one batch, so the bracket shrinks 9-fold per round."""
    check_range("lo", lo, 0.0, 1.0, low_open=True)
    check_range("hi", hi, lo, 1.0, low_open=True)
    check_range("tol", tol, 1e-6, 0.1)
    ok = climbs(np.array([lo, hi]), speed, params, dt, **kw)
    if not ok[0]:
        raise ValueError(f"climb_threshold: not bracketed: lo = {lo:g} m is not climbed (the threshold is lower)")
    if ok[1]:
        raise ValueError(f"climb_threshold: not bracketed: hi = {hi:g} m is climbed (the threshold is higher)")
    while hi - lo > tol:
        hs = np.linspace(lo, hi, 10)[1:-1]
        ok = climbs(hs, speed, params, dt, **kw)
        fail = np.flatnonzero(~ok)
        j = int(fail[0]) if len(fail) else len(hs)
        lo, hi = (hs[j - 1] if j > 0 else lo), (hs[j] if j < len(hs) else hi)
    return 0.5 * (lo + hi)
