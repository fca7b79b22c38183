"""The batch-first task behind ``CrawlerStep-v0`` (see ``crawler_step.py``): its config, spaces, reset options and
``CrawlerStepTask``.

``CrawlerStepTask(num, config)`` owns one ``BatchSimulator(num)`` whose crawlers each drive into one step. Scenario
draws (step height, frictions, start gap), observation, reward terms and episode ends are written once for the
batch, partly in compiled helpers (one call per batch, not one per crawler); the single env ``CrawlerStepEnv`` is
its batch of one and ``CrawlerStepVectorEnv`` its batch of ``num_envs``, so both produce the same trajectory for
the same scenario and actions. ``CrawlerStepConfig`` is the one home of the env arguments' defaults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numba as nb
import numpy as np
from gymnasium import spaces

from ..physics import DEFAULT_PARAMS, BatchSimulator, CrawlerParams, Friction
from ..physics.geometry import wheels
from ..physics.parameters import MU_MAX, check_range
from ..protocol import START_GAP_RANGE
from .config import REWARD_TERMS, EnvConfigMixin, EpisodeRules, coerce_dataclass, range_pair
from .privileged import PRIVILEGED_STATE, TRUE_COLUMNS, privileged_bounds, privileged_columns
from .randomization import DRAW_ORDER, OBS_NAMES, DomainRandomization, parse_draw_option
from .task import BatchTask

#: The registered time limit of ``CrawlerStep-v0`` [steps]: 30 s at the default 50 Hz control, enough for the
#: 0.12 m/s baseline to climb from the largest start gap (it needs about 10 s).
CRAWLER_STEP_MAX_EPISODE_STEPS = 1500
#: mu_s / mu_d of both of the paper's friction pairs (Table 2: concrete 1.44 / 1.2, tile 0.6 / 0.5).
MU_S_PER_MU_D = 1.2

#: Observation bounds, see the table of ``crawler_step.py``'s docstring.
OBS_LOW = np.array([-math.pi, -10.0, -2.0, -2.0, -1.0, -1.0, -1.0, 0.0, 0.0])
OBS_HIGH = np.array([math.pi, 10.0, 2.0, 2.0, 1.0, 1.0, 1.0, 0.5, 1.0])
#: Components that get sensor noise: all but the command (the controller knows what it sent).
OBS_NOISY = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0])

#: Allowed values of the reset options (and of the draw ranges).
STEP_HEIGHT_LIMITS = (0.0, 0.4)
START_GAP_LIMITS = (0.0, 1.0)
MU_D_LIMITS = (0.0, MU_MAX / MU_S_PER_MU_D)  # so that mu_s = 1.2 mu_d stays within Friction's [0, MU_MAX]
RESET_OPTIONS = ("step_height", "step_friction", "ground_friction", "start_gap", *DRAW_ORDER)

#: Scenario of an episode, the reset ``info`` (and part of every step's ``info``).
SCENARIO_KEYS = ("step_height", "step_mu_s", "step_mu_d", "ground_mu_s", "ground_mu_d", "start_gap")
#: Columns of ``CrawlerStepTask.scenario`` (and of the rows ``CrawlerStepTask.draw`` returns), by name.
SC_HEIGHT, SC_STEP_MU_S, SC_STEP_MU_D, SC_GROUND_MU_S, SC_GROUND_MU_D, SC_GAP = range(len(SCENARIO_KEYS))
#: The ``info`` keys of the domain randomization draws (present when it is enabled), in ``DRAW_ORDER``.
RAND_KEYS = tuple(f"rand_{name}" for name in DRAW_ORDER)
#: The scenario columns of ``BatchSimulator.fric``'s (ground, step top, step face) x (mu_s, mu_d).
_FRICTION_COLUMNS = np.array(
    [[SC_GROUND_MU_S, SC_GROUND_MU_D], [SC_STEP_MU_S, SC_STEP_MU_D], [SC_STEP_MU_S, SC_STEP_MU_D]]
)
#: ``climbed()`` tests a 128-point sample of the belt outline; the exact belt (hull of the wheels) lies less than
#: a millimetre outside that sample, so "exact belt beyond the face minus this margin [m]" is a safe pre-check.
_BEYOND_MARGIN = 0.01

#: The scenario columns of the privileged observation's frictions (``privileged.PRIVILEGED_FRICTIONS``).
_FRICTION_SCENARIO = np.array([SC_STEP_MU_S, SC_STEP_MU_D, SC_GROUND_MU_S, SC_GROUND_MU_D])
PRIVILEGED_LOW, PRIVILEGED_HIGH = privileged_bounds(OBS_LOW, OBS_HIGH)
_ALL_LOW, _ALL_HIGH = np.concatenate([OBS_LOW, PRIVILEGED_LOW]), np.concatenate([OBS_HIGH, PRIVILEGED_HIGH])


@dataclass(frozen=True)
class CrawlerStepConfig(EpisodeRules, EnvConfigMixin):
    """The validated constructor arguments shared by the single and the vector env (the Arguments table of
    ``crawler_step.py``'s docstring).

    The one home of their defaults: both envs take these fields as keyword arguments (``CrawlerStepEnv(**kw)``,
    ``CrawlerStepVectorEnv(num_envs, **kw)``) and pass them here by name (``from_kwargs``); variants are
    ``dataclasses.replace(config, ...)``."""

    frame_skip: int = 20
    step_height_range: tuple[float, float] = (0.10, 0.20)
    step_mu_d_range: tuple[float, float] = (1.0, 1.4)
    ground_mu_d_range: tuple[float, float] = (0.4, 0.6)
    start_gap_range: tuple[float, float] = START_GAP_RANGE
    obs_noise: float = 0.0
    params: CrawlerParams = field(default=DEFAULT_PARAMS)
    randomization: DomainRandomization = field(default_factory=DomainRandomization)
    # Off: v0's calibrated step-edge contact rules (bitwise the recorded trajectories and what the shipped policies
    # trained on); on: the continuous corner rules of general terrains (``Terrain.smooth_corners``), with the same
    # 162.65 mm constant-speed threshold.
    smooth_step_corners: bool = False
    # Off: the 9 sensed components. On: ``privileged.PRIVILEGED_OBS_NAMES`` appended (a teacher's or an asymmetric
    # critic's input); the first 9 columns stay bitwise what the env observes without it.
    privileged_obs: bool = False

    def __post_init__(self) -> None:
        fs = self.frame_skip
        if isinstance(fs, bool) or not isinstance(fs, (int, np.integer)) or not 1 <= fs <= 10_000:
            raise ValueError(f"frame_skip must be an int in [1, 10000], got {fs!r}")
        object.__setattr__(self, "frame_skip", int(fs))
        for name, limits in (
            ("step_height_range", STEP_HEIGHT_LIMITS),
            ("step_mu_d_range", MU_D_LIMITS),
            ("ground_mu_d_range", MU_D_LIMITS),
            ("start_gap_range", START_GAP_LIMITS),
        ):
            object.__setattr__(self, name, range_pair(name, getattr(self, name), limits))
        self._check_episode_rules()
        object.__setattr__(self, "obs_noise", check_range("obs_noise", self.obs_noise, 0.0, 10.0))
        if self.params is None:
            object.__setattr__(self, "params", DEFAULT_PARAMS)
        # A dict is the nested form that EnvSpec.to_json / from_json round-trips.
        object.__setattr__(self, "params", coerce_dataclass(self.params, CrawlerParams, "params"))
        object.__setattr__(self, "randomization", DomainRandomization.coerce(self.randomization))
        if not isinstance(self.smooth_step_corners, (bool, np.bool_)):
            raise ValueError(f"smooth_step_corners must be True or False, got {self.smooth_step_corners!r}")
        object.__setattr__(self, "smooth_step_corners", bool(self.smooth_step_corners))
        if not isinstance(self.privileged_obs, (bool, np.bool_)):
            raise ValueError(f"privileged_obs must be True or False, got {self.privileged_obs!r}")
        object.__setattr__(self, "privileged_obs", bool(self.privileged_obs))


def make_spaces(privileged_obs: bool = False) -> tuple[spaces.Box, spaces.Box]:
    """The single env's (observation_space, action_space): 9 sensed components, ``PRIVILEGED_OBS_NAMES`` after
    them if ``privileged_obs``."""
    low, high = (OBS_LOW, OBS_HIGH) if not privileged_obs else (_ALL_LOW, _ALL_HIGH)
    obs = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    return obs, act


def parse_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validated reset options: floats for heights and gaps, ``Friction`` for the pairs."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict with keys from {RESET_OPTIONS}, got {options!r}")
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key == "step_height":
            out[key] = check_range("options['step_height']", value, *STEP_HEIGHT_LIMITS)
        elif key == "start_gap":
            out[key] = check_range("options['start_gap']", value, *START_GAP_LIMITS)
        elif key in ("step_friction", "ground_friction"):
            out[key] = Friction.coerce(value, f"options['{key}']")
        elif key in DRAW_ORDER:
            out[key] = parse_draw_option(key, value)
        else:
            raise ValueError(f"unknown reset option {key!r}; allowed options: {', '.join(RESET_OPTIONS)}")
    return out


# ------------------------------------------------------------------------------------------ compiled helpers


@nb.njit(cache=True)
def _observe(state, belt, cmd, step_geom, whl, off, inv_umax, obs):
    """Raw observations (B, 9), unclipped; ``step_geom``: the simulator's ``BatchSimulator.scen`` (step face x, step
    height) per crawler. The belt is the convex hull of the wheels (body frame, nominal CG; ``off``
    (B, 2) shifts them to each crawler's CG), so its front-most point is the front-most point of a wheel. ``cmd``:
    the last command sent [m/s at the nominal max speed]."""
    for b in range(state.shape[0]):
        x, z, th, vx, vz, w = state[b, 0], state[b, 1], state[b, 2], state[b, 3], state[b, 4], state[b, 5]
        c, s = math.cos(th), math.sin(th)
        front = -1e30
        for k in range(whl.shape[0]):
            front = max(front, x + c * (whl[k, 0] + off[b, 0]) - s * (whl[k, 1] + off[b, 1]) + whl[k, 2])
        obs[b, 0] = th
        obs[b, 1] = w
        obs[b, 2] = c * vx + s * vz
        obs[b, 3] = -s * vx + c * vz
        obs[b, 4] = cmd[b] * inv_umax
        obs[b, 5] = belt[b, 1] * inv_umax
        obs[b, 6] = step_geom[b, 0] - front
        obs[b, 7] = step_geom[b, 1]
        obs[b, 8] = z


@nb.njit(cache=True)
def _clip32(raw, low, high, out):
    for b in range(raw.shape[0]):
        for j in range(raw.shape[1]):
            out[b, j] = min(max(raw[b, j], low[j]), high[j])


@nb.njit(cache=True)
def _observe_clip32(state, belt, cmd, step_geom, whl, off, inv_umax, raw, low, high, out):
    """``_observe`` then ``_clip32`` in one call: the observation of crawlers without sensor errors."""
    _observe(state, belt, cmd, step_geom, whl, off, inv_umax, raw)
    _clip32(raw, low, high, out)


@nb.njit(cache=True)
def _write_frictions(rows, ids, fric):
    """``fric[ids[j]]`` = (ground, step top, step face) (mu_s, mu_d) pairs of scenario ``rows[j]`` (the step's pair
    for top and face), if every id indexes ``fric`` and every pair has 0 <= mu_d <= mu_s <= MU_MAX (``Friction``'s
    ranges); else False, none written."""
    for j in range(rows.shape[0]):
        if not 0 <= ids[j] < fric.shape[0]:  # compiled code does not check its indices
            return False
        if not (
            0.0 <= rows[j, SC_GROUND_MU_D] <= rows[j, SC_GROUND_MU_S] <= MU_MAX
            and 0.0 <= rows[j, SC_STEP_MU_D] <= rows[j, SC_STEP_MU_S] <= MU_MAX
        ):
            return False
    for j in range(rows.shape[0]):
        i = ids[j]
        fric[i, 0, 0], fric[i, 0, 1] = rows[j, SC_GROUND_MU_S], rows[j, SC_GROUND_MU_D]
        for k in (1, 2):
            fric[i, k, 0], fric[i, k, 1] = rows[j, SC_STEP_MU_S], rows[j, SC_STEP_MU_D]
    return True


@nb.njit(cache=True)
def _start_episodes(ids, rows, state, last_act, last_cmd, scenario, x_start, prev):
    """The task's bookkeeping of crawlers ``ids`` placed at the start of scenarios ``rows``: nothing sent yet, the
    scenario, the start and the last CG position."""
    for j in range(ids.shape[0]):
        i = ids[j]
        last_act[i] = 0.0
        last_cmd[i] = 0.0
        scenario[i, :] = rows[j, :]
        x_start[i] = state[i, 0]
        prev[i, 0] = state[i, 0]
        prev[i, 1] = state[i, 1]


@nb.njit(cache=True)
def _command(act, applied, max_speed, umax, last_act, last_cmd, belt):
    """Store the normalised actions ``act`` (B,) and the observed command (``act * max_speed``, the nominal max
    speed) and set the belt commands to the ``applied`` fractions (the latency queue's output) of each crawler's
    own ``umax``."""
    for b in range(act.shape[0]):
        last_act[b] = act[b]
        last_cmd[b] = act[b] * max_speed
        belt[b, 2] = applied[b] * umax[b]


@nb.njit(cache=True)
def _assess(
    state,
    step_geom,
    status,
    whl,
    off,
    act,
    prev,
    x_start,
    weights,
    max_pitch,
    max_backoff,
    terms,
    flags,
    reward,
    success,
    terminated,
):
    """Per crawler: reward terms (forward, height, ctrl, success = 0, failure), reward and flags (climb candidate,
    tipped, backed off, diverged, failed) as if not climbed (``CrawlerStepTask.step`` corrects climbed rows);
    updates ``prev`` (B, 2) to the current CG, clears ``success`` and sets ``terminated`` to the failures.
    ``step_geom``: ``BatchSimulator.scen`` (step face x, step height); ``weights``: forward, height, ctrl, success,
    failure. Returns the numbers of climb candidates and of diverged
    crawlers (what needs more work)."""
    candidates = 0
    diverged = 0
    for b in range(state.shape[0]):
        x, z, th = state[b, 0], state[b, 1], state[b, 2]
        terms[b, 0] = weights[0] * (x - prev[b, 0])
        terms[b, 1] = weights[1] * (z - prev[b, 1])
        terms[b, 2] = -weights[2] * act[b] * act[b]
        terms[b, 3] = 0.0
        prev[b, 0] = x
        prev[b, 1] = z
        c, s = math.cos(th), math.sin(th)
        rear = 1e30
        for k in range(whl.shape[0]):
            rear = min(rear, x + c * (whl[k, 0] + off[b, 0]) - s * (whl[k, 1] + off[b, 1]) - whl[k, 2])
        flags[b, 0] = status[b] == 0 and rear > step_geom[b, 0] - _BEYOND_MARGIN
        flags[b, 1] = abs(th) > max_pitch
        flags[b, 2] = x < x_start[b] - max_backoff
        flags[b, 3] = status[b] != 0
        flags[b, 4] = flags[b, 1] or flags[b, 2] or flags[b, 3]
        terms[b, 4] = -weights[4] if flags[b, 4] else 0.0
        reward[b] = terms[b, 0] + terms[b, 1] + terms[b, 2] + terms[b, 4]
        success[b] = False
        terminated[b] = flags[b, 4]
        candidates += flags[b, 0]
        diverged += flags[b, 3]
    return candidates, diverged


class CrawlerStepTask(BatchTask):
    """Scenario draws, observation, reward and termination of ``B`` crawlers, batch-first, on one
    ``BatchSimulator(B)``. Used by ``CrawlerStepEnv`` (B = 1) and ``CrawlerStepVectorEnv`` (B = num_envs). The
    state copies and infos are ``BatchTask``'s, the domain randomization ``RandomizedTaskMixin``'s (both shared
    with the terrain envs' ``TerrainTask``)."""

    #: The task's own per-crawler bookkeeping: CG at the last step (reward), CG x at the start (backing away),
    #: scenario, last action and command, randomization draws, latency, per-crawler max speed and body offset,
    #: actions waiting in the latency queue (the physics is ``BatchTask.SIM_STATE``).
    TASK_STATE = ("prev", "x_start", "scenario", "_act", "_cmd", *BatchTask.RANDOMIZATION_STATE)
    keys = SCENARIO_KEYS

    def __init__(self, num: int, config: CrawlerStepConfig) -> None:
        sim = BatchSimulator(int(num), config.params, smooth_step_corners=config.smooth_step_corners)
        super().__init__(num, config, sim, len(OBS_NAMES))
        p = config.params
        self.wheels = np.ascontiguousarray(np.array(wheels(p.geometry), dtype=np.float64))
        # The front-most orbit point in the body frame: the start gap is measured from it (as ``simulate`` does).
        self.front_body = float(self.sim.orbit.table[:, 0].max())
        # Scenario per crawler, columns SCENARIO_KEYS (SC_HEIGHT, ...).
        self.scenario = np.zeros((self.num, len(SCENARIO_KEYS)))
        # The step's reused result buffers (``step`` returns them).
        self._terms = np.zeros((self.num, len(REWARD_TERMS)))
        self._flags = np.zeros((self.num, 5), dtype=np.bool_)
        self._reward = np.zeros(self.num)
        self._success = np.zeros(self.num, dtype=np.bool_)
        self._terminated = np.zeros(self.num, dtype=np.bool_)  # success or failure
        # Domain randomization (draws, latency queue, per-crawler physics): RandomizedTaskMixin. Sensor noise std
        # per component: the scalar obs_noise (all but the command) and the per-component one, in quadrature;
        # with only obs_noise the noise is normal(0, obs_noise) per component (_add_noise), the recorded draws.
        rnd = config.randomization
        self._init_randomization(rnd, self.max_speed, OBS_NAMES, config.obs_noise * OBS_NOISY)
        self._noise_legacy = not rnd.noise_std.any()
        self._true = np.zeros((self.num, len(PRIVILEGED_STATE)))  # the true state of the last observe

    # ------------------------------------------------------------------------------------------------ reset
    def draw(self, rng: np.random.Generator, options: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """One episode's scenario row (columns ``SCENARIO_KEYS``) and randomization row (columns ``DRAW_ORDER``)
        from ``rng``, drawn in this order: step height, step mu_d, ground mu_d, start gap, then (only if the
        randomization is enabled) ``draw_randomization``'s draws. Every draw happens even where ``options``
        (already parsed) fix the value, so the generator advances alike."""
        c = self.config
        h = rng.uniform(*c.step_height_range)
        mu_step = rng.uniform(*c.step_mu_d_range)
        mu_ground = rng.uniform(*c.ground_mu_d_range)
        gap = rng.uniform(*c.start_gap_range)
        step = options.get("step_friction") or Friction(MU_S_PER_MU_D * mu_step, mu_step)
        ground = options.get("ground_friction") or Friction(MU_S_PER_MU_D * mu_ground, mu_ground)
        row = np.empty(len(SCENARIO_KEYS))
        row[SC_HEIGHT] = options.get("step_height", h)
        row[SC_STEP_MU_S], row[SC_STEP_MU_D] = step.mu_s, step.mu_d
        row[SC_GROUND_MU_S], row[SC_GROUND_MU_D] = ground.mu_s, ground.mu_d
        row[SC_GAP] = options.get("start_gap", gap)
        return row, self._draw_randomization(rng, options)

    def reset(self, ids: np.ndarray, rows: np.ndarray, draws: np.ndarray | None = None) -> None:
        """Place crawlers ``ids`` at rest before their scenarios ``rows`` (len(ids), len(SCENARIO_KEYS)), with the
        randomization ``draws`` (len(ids), len(DRAW_ORDER); default nominal) applied."""
        sim = self.sim
        ids = np.asarray(ids, dtype=int).reshape(-1)
        rows = np.asarray(rows, dtype=float)
        if rows.shape != (len(ids), len(SCENARIO_KEYS)):
            raise ValueError(f"reset: rows must have the shape ({len(ids)}, {len(SCENARIO_KEYS)}), got {rows.shape}")
        # The frictions as ``BatchSimulator.set_friction`` writes them (ground; step top and face alike), for all
        # rows at once: ``place`` below packs the step terrains of ``ids`` from them (one packing, not one per row
        # and then another). Validated as ``set_friction`` does; the per-row message only where a pair is bad.
        if not _write_frictions(rows, ids, sim.fric):
            sim._ids(ids)  # raises for an id out of range, as set_friction does
            pairs = rows[:, _FRICTION_COLUMNS]
            for ground, step in pairs[:, :2]:
                Friction.coerce(ground, "ground_friction")
                Friction.coerce(step, "step_friction")
            sim.fric[ids] = pairs
        if draws is not None:
            self._apply_draws(ids, np.asarray(draws, dtype=float))
        # The start gap is measured from the belt's front-most point: the nominal one, shifted by the body offset.
        front = self.front_body + self.offset[ids, 0]
        sim.place(step_x=front + rows[:, SC_GAP], step_height=rows[:, SC_HEIGHT], idx=ids, x0=0.0)
        self._reset_randomization(ids)
        _start_episodes(ids, rows, sim.state, self._act, self._cmd, self.scenario, self.x_start, self.prev)

    # ---------------------------------------------------------------------------------------- observation
    def observe(self, rngs: Sequence[np.random.Generator] | None = None, ids: np.ndarray | None = None) -> np.ndarray:
        """(B, 9) float32 observations, or (len(ids), 9) of crawlers ``ids``; ``rngs[j]`` draws the sensor noise
        of the j-th returned row (needed if ``noisy``: 9 normals per row, one per component). The episode's bias
        is added too; both before the clip to the observation bounds. With ``privileged_obs`` the
        ``PRIVILEGED_OBS_NAMES`` columns follow (``privileged``)."""
        if self.config.privileged_obs:
            sensed = self._observe_sensors(rngs, ids)  # fills self._raw with the true state first
            return np.concatenate([sensed, self.privileged(ids)], axis=1)
        return self._observe_sensors(rngs, ids)

    def privileged(self, ids: np.ndarray | None = None) -> np.ndarray:
        """(B, len(PRIVILEGED_OBS_NAMES)) float32 privileged columns (or of crawlers ``ids``), from the true state
        of the last ``observe`` (``_raw`` before the sensor errors) and the episode's draws, queue and scenario."""
        sel = slice(None) if ids is None else ids
        frictions = self.scenario[sel][:, _FRICTION_SCENARIO]
        return privileged_columns(
            self._true[sel], self.draws[sel], self._queue[sel], frictions, PRIVILEGED_LOW, PRIVILEGED_HIGH
        )

    def _observe_sensors(self, rngs: Sequence[np.random.Generator] | None, ids: np.ndarray | None) -> np.ndarray:
        sim = self.sim
        if ids is None and not self.noisy and not self.randomized and not self.config.privileged_obs:  # one call
            out = np.empty(self._raw.shape, dtype=np.float32)
            _observe_clip32(
                sim.state,
                sim.belt,
                self._cmd,
                sim.scen,
                self.wheels,
                self.offset,
                1.0 / self.max_speed,
                self._raw,
                OBS_LOW,
                OBS_HIGH,
                out,
            )
            return out
        # sim.scen: the simulator's step face x and height (the task's own per-episode values are ``scenario``)
        _observe(sim.state, sim.belt, self._cmd, sim.scen, self.wheels, self.offset, 1.0 / self.max_speed, self._raw)
        if self.config.privileged_obs:
            self._true = self._raw[:, TRUE_COLUMNS]  # before the sensor errors, which ``ids is None`` adds in place
        raw = self._raw if ids is None else self._raw[ids]
        self._sensor_errors(raw, rngs, ids)
        out = np.empty(raw.shape, dtype=np.float32)
        _clip32(raw, OBS_LOW, OBS_HIGH, out)
        return out

    def _add_noise(self, raw: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        if self._noise_legacy:  # the scalar obs_noise alone: exactly the draws of CrawlerStep-v0
            sigma = self.config.obs_noise
            for j, rng in enumerate(rngs):
                raw[j] += rng.normal(0.0, sigma, size=raw.shape[1]) * OBS_NOISY
        else:
            super()._add_noise(raw, rngs)

    # ----------------------------------------------------------------------------------------------- step
    def step(
        self, act: np.ndarray, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Apply the clipped normalised commands ``act`` (B,), advance ``frame_skip`` substeps.

        ``active`` (B,) bool, default all: rows that are not active (a vector env's sub-envs waiting for their
        next-step autoreset, which then overwrites their state) get zero reward, terms and flags and no warning.
        Returns reward (B,), terminated (B,), success (B,), terms (B, 5) as in ``REWARD_TERMS`` and flags
        (B, 3) as in ``FAIL_FLAGS`` (reused buffers: copy what you keep)."""
        sim = self.sim
        c = self.config
        # Validated and clipped by check_action, so the command is within each crawler's max_speed (a fraction of
        # it: what set_command checks); for the nominal crawler the same product as the observed command.
        _command(act, self._actuate(act), self.max_speed, self.umax, self._act, self._cmd, sim.belt)
        sim.advance(c.frame_skip, check=False)  # a diverged crawler fails its episode instead of raising
        terms, flags, reward = self._terms, self._flags, self._reward
        success, terminated = self._success, self._terminated
        candidates, diverged = _assess(
            sim.state,
            sim.scen,
            sim.status,
            self.wheels,
            self.offset,
            self._act,
            self.prev,
            self.x_start,
            self._weights,
            self._max_pitch,
            c.max_backoff,
            terms,
            flags,
            reward,
            success,
            terminated,
        )
        if active is not None:
            idle = ~active
            terms[idle] = 0.0
            flags[idle] = False
            reward[idle] = 0.0
            terminated[idle] = False
        # The climb criterion (``BatchSimulator.climbed``) is costly: only on the rows where the whole belt may be
        # past the face, the same test row by row.
        sel = np.flatnonzero(flags[:, 0]) if candidates else ()
        if len(sel):
            success[sel] = sim.climbed(idx=sel)
            if success.any():
                flags[success, 4] = False  # success wins over a simultaneous failure
                terms[success, 3] = c.success_reward
                terms[success, 4] = 0.0
                reward[success] = terms[success, :4].sum(axis=1)
                terminated[success] = True
        if diverged and flags[:, 3].any():
            bad = np.flatnonzero(flags[:, 3]).tolist()
            gym.logger.warn(
                f"CrawlerStep: diverged (non-finite physics state or impossible energy) in batch entries {bad}; "
                "ending their episodes"
            )
        return reward, terminated, success, terms, flags[:, 1:4]
