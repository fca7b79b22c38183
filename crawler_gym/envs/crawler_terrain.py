"""CrawlerStairs-v0 and CrawlerTerrain-v0: the crawler of ``CrawlerStep-v0`` on general terrain.

## Description

The same planar tracked crawler, physics and control as ``CrawlerStep-v0`` (``crawler_gym.envs.crawler_step``),
on a terrain of its own per episode (``crawler_gym.physics.terrain``):

- ``CrawlerStairs-v0`` (``kind="stairs"``): a flight of 3-5 steps, rise 0.10-0.20 m and run (tread depth)
  0.25-0.45 m drawn per episode (building codes allow rises up to about 0.18-0.20 m and runs from about 0.25 m;
  the crawler's constant-speed limit on one step is 163 mm). Success: settled on the top landing.
- ``CrawlerTerrain-v0`` (``kind="course"``): a seeded procedural course (``terrain.procedural_course``) of
  ``course_length`` (5 m) of steps up and down, slopes up to 30 deg, ditches and friction patches at a drawn
  (uniform in ``difficulty_range``) or fixed ``difficulty``. Success: the CG reaches the goal, the course's end
  (``course_start + course_length`` = 6 m from the start); progress reward.

Both are registered from the entry points of this module with the ``kind`` keyword (as gymnasium registers
``BipedalWalkerHardcore-v3``). The task is ``TerrainTask`` (``terrain_task.py``), batch-first: this single env is
its batch of one and ``CrawlerTerrainVectorEnv`` its batch of ``num_envs`` (one physics call).

## Action Space

``Box(-1, 1, (1,), float32)``: the belt speed command as a fraction of ``max_speed`` (0.6 m/s), as in
``CrawlerStep-v0`` (finite values clipped, NaN / inf / wrong shape raise ``ValueError``).

## Observation Space

``Box(low, high, (7 + scan_points,), float32)`` (23 by default):

| Num      | Observation                                                           | Unit  | Min  | Max |
|----------|-----------------------------------------------------------------------|-------|------|-----|
| 0        | pitch (nose up positive)                                              | rad   | -pi  | pi  |
| 1        | pitch rate                                                            | rad/s | -10  | 10  |
| 2        | CG velocity along the body x axis                                     | m/s   | -2   | 2   |
| 3        | CG velocity along the body z axis                                     | m/s   | -2   | 2   |
| 4        | belt speed command / max_speed                                        | -     | -1   | 1   |
| 5        | actual belt speed / max_speed                                         | -     | -1   | 1   |
| 6        | CG height above the terrain directly below the CG                     | m     | 0    | 1   |
| 7 ...    | height scan: terrain height minus CG height at ``scan_points`` points | m     | -1.5 | 1.5 |

The scan samples are at horizontal distances ``scan_start + linspace(0, scan_length, scan_points)`` ahead of the
CG (0.1-1.5 m by default), as legged-robot envs (legged_gym ``_get_heights``) sample the terrain around the
robot; heights are the profile's (at a vertical face, the height beyond it). ``obs_noise`` adds Gaussian noise of
that std to components 0-3, 5, 6 (in their units) and ``scan_noise`` to the scan, before clipping.

## Rewards

``reward = forward + height + ctrl + success + failure`` with ``CrawlerStep-v0``'s terms and default weights, each
in ``info`` as ``reward_<term>``: ``forward`` = 10 per m of CG progress (the course's progress reward),
``height`` = 10 per m of CG height gain (on a course a drop gives it back), ``ctrl`` = -0.01 a^2,
``success`` = +10, ``failure`` = -10.

## Starting State

At rest on flat ground (each crawler's rest pose), CG at x = 0, belt stopped. Stairs: the first face lies
``start_gap`` (0.10-0.35 m) ahead of the belt's front-most point; courses start flat up to x = 1 m. Reset
options: stairs ``n_steps``, ``rise``, ``run``, ``start_gap``, ``level``; course ``course_seed``, ``difficulty``,
``level``. Unknown keys or values out of range raise ``ValueError``.

## Episode End

1. Termination (success): stairs: the whole belt beyond the last face, on the top landing, level and settled
   (the step env's climb criterion, ``climb_criterion``, at the top); course: CG x >= the goal.
2. Termination (failure): tipped (``|pitch| > 80 deg``), backed away (CG 0.3 m behind its start) or diverged
   (non-finite or impossible physics state, or more terrain corners under the belt than its ``EDGE_SLOTS``).
3. Truncation: ``max_episode_steps`` 2000 (stairs, 40 s: the 0.12 m/s baseline needs ~30 s for 5 long steps)
   or 3000 (course, 60 s: 6 m at 0.12 m/s is 50 s).

## Curriculum

``curriculum=True`` gives each (sub-)env a terrain level (``curriculum.py``): up after a success, down after a
failure or time-out, on every reset that follows an episode (autoresets included); the level fixes the stair rise
(``rise_range`` split into ``n_levels``) or the course difficulty. ``info["level"]`` reports it.

## Arguments

All keyword arguments are ``TerrainTaskConfig`` fields (one home of the defaults), plus ``render_mode``,
``width``, ``height`` (and for the vector env ``num_envs``, ``max_episode_steps``, ``autoreset_mode``).

| Parameter          | Default       | Description                                                              |
|--------------------|---------------|--------------------------------------------------------------------------|
| `kind`             | "stairs"      | "stairs" or "course" (set by the registered id)                          |
| `frame_skip`       | 20            | physics substeps (1 ms) per action                                       |
| `n_steps_range`    | (3, 5)        | number of stairs, drawn uniformly (inclusive)                            |
| `rise_range`       | (0.10, 0.20)  | stair rise draw [m]                                                      |
| `run_range`        | (0.25, 0.45)  | stair run draw [m]                                                       |
| `start_gap_range`  | (0.10, 0.35)  | gap from the belt front to the first face [m]                            |
| `difficulty`       | None          | fixed course difficulty in [0, 1]; None: drawn from `difficulty_range`   |
| `difficulty_range` | (0.0, 1.0)    | course difficulty draw                                                   |
| `course_length`    | 5.0           | course length [m] after `course_start` (1 m)                             |
| `curriculum`       | False         | terrain levels (see Curriculum), `n_levels` 10, `max_init_level` 0       |
| `scan_points`      | 16            | height-scan samples; `scan_start` 0.1 m, `scan_length` 1.4 m             |
| `scan_noise`       | 0.0           | std of the scan noise [m]; `obs_noise`: proprioception noise std         |
| reward weights     | as CrawlerStep| `forward_reward_weight`, `height_reward_weight`, `ctrl_cost_weight`, ... |
| `max_pitch_deg`    | 80            | tipping threshold [deg]; `max_backoff` 0.3 m                             |
| `params`           | DEFAULT_PARAMS| physics parameters                                                       |

```python
>>> import gymnasium as gym
>>> env = gym.make("crawler_gym:CrawlerStairs-v0")
>>> obs, info = env.reset(seed=0, options={"rise": 0.15, "n_steps": 4})
>>> envs = gym.make_vec("crawler_gym:CrawlerTerrain-v0", num_envs=64, curriculum=True)
```

## Version History

* v0: Initial version.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..physics import BatchSimulator
from .crawler_step import check_action
from .curriculum import initial_level, next_level
from .terrain_task import FAIL_FLAGS, REWARD_TERMS, TerrainTask, TerrainTaskConfig, make_spaces, parse_options

#: Registered episode limits [steps] by kind (see Episode End).
MAX_EPISODE_STEPS = {"stairs": 2000, "course": 3000}


class CrawlerTerrainEnv(gym.Env[np.ndarray, np.ndarray]):
    """One crawler on stairs or a procedural course; see the module docstring."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, *, render_mode: str | None = None, width: int = 640, height: int = 400,
                 **config: Any) -> None:  # fmt: skip
        self.config = TerrainTaskConfig.from_kwargs(config, "CrawlerTerrainEnv")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.config.render_fps}
        self.observation_space, self.action_space = make_spaces(self.config)
        self.task = TerrainTask(1, self.config)
        self.width, self.height = int(width), int(height)
        self._renderer = None
        self._last_info: dict[str, Any] = {}
        self._level: int | None = None
        self._stepped = False
        self._success = False

    @property
    def sim(self) -> BatchSimulator:
        return self.task.sim

    @property
    def dt(self) -> float:
        return self.config.control_dt

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        opts = parse_options(options, self.config)
        c = self.config
        if c.curriculum:  # the level of this episode first (it shapes the scenario)
            if self._level is None or seed is not None:
                self._level = initial_level(self.np_random, c.max_init_level)
            elif self._stepped:
                self._level = next_level(self._level, self._success, c.n_levels, self.np_random)
        row = self.task.draw(self.np_random, opts, self._level or 0)
        self.task.reset(np.zeros(1, dtype=int), row[None])
        self._level = int(row[-1]) if c.curriculum else None
        self._stepped, self._success = False, False
        obs = self.task.observe((self.np_random,) if self.task.noisy else None)[0]
        info = self.task.scenario_info(0)
        self._last_info = info
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray):
        if not self._last_info:
            raise RuntimeError("CrawlerTerrainEnv: call reset() before step()")
        act = check_action(action, (1,))
        reward, terminated, success, terms, flags = self.task.step(act)
        obs = self.task.observe((self.np_random,) if self.task.noisy else None)[0]
        info = self.task.step_info(0, success, terms, flags)
        self._stepped = True
        self._success = bool(success[0])
        self._last_info = info
        if self.render_mode == "human":
            self.render()
        return obs, float(reward[0]), bool(terminated[0]), False, info

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("You are calling render method without specifying any render mode.")
            return None
        if self._renderer is None:
            from .rendering import CrawlerRenderer

            self._renderer = CrawlerRenderer(self.width, self.height, self.render_mode, self.metadata["render_fps"])
        return self._renderer.render(self.task.sim, 0, self._last_info)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class CrawlerTerrainVectorEnv(VectorEnv):
    """``num_envs`` crawlers on their own terrains, one physics batch, with ``CrawlerStepVectorEnv``'s conventions:
    sub-env ``i`` seeded ``s + i`` follows the single env seeded ``s + i``; ``autoreset_mode`` SAME_STEP (default),
    NEXT_STEP or DISABLED with the same infos layout (``final_obs`` / ``final_info`` and masks); partial resets with
    ``reset(options={"reset_mask": mask})``; the time limit ``max_episode_steps``. With ``curriculum=True`` each
    sub-env's level moves on each of its resets after an episode (autoresets included)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, *, max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP, render_mode: str | None = None,
                 width: int = 640, height: int = 400, **config: Any) -> None:  # fmt: skip
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self.config = TerrainTaskConfig.from_kwargs(config, "CrawlerTerrainVectorEnv")
        steps = MAX_EPISODE_STEPS[self.config.kind] if max_episode_steps is None else max_episode_steps
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = ", ".join(f"{m.name} ({m.value!r})" for m in AutoresetMode)
            raise ValueError(f"autoreset_mode must be one of {allowed}, got {autoreset_mode!r}") from None
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(steps)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.config.render_fps,
                         "autoreset_mode": self.autoreset_mode}  # fmt: skip
        self.single_observation_space, self.single_action_space = make_spaces(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.task = TerrainTask(self.num_envs, self.config)
        self.width, self.height = int(width), int(height)
        n = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._rng_seeds: list[int | None] = [None] * n
        self._steps = np.zeros(n, dtype=np.int64)
        self._ended = np.zeros(n, dtype=bool)
        self._stepped = np.zeros(n, dtype=bool)
        self._success = np.zeros(n, dtype=bool)
        self._fresh = np.ones(n, dtype=bool)  # no level yet (or reseeded): the curriculum draws a first one
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        self._needs_reset = True
        self._renderer = None

    @property
    def sim(self) -> BatchSimulator:
        return self.task.sim

    @property
    def dt(self) -> float:
        return self.config.control_dt

    @property
    def np_random_seeds(self) -> list[int | None]:
        return list(self._rng_seeds)

    @property
    def levels(self) -> np.ndarray:
        """(num_envs,) current curriculum level of every sub-env (0 with the curriculum off)."""
        return self.task.levels.copy()

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._rng_seeds[i] = seeding.np_random()
        return self._rngs[i]  # type: ignore[return-value]

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | Sequence[dict[str, Any]] | None = None):  # fmt: skip
        n = self.num_envs
        mask = np.ones(n, dtype=bool)
        if isinstance(options, dict) and "reset_mask" in options:
            options = dict(options)
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,) or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a ({n},) bool numpy array with a True, got {mask!r}")
            if self._needs_reset and not mask.all():
                raise ValueError("options['reset_mask']: the first reset() must reset every sub-env")
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be None, an int or a list of {n} ints / None, got {seed!r}")
        if options is None or isinstance(options, dict):
            parsed = [parse_options(options, self.config)] * n
        else:
            opts = list(options)
            if len(opts) != n:
                raise ValueError(f"options must be a dict or a list of {n} dicts, got {options!r}")
            parsed = [parse_options(o, self.config) for o in opts]
        ids = np.flatnonzero(mask)
        for i in ids:
            if seeds[i] is not None:
                self._rngs[i], self._rng_seeds[i] = seeding.np_random(seeds[i])
                self._fresh[i] = True
        infos = self._reset_ids(ids, [parsed[i] for i in ids], self._obs, {})
        self._needs_reset = False
        return self._obs.copy(), infos

    def _reset_ids(self, ids: np.ndarray, options: Sequence[dict[str, Any]], obs: np.ndarray, infos: dict) -> dict:
        task, c = self.task, self.config
        rows = []
        for i, o in zip(ids, options, strict=True):
            rng = self._rng(i)
            level = int(task.levels[i])
            if c.curriculum:  # as the single env: the level first, then the scenario
                if self._fresh[i]:
                    level = initial_level(rng, c.max_init_level)
                elif self._stepped[i]:
                    level = next_level(level, bool(self._success[i]), c.n_levels, rng)
            rows.append(task.draw(rng, o, level))
        task.reset(ids, np.stack(rows))
        self._fresh[ids] = False
        self._stepped[ids] = False
        self._success[ids] = False
        self._steps[ids] = 0
        self._ended[ids] = False
        obs[ids] = task.observe([self._rng(i) for i in ids] if task.noisy else None, ids)
        for key, values in task.episode_values().items():
            arr = infos.get(key)
            if arr is None:
                arr, m = np.zeros(self.num_envs, dtype=values.dtype), np.zeros(self.num_envs, dtype=bool)
            else:
                m = infos[f"_{key}"]
            arr[ids] = values[ids]
            m[ids] = True
            infos[key], infos[f"_{key}"] = arr, m
        return infos

    def step(self, actions: np.ndarray):
        if self._needs_reset:
            raise RuntimeError("CrawlerTerrainVectorEnv: call reset() before step()")
        act = check_action(actions, (self.num_envs, 1))
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise RuntimeError(
                f"CrawlerTerrainVectorEnv: sub-envs {np.flatnonzero(self._ended).tolist()} ended their episodes; "
                "reset them with reset(options={'reset_mask': mask}) first (autoreset_mode=DISABLED)"
            )
        pending = self._ended.copy() if mode == AutoresetMode.NEXT_STEP and self._ended.any() else None
        active = None if pending is None else ~pending
        task = self.task
        reward, terminated, success, terms, flags = task.step(act, active=active)
        live = np.ones(self.num_envs, dtype=bool) if active is None else active
        self._steps[live] += 1
        self._stepped |= live
        self._success[live] = success[live]
        truncated = (self._steps >= self.max_episode_steps) & live
        done = terminated | truncated
        obs = np.empty(self.observation_space.shape, dtype=np.float32)
        stepped = np.flatnonzero(live)
        if len(stepped):
            obs[stepped] = task.observe([self._rng(i) for i in stepped] if task.noisy else None, stepped)
        if pending is not None:
            infos = self._step_infos(success, terms, flags, live)
            reset = np.flatnonzero(pending)
            self._reset_ids(reset, [{}] * len(reset), obs, infos)
            self._ended[:] = done
        elif mode == AutoresetMode.SAME_STEP:
            infos = self._step_infos(success, terms, flags, ~done)
            if done.any():
                ids = np.flatnonzero(done)
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in ids:
                    final_obs[i] = obs[i].copy()
                final_info = self._step_infos(success, terms, flags, done)
                self._reset_ids(ids, [{}] * len(ids), obs, infos)
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"], infos["_final_info"] = final_info, done.copy()
        else:
            infos = self._step_infos(success, terms, flags, np.ones(self.num_envs, dtype=bool))
            self._ended[:] = done
        self._obs[:] = obs
        return obs, reward.astype(np.float64), terminated.copy(), truncated, infos

    def _step_infos(self, success, terms, flags, mask: np.ndarray) -> dict[str, Any]:
        """The step infos of the sub-envs in ``mask``, as ``SyncVectorEnv`` batches the single env's infos."""
        sim = self.task.sim
        infos: dict[str, Any] = {}
        if not mask.any():
            return infos

        def put(key: str, values: np.ndarray) -> None:
            infos[key], infos[f"_{key}"] = values, mask.copy()

        put("x_position", sim.state[:, 0].copy())
        put("z_position", sim.state[:, 1].copy())
        put("pitch", sim.state[:, 2].copy())
        put("belt_speed", sim.belt[:, 1].copy())
        put("time", sim.time.copy())
        for k, name in enumerate(REWARD_TERMS):
            put(f"reward_{name}", terms[:, k].copy())
        put("is_success", success.copy())
        for k, name in enumerate(FAIL_FLAGS):
            put(name, flags[:, k].copy())
        for key, values in self.task.episode_values().items():
            put(key, values.copy())
        if not mask.all():
            for key in list(infos):
                if not key.startswith("_"):
                    infos[key][~mask] = 0
        return infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            gym.logger.warn("You are calling render method without specifying any render mode.")
            return None
        if self._renderer is None:
            from .rendering import CrawlerRenderer

            self._renderer = CrawlerRenderer(self.width, self.height, "rgb_array", self.metadata["render_fps"])
        return tuple(self._renderer.draw(self.task.sim, i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d
