"""The batch-first task behind ``CrawlerStairs-v0`` and ``CrawlerTerrain-v0`` (see ``crawler_terrain.py``): its
config, spaces, reset options and ``TerrainTask``.

``TerrainTask(num, config)`` owns one ``BatchSimulator(num)`` whose crawlers each drive on their own
``crawler_gym.physics.terrain.Terrain`` (``BatchSimulator.set_terrain``): a flight of stairs (``kind="stairs"``)
or a seeded procedural course (``kind="course"``). Scenario draws, observation (proprioception plus a forward
height scan), reward terms and episode ends are written once for the batch; the single env is its batch of one and
the vector env its batch of ``num_envs``. The curriculum (``curriculum.py``) sets each crawler's level before its
reset; the level picks the episode's difficulty. What the step task shares with this one is ``BatchTask``'s
(``task.py``: bookkeeping, state copies, infos) and ``RandomizedTaskMixin``'s (the domain randomization,
``randomization=``); ``get_state`` / ``set_state`` add the crawlers' terrains.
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

from ..physics import DEFAULT_PARAMS, BatchSimulator, CrawlerParams
from ..physics import terrain as terrain_mod
from ..physics.parameters import check_range
from ..physics.simulator import climb_criterion
from ..physics.terrain import CELL_WIDTH, S_AX, S_AZ, S_BX, S_BZ, Terrain
from ..protocol import START_GAP_RANGE
from .config import REWARD_TERMS, EnvConfigMixin, EpisodeRules, coerce_dataclass, range_pair
from .randomization import TERRAIN_OBS_NAMES, TerrainDomainRandomization, parse_draw_option
from .task import BatchTask

# The reward terms, their weights, the failure flags and the episode ends are the step task's (REWARD_TERMS,
# REWARD_WEIGHTS, FAIL_FLAGS and EpisodeRules' fields, config.py).

#: The tasks of ``TerrainTaskConfig.kind``.
KINDS = ("stairs", "course")
#: The registered time limits of ``CrawlerStairs-v0`` (``"stairs"``) and ``CrawlerTerrain-v0`` (``"course"``)
#: [steps]: 40 s, the 0.12 m/s baseline needs ~30 s for 5 long steps; 60 s, 6 m at 0.12 m/s is 50 s.
TERRAIN_MAX_EPISODE_STEPS_BY_KIND = {"stairs": 2000, "course": 3000}
#: Per-episode values (reset ``info`` and every step's ``info``), by kind. ``level``: the curriculum level.
SCENARIO_KEYS = {
    "stairs": ("n_steps", "rise", "run", "start_gap", "level"),
    "course": ("course_seed", "difficulty", "goal_x", "level"),
}
#: Proprioceptive components (the step env's indices 0-5, then the CG height above the terrain under it), named as
#: the step env names them; the scan's samples are all ``"height_scan"`` (``randomization.TERRAIN_OBS_NAMES``).
PROPRIO_NAMES = TERRAIN_OBS_NAMES[:7]
PROPRIO_LOW = np.array([-math.pi, -10.0, -2.0, -2.0, -1.0, -1.0, 0.0])
PROPRIO_HIGH = np.array([math.pi, 10.0, 2.0, 2.0, 1.0, 1.0, 1.0])
PROPRIO_NOISY = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0])
#: Height-scan readings are clipped to +/- this [m] (a 1.5 m scan over 30 deg slopes spans < 0.9 m).
SCAN_LIMIT = 1.5
#: Edge contact slots per crawler of the terrain tasks (``BatchSimulator(edge_slots=...)``; the step task keeps
#: the simulator's default ``physics.simulator.EDGE_SLOTS``): one per convex corner the belt can touch at once; a
#: 0.25 m stair run puts 3 under the 0.66 m belt, a course's ditch and step corners up to 4: 6 leaves margin (an
#: overflow ends the episode as diverged).
TERRAIN_EDGE_SLOTS = 6
#: Where the crawler's CG starts [m] and where the stairs' or course's first feature is measured from.
START_X = 0.0
STAIRS_N_LIMITS = (1, 20)
#: Every drawn name of the domain randomization (``rand_<name>`` infos; each also a reset option).
DRAW_ORDER = TerrainDomainRandomization().draw_order
RESET_OPTIONS = {
    "stairs": ("n_steps", "rise", "run", "start_gap", "level", *DRAW_ORDER),
    "course": ("course_seed", "difficulty", "level", *DRAW_ORDER),
}


@dataclass(frozen=True)
class TerrainTaskConfig(EpisodeRules, EnvConfigMixin):
    """The validated constructor arguments of the terrain envs (one home of their defaults; see the Arguments table
    of ``crawler_terrain.py``). ``kind`` selects the task; the other kind's fields are ignored."""

    kind: str = "stairs"
    frame_skip: int = 20
    # Stairs (rise 0.10-0.20 m: building codes allow ~0.18-0.20 m at most; run from ~0.25 m).
    n_steps_range: tuple[int, int] = (3, 5)
    rise_range: tuple[float, float] = (0.10, 0.20)
    run_range: tuple[float, float] = (0.25, 0.45)
    start_gap_range: tuple[float, float] = START_GAP_RANGE
    # Course.
    difficulty: float | None = None  # None: drawn uniformly in difficulty_range (or set by the curriculum level)
    difficulty_range: tuple[float, float] = (0.0, 1.0)
    course_length: float = 5.0
    course_start: float = 1.0
    course_scale: str = "standard"  # terrain.COURSE_SCALES: "standard" (CrawlerTerrain-v0) or "extended" (-v1)
    # Curriculum (curriculum.py): levels 0 .. n_levels - 1 map linearly onto rise_range / difficulty_range.
    curriculum: bool = False
    n_levels: int = 10
    max_init_level: int = 0
    # Observation.
    scan_points: int = 16
    scan_start: float = 0.1
    scan_length: float = 1.4
    scan_noise: float = 0.0
    obs_noise: float = 0.0
    params: CrawlerParams = field(default=DEFAULT_PARAMS)
    # Rewards and episode ends: EpisodeRules' fields (the step env's rules: 80 deg tip-over, 0.3 m back-off).
    # Domain randomization (randomization.py, the step env's): off by default.
    randomization: TerrainDomainRandomization = field(default_factory=TerrainDomainRandomization)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        for name, lo, hi in (("frame_skip", 1, 10_000), ("n_levels", 2, 1000), ("scan_points", 1, 256)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                raise ValueError(f"{name} must be an int in [{lo}, {hi}], got {v!r}")
            object.__setattr__(self, name, int(v))
        mil = self.max_init_level
        if isinstance(mil, bool) or not isinstance(mil, (int, np.integer)) or not 0 <= mil < self.n_levels:
            raise ValueError(f"max_init_level must be an int in [0, n_levels - 1 = {self.n_levels - 1}], got {mil!r}")
        object.__setattr__(self, "max_init_level", int(mil))
        try:
            n_lo, n_hi = (v for v in self.n_steps_range)
        except (TypeError, ValueError):
            raise ValueError(f"n_steps_range must be an (int, int) pair, got {self.n_steps_range!r}") from None
        for v in (n_lo, n_hi):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"n_steps_range must be an (int, int) pair, got {self.n_steps_range!r}")
        if not STAIRS_N_LIMITS[0] <= n_lo <= n_hi <= STAIRS_N_LIMITS[1]:
            raise ValueError(
                f"n_steps_range must satisfy {STAIRS_N_LIMITS[0]} <= low <= high <= {STAIRS_N_LIMITS[1]}, "
                f"got {self.n_steps_range!r}"
            )
        object.__setattr__(self, "n_steps_range", (int(n_lo), int(n_hi)))
        for name, limits in (
            ("rise_range", (0.001, 0.5)),
            ("run_range", (0.05, 5.0)),
            ("start_gap_range", (0.0, 1.0)),
            ("difficulty_range", (0.0, 1.0)),
        ):
            object.__setattr__(self, name, range_pair(name, getattr(self, name), limits))
        if self.difficulty is not None:
            object.__setattr__(self, "difficulty", check_range("difficulty", self.difficulty, 0.0, 1.0))
        object.__setattr__(self, "course_length", check_range("course_length", self.course_length, 1.0, 100.0))
        object.__setattr__(self, "course_start", check_range("course_start", self.course_start, 0.5, 10.0))
        if self.course_scale not in terrain_mod.COURSE_SCALES:
            scales = list(terrain_mod.COURSE_SCALES)
            raise ValueError(f"course_scale must be one of {scales}, got {self.course_scale!r}")
        object.__setattr__(self, "scan_start", check_range("scan_start", self.scan_start, -1.0, 2.0))
        object.__setattr__(self, "scan_length", check_range("scan_length", self.scan_length, 0.0, 3.0))
        for name in ("scan_noise", "obs_noise"):
            object.__setattr__(self, name, check_range(name, getattr(self, name), 0.0, 10.0))
        if not isinstance(self.curriculum, (bool, np.bool_)):
            raise ValueError(f"curriculum must be a bool, got {self.curriculum!r}")
        self._check_episode_rules()
        if self.params is None:
            object.__setattr__(self, "params", DEFAULT_PARAMS)
        object.__setattr__(self, "params", coerce_dataclass(self.params, CrawlerParams, "params"))
        object.__setattr__(self, "randomization", TerrainDomainRandomization.coerce(self.randomization))

    @property
    def obs_size(self) -> int:
        return len(PROPRIO_NAMES) + self.scan_points

    def level_value(self, level: int | np.ndarray) -> np.ndarray:
        """The curriculum level's fraction in [0, 1] (level / (n_levels - 1))."""
        return np.asarray(level, dtype=float) / (self.n_levels - 1)


def make_spaces(config: TerrainTaskConfig) -> tuple[spaces.Box, spaces.Box]:
    """The single env's (observation_space, action_space)."""
    k = config.scan_points
    low = np.concatenate([PROPRIO_LOW, np.full(k, -SCAN_LIMIT)]).astype(np.float32)
    high = np.concatenate([PROPRIO_HIGH, np.full(k, SCAN_LIMIT)]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32), spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


def parse_options(options: Mapping[str, Any] | None, config: TerrainTaskConfig) -> dict[str, Any]:
    """Validated reset options of ``config.kind`` (one-line ``ValueError`` naming an unknown key or a bad value)."""
    if options is None:
        return {}
    allowed = RESET_OPTIONS[config.kind]
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict with keys from {allowed}, got {options!r}")
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key not in allowed:
            raise ValueError(f"unknown reset option {key!r} for kind {config.kind!r}; allowed: {', '.join(allowed)}")
        if key in DRAW_ORDER:
            out[key] = parse_draw_option(key, value)
        elif key in ("n_steps", "level", "course_seed"):
            hi = {"n_steps": STAIRS_N_LIMITS[1], "level": config.n_levels - 1, "course_seed": 2**31 - 1}[key]
            lo = 1 if key == "n_steps" else 0
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
                raise ValueError(f"options['{key}'] must be an int in [{lo}, {hi}], got {value!r}")
            out[key] = int(value)
        else:
            limits = {"rise": (0.001, 0.5), "run": (0.05, 5.0), "start_gap": (0.0, 1.0), "difficulty": (0.0, 1.0)}[key]
            out[key] = check_range(f"options['{key}']", value, *limits)
    return out


# ------------------------------------------------------------------------------------------ compiled helpers
@nb.njit(cache=True)
def terrain_heights(segs, nseg, cells, ncell, x0, xs, out):
    """``out[b, k]``: height of crawler ``b``'s packed terrain at ``xs[b, k]`` (at a vertical face: the height just
    beyond it), through the cell index (``terrain.segment_window``), as ``Terrain.height`` computes it."""
    for b in range(xs.shape[0]):
        sg = segs[b]
        for k in range(xs.shape[1]):
            x = xs[b, k]
            c = int(math.floor((x - x0[b]) / CELL_WIDTH))
            if c < 0:
                lo = 0
            elif c >= ncell[b]:
                lo = cells[b, ncell[b] - 1]
            else:
                lo = cells[b, c]
            while lo > 0 and sg[lo, S_AX] > x:
                lo -= 1
            while lo < nseg[b] - 1 and sg[lo, S_BX] < x:
                lo += 1
            z = sg[lo, S_BZ]
            s = lo
            while s < nseg[b]:  # the last segment that starts at or before x (vertical faces: the far side)
                if sg[s, S_AX] > x:
                    break
                ax, bx = sg[s, S_AX], sg[s, S_BX]
                if bx > ax:
                    f = min(max((x - ax) / (bx - ax), 0.0), 1.0)
                    z = sg[s, S_AZ] + f * (sg[s, S_BZ] - sg[s, S_AZ])
                else:
                    z = sg[s, S_BZ]
                s += 1
            out[b, k] = z


@nb.njit(cache=True)
def _observe(state, belt, cmd, inv_umax, ground, scan, obs):
    """Raw (B, 7 + K) observations: proprioception, CG height above ``ground`` (B,), then ``scan`` (B, K) terrain
    heights minus the CG height."""
    k = scan.shape[1]
    for b in range(state.shape[0]):
        z, th, vx, vz = state[b, 1], state[b, 2], state[b, 3], state[b, 4]
        c, s = math.cos(th), math.sin(th)
        obs[b, 0] = th
        obs[b, 1] = state[b, 5]
        obs[b, 2] = c * vx + s * vz
        obs[b, 3] = -s * vx + c * vz
        obs[b, 4] = cmd[b] * inv_umax
        obs[b, 5] = belt[b, 1] * inv_umax
        obs[b, 6] = z - ground[b]
        for j in range(k):
            obs[b, 7 + j] = scan[b, j] - z


class TerrainTask(BatchTask):
    """``num`` crawlers on their own terrains, batch-first; see the module docstring. The state copies and infos
    are ``BatchTask``'s, the domain randomization ``RandomizedTaskMixin``'s (both shared with the step env's
    ``CrawlerStepTask``); a crawler's terrain is the ``terrains`` entry of ``get_state``."""

    #: The task's per-crawler bookkeeping: CG at the last step, CG x at the start, scenario, curriculum level,
    #: goal, last action and command, the randomization's arrays, the body-frame outline of the climb criterion
    #: (the physics is ``BatchTask.SIM_STATE``).
    TASK_STATE = (
        "prev",
        "x_start",
        "scenario",
        "levels",
        "goal",
        "_act",
        "_cmd",
        *BatchTask.RANDOMIZATION_STATE,
        "_outline",
    )
    INT_KEYS = ("n_steps", "course_seed", "level")

    def __init__(self, num: int, config: TerrainTaskConfig) -> None:
        c = config
        sim = BatchSimulator(int(num), c.params, edge_slots=TERRAIN_EDGE_SLOTS)
        super().__init__(num, c, sim, c.obs_size)
        self.keys = SCENARIO_KEYS[c.kind]
        self.scenario = np.zeros((self.num, len(self.keys)))
        self.levels = np.zeros(self.num, dtype=np.int64)
        self.terrains: list[terrain_mod.Terrain | None] = [None] * self.num
        # Stairs: (x of the last face, top height) for the success test; course: goal x.
        self.goal = np.zeros((self.num, 2))
        self.scan_offsets = c.scan_start + np.linspace(0.0, c.scan_length, c.scan_points)
        self._xs = np.zeros((self.num, c.scan_points + 1))
        self._h = np.zeros((self.num, c.scan_points + 1))
        low, high = make_spaces(c)[0].low, make_spaces(c)[0].high
        self._low, self._high = low.astype(np.float64), high.astype(np.float64)
        # Sensor noise std per column: the scalar obs_noise / scan_noise and the randomization's per-component std
        # in quadrature (RandomizedTaskMixin: also the draws, the latency queue and the per-crawler physics).
        base_noise = np.concatenate([PROPRIO_NOISY * c.obs_noise, np.full(c.scan_points, c.scan_noise)])
        components = (*PROPRIO_NAMES, *("height_scan",) * c.scan_points)
        self._init_randomization(c.randomization, self.max_speed, components, base_noise)
        # Front-most belt point ahead of the CG at rest on flat ground [m] (the stairs' start gap is measured from it).
        probe = BatchSimulator(1, c.params)
        probe.place(step_x=100.0, step_height=0.0)
        self.front = float(probe.outline_world(256)[0, :, 0].max() - probe.state[0, 0])
        self._outline = self.sim.climb_outline()

    # ------------------------------------------------------------------------------------------ scenario
    def draw(self, rng: np.random.Generator, opts: Mapping[str, Any], level: int) -> tuple[np.ndarray, np.ndarray]:
        """One episode's scenario row (``self.keys`` order) and randomization row (columns ``DRAW_ORDER``) from
        ``rng``: the scenario, then (only if the randomization is enabled) ``draw_randomization``'s draws. The draws
        happen always, in the same order, so options and the curriculum do not shift later draws. With the
        curriculum on, the level fixes the rise (stairs) or the difficulty (course); options override both."""
        c = self.config
        level = int(opts.get("level", level))
        frac = float(c.level_value(level))
        if c.kind == "stairs":
            n = int(rng.integers(c.n_steps_range[0], c.n_steps_range[1] + 1))
            rise = rng.uniform(*c.rise_range)
            run = rng.uniform(*c.run_range)
            gap = rng.uniform(*c.start_gap_range)
            if c.curriculum:
                rise = c.rise_range[0] + frac * (c.rise_range[1] - c.rise_range[0])
            n = opts.get("n_steps", n)
            rise, run, gap = opts.get("rise", rise), opts.get("run", run), opts.get("start_gap", gap)
            return np.array([n, rise, run, gap, level], dtype=float), self._draw_randomization(rng, opts)
        seed = int(rng.integers(0, 2**31 - 1))
        d = rng.uniform(*c.difficulty_range)
        if c.curriculum:
            d = c.difficulty_range[0] + frac * (c.difficulty_range[1] - c.difficulty_range[0])
        elif c.difficulty is not None:
            d = c.difficulty
        seed, d = opts.get("course_seed", seed), opts.get("difficulty", d)
        row = np.array([seed, d, c.course_start + c.course_length, level], dtype=float)
        return row, self._draw_randomization(rng, opts)

    def build_terrain(self, row: np.ndarray, front: float | None = None) -> terrain_mod.Terrain:
        """The terrain of scenario ``row``; ``front``: the crawler's front-most belt point ahead of its CG at rest
        [m] (the stairs' start gap is measured from it; default: the nominal crawler's)."""
        c = self.config
        if c.kind == "stairs":
            n, rise, run, gap = int(row[0]), float(row[1]), float(row[2]), float(row[3])
            return terrain_mod.stairs(START_X + (self.front if front is None else front) + gap, n, rise, run)
        return terrain_mod.procedural_course(
            int(row[0]), float(row[1]), c.course_length, start=c.course_start, scale=c.course_scale
        )

    def _fronts(self, ids: np.ndarray) -> np.ndarray:
        """(len(ids),) front-most belt point ahead of the CG at rest on flat ground [m]: ``self.front`` for nominal
        crawlers, else the same read-out (the 256-point outline of ``outline_world``) at each one's own rest pose
        and body offset (a CG offset moves the belt and tilts the rest pose)."""
        front = np.full(len(ids), self.front)
        odd = self._custom[ids]
        if odd.any():
            sel = ids[odd]
            table = self.sim.orbit.table
            body = table[:: max(1, (table.shape[0] - 1) // 256), :2][None] + self.offset[sel, None]
            pitch = self.sim.rest_pose(sel)[:, 1:2]
            front[odd] = (np.cos(pitch) * body[..., 0] - np.sin(pitch) * body[..., 1]).max(axis=1)
        return front

    def reset(self, ids: np.ndarray, rows: np.ndarray, draws: np.ndarray | None = None) -> None:
        """Start crawlers ``ids`` at rest on their new terrains (``rows``, ``draws``: ``draw`` results; no
        ``draws``: the crawlers keep their physics)."""
        ids = np.asarray(ids, dtype=int)
        if draws is not None:
            changed = self._apply_draws(ids, np.asarray(draws, dtype=float))
            if len(changed):  # the climb criterion tests this crawler's own (shifted) belt outline
                self._outline[changed] = self.sim.climb_outline()[changed]
        fronts = self._fronts(ids)
        terrains = [self.build_terrain(r, f) for r, f in zip(rows, fronts, strict=True)]
        self.sim.set_terrain(terrains, ids)
        self.sim.place(None, None, idx=ids, x0=START_X, keep_terrain=True)
        self.scenario[ids] = rows
        self.levels[ids] = rows[:, -1].astype(np.int64)
        for i, t in zip(ids, terrains, strict=True):
            self.terrains[int(i)] = t
        if self.config.kind == "stairs":
            n, rise, run, gap = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
            self.goal[ids, 0] = START_X + fronts + gap + (n - 1) * run
            self.goal[ids, 1] = n * rise
        else:
            self.goal[ids, 0] = rows[:, 2]
        self.x_start[ids] = self.sim.state[ids, 0]
        self.prev[ids] = self.sim.state[ids, :2]
        self._act[ids] = 0.0
        self._cmd[ids] = 0.0
        self._reset_randomization(ids)

    # ---------------------------------------------------------------------------------------------- state
    def get_state(self, ids: np.ndarray | None = None) -> dict[str, Any]:
        """Copies of the per-crawler state of crawlers ``ids`` (default all), rows in that order: the arrays of
        ``SIM_STATE`` (``"sim.<name>"``) and ``TASK_STATE`` (``BatchTask.get_state``), and ``"terrains"``: the list
        of their ``Terrain`` objects (immutable: shared, not copied)."""
        out = super().get_state(ids)
        sel = range(self.num) if ids is None else np.asarray(ids, dtype=int).reshape(-1)
        out["terrains"] = [self.terrains[int(i)] for i in sel]
        return out

    def set_state(self, state: Mapping[str, Any], ids: np.ndarray | None = None) -> None:
        """Write a ``get_state`` result into crawlers ``ids`` (default all); a state of one row is broadcast. A
        crawler whose terrain is not the state's gets it (``BatchSimulator.set_terrain``) and then the state's
        contact slots (the edge contacts' corners, stick / slip states and displacements)."""
        ids = np.arange(self.num) if ids is None else np.asarray(ids, dtype=int).reshape(-1)
        ters = state.get("terrains") if isinstance(state, Mapping) else None
        if (
            not isinstance(ters, (list, tuple))
            or len(ters) not in (1, len(ids))
            or not all(isinstance(t, Terrain) for t in ters)
        ):
            raise ValueError(
                f"state['task']['terrains'] must be a list of {len(ids)} (or 1) Terrain objects, "
                f"got {type(ters).__name__}"
            )
        ters = list(ters) * len(ids) if len(ters) == 1 else list(ters)
        super().set_state({k: v for k, v in state.items() if k != "terrains"}, ids)
        sim = self.sim
        new = [j for j, i in enumerate(ids) if sim.terrains[int(i)] is not ters[j]]
        if new:  # set_terrain frees the contact slots: restore them (already validated and written above)
            rows = ids[new]
            slots = {k: getattr(sim, k)[rows].copy() for k in ("xi", "contact", "edge_corner")}
            sim.set_terrain([ters[j] for j in new], rows)
            for k, v in slots.items():
                getattr(sim, k)[rows] = v
        for j, i in enumerate(ids):
            self.terrains[int(i)] = ters[j]

    # -------------------------------------------------------------------------------------- observation
    def observe(self, rngs: Sequence[np.random.Generator] | None = None, ids: np.ndarray | None = None) -> np.ndarray:
        """(B, 7 + scan_points) float32 observations, or (len(ids), ...) of crawlers ``ids``; ``rngs[j]`` draws the
        sensor noise of the j-th returned row (needed if ``noisy``). The episode's bias is added too; both before
        the clip to the observation bounds. The scan reads the simulator's packed terrains (``sim.tb``)."""
        sim = self.sim
        tb = sim.tb
        self._xs[:, 0] = sim.state[:, 0]
        self._xs[:, 1:] = sim.state[:, :1] + self.scan_offsets
        terrain_heights(tb.segs, tb.nseg, tb.cells, tb.ncell, tb.x0, self._xs, self._h)
        _observe(sim.state, sim.belt, self._cmd, 1.0 / self.max_speed, self._h[:, 0], self._h[:, 1:], self._raw)
        raw = self._raw if ids is None else self._raw[ids]
        self._sensor_errors(raw, rngs, ids)  # noise (rngs[j] draws row j's) and the episode's bias
        return np.clip(raw, self._low, self._high).astype(np.float32)

    # ----------------------------------------------------------------------------------------------- step
    def step(
        self, act: np.ndarray, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Apply the clipped normalised commands ``act`` (B,) and advance ``frame_skip`` substeps. Returns reward,
        terminated, success, terms (B, 5) as ``REWARD_TERMS``, flags (B, 3) as ``FAIL_FLAGS``; ``active`` as in
        ``CrawlerStepTask.step`` (inactive rows: zero terms and flags, no success)."""
        sim, c = self.sim, self.config
        self._act[:] = act
        self._cmd[:] = self._act * self.max_speed
        # The latency queue; the command is a fraction of each crawler's own max speed (as in CrawlerStep-v0).
        sim.belt[:, 2] = self._actuate(self._act) * self.umax
        sim.advance(c.frame_skip, check=False)  # a diverged crawler fails its episode instead of raising
        st = sim.state
        x, z, th = st[:, 0], st[:, 1], st[:, 2]
        w = self._weights
        terms = np.zeros((self.num, len(REWARD_TERMS)))
        terms[:, 0] = w[0] * (x - self.prev[:, 0])
        terms[:, 1] = w[1] * (z - self.prev[:, 1])
        terms[:, 2] = -w[2] * self._act**2
        self.prev[:, 0], self.prev[:, 1] = x, z
        diverged = sim.status != 0
        tipped = (np.abs(th) > self._max_pitch) & ~diverged
        backed = (x < self.x_start - c.max_backoff) & ~diverged
        flags = np.stack([tipped, backed, diverged], axis=1)
        if c.kind == "stairs":
            success = np.zeros(self.num, dtype=bool)
            near = (x > self.goal[:, 0]) & ~diverged  # the CG past the last face: only then the costly test
            if near.any():
                sel = np.flatnonzero(near)
                success[sel] = climb_criterion(
                    self._outline[sel],
                    x[sel],
                    z[sel],
                    th[sel],
                    st[sel, 4],
                    st[sel, 5],
                    self.goal[sel, 0],
                    self.goal[sel, 1],
                )
        else:
            success = (x >= self.goal[:, 0]) & ~diverged
        failed = flags.any(axis=1) & ~success
        terms[:, 3] = np.where(success, c.success_reward, 0.0)
        terms[:, 4] = np.where(failed, -c.failure_penalty, 0.0)
        if active is not None:
            idle = ~active
            terms[idle] = 0.0
            flags[idle] = False
            success = success & active
            failed = failed & active
        if diverged.any():
            bad = np.flatnonzero(diverged if active is None else diverged & active).tolist()
            if bad:
                gym.logger.warn(
                    f"TerrainTask: diverged (non-finite, impossible energy or out of edge slots) in batch entries "
                    f"{bad}; ending their episodes"
                )
        return terms.sum(axis=1), success | failed, success, terms, flags
