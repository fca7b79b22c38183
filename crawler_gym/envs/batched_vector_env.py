"""BatchedVectorEnv: the vector-env machinery shared by ``CrawlerStepVectorEnv`` and ``CrawlerTerrainVectorEnv``.

Both advance ``num_envs`` crawlers with one batch-first task (one ``BatchSimulator(num_envs)`` call) and follow the
same conventions, implemented here once:

- Seeding: each sub-env has its own generator; ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (a list seeds
  them one by one, ``None`` entries keep their generator; an int also seeds the vector env's own generator, as
  gymnasium's ``VectorEnv.reset`` does). A sub-env's scenarios and sensor noise come from its generator only.
- ``reset(options=...)``: one options dict for every sub-env or a list of ``num_envs`` dicts;
  ``options["reset_mask"]`` ((num_envs,) bool, gymnasium's partial reset) resets only the masked sub-envs, the
  others keep their state and their current observation is returned. Autoresets draw new scenarios without
  options.
- Time limit: the vector env truncates itself after ``max_episode_steps`` steps.
- Autoreset (``autoreset_mode``, see https://farama.org/Vector-Autoreset-Mode): ``SAME_STEP`` (default; the
  ended sub-envs' last observation / info in ``infos["final_obs"]`` / ``infos["final_info"]`` with masks),
  ``NEXT_STEP`` (the next ``step`` ignores the ended sub-envs' actions and returns their reset) or ``DISABLED``
  (a ``step`` with an ended sub-env raises ``RuntimeError``). The infos have the layout that
  ``gymnasium.vector.SyncVectorEnv`` builds from the single env's infos in the same mode. RLlib's env runners
  (``gym_env_vectorize_mode="vector_entry_point"``) assume NEXT_STEP: built by one in SAME_STEP, the env warns.
- Rendering: ``render_mode="rgb_array"``; ``render()`` returns a tuple of one frame per sub-env.

- States: ``get_state(indices)`` / ``set_state(state, indices)`` copy and restore sub-envs (task rows,
  generators, step counts, pending ends, last observations), a one-row state broadcast to many sub-envs.

A subclass builds its config and task and implements the hooks ``_parse_options`` (one sub-env's reset options),
``_reset_scenarios`` (draw and apply new scenarios of some sub-envs) and ``_render_frame``; ``_on_seed`` and
``_after_task_step`` are optional, and so are ``_EXTRA_STATE_KEYS`` with ``_extra_state`` /
``_check_extra_state`` / ``_set_extra_state`` for per-sub-env state of its own (the terrain env's curriculum):
the hooks of the single envs' ``CrawlerEnv`` (``base.py``), whose action and state checks and generator copies
this class uses too.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, SupportsIndex

import numba as nb
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..physics import BatchSimulator
from .base import check_action, check_state, generator_from_state, generator_state

if TYPE_CHECKING:
    from types import FrameType

    from .rendering import CrawlerRenderer


class _InfoLayout(NamedTuple):
    """How ``BatchedVectorEnv._info_blocks`` lays out the step infos (``BatchedVectorEnv._layout``)."""

    #: The keys of the task's ``episode_values`` the layout was built for.
    episode_keys: tuple[str, ...]
    #: The dtype of each block (float64 first, bool second, then those of further episode values).
    kinds: list[np.dtype]
    #: The number of rows (keys) of each block.
    sizes: list[int]
    #: (key, block, row) of every episode value.
    episode: list[tuple[str, int, int]]
    #: (block, row) of every info key, in the single env's info order.
    order: list[tuple[int, int]]
    #: The info names: each key, then its mask.
    names: list[str]


#: Warned when an RLlib env runner builds the env in SAME_STEP (``_built_by_rllib``).
RLLIB_SAME_STEP_WARNING = (
    "RLlib's env runners assume NEXT_STEP autoreset. In SAME_STEP (this env's default) they record every episode "
    "but a sub-env's first one step short, ending it on the next episode's first observation and info (no "
    "is_success), without an error. Pass env_config={'autoreset_mode': gymnasium.vector.AutoresetMode.NEXT_STEP} "
    "(docs/ecosystem.md)."
)


def _built_by_rllib() -> bool:
    """Whether RLlib code is on the stack (its env runner's ``make_env`` calling ``gym.make_vec`` or an env
    creator). RLlib passes the env nothing of its own (``num_envs`` and the user's ``env_config`` only), so the
    stack is the one sign; walked once per construction, a few dozen frames."""
    frame: FrameType | None = sys._getframe(1)
    while frame is not None:
        if str(frame.f_globals.get("__name__", "")).startswith("ray.rllib."):
            return True
        frame = frame.f_back
    return False


class BatchedVectorEnv(VectorEnv):
    """``num_envs`` sub-envs of one batch-first task; see the module docstring for the conventions."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.SAME_STEP}
    #: ``autoreset_mode`` unless given (``metadata`` of an instance carries its own).
    DEFAULT_AUTORESET_MODE = AutoresetMode.SAME_STEP
    #: Names of the task's reward terms (columns of ``terms``) and failure flags (columns of ``flags``).
    REWARD_TERMS: Sequence[str] = ()
    FAIL_FLAGS: Sequence[str] = ()
    #: Whether ``render()`` without a render mode warns (as the single env does).
    _WARN_NO_RENDER_MODE = False
    #: ``get_state`` keys of the subclass's own per-sub-env state, beyond the shared ones (``_extra_state``).
    _EXTRA_STATE_KEYS: tuple[str, ...] = ()
    #: The task's validated config (``EnvConfigMixin``), set by the subclass before ``_setup``.
    config: Any

    @staticmethod
    def _check_num_envs(num_envs: int) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")

    @staticmethod
    def _check_max_episode_steps(steps: int, given: Any) -> None:
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1, got {given!r}")

    def _setup(
        self,
        num_envs: int,
        *,
        max_episode_steps: int,
        autoreset_mode: AutoresetMode | str,
        render_mode: str | None,
        width: int,
        height: int,
    ) -> None:
        """Validate the vector-env arguments and set up the spaces and per-sub-env bookkeeping; ``self.config``
        and the subclass's ``_make_spaces`` / ``_make_task`` must be usable."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = ", ".join(f"{m.name} ({m.value!r})" for m in AutoresetMode)
            raise ValueError(f"autoreset_mode must be one of {allowed}, got {autoreset_mode!r}") from None
        if self.autoreset_mode == AutoresetMode.SAME_STEP and _built_by_rllib():
            import gymnasium as gym

            gym.logger.warn(RLLIB_SAME_STEP_WARNING)
        self.num_envs = n = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        self.metadata = {
            **type(self).metadata,
            "render_fps": self.config.render_fps,
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_observation_space, self.single_action_space = self._make_spaces()
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.task = self._make_task()
        self.width, self.height = int(width), int(height)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._rng_seeds: list[int | None] = [None] * n
        self._steps = np.zeros(n, dtype=np.int64)
        # Sub-envs whose episode ended in the last step (NEXT_STEP: reset by the next step; DISABLED: must be
        # reset by the caller) and the last returned observation (what a partial reset returns for the others).
        self._ended = np.zeros(n, dtype=bool)
        obs_shape = self.observation_space.shape
        if obs_shape is None:
            raise TypeError(f"{type(self).__name__}: the observation space has no shape: {self.observation_space!r}")
        self._obs: np.ndarray = np.zeros(obs_shape, dtype=np.float32)
        self._needs_reset = True
        self._renderer: CrawlerRenderer | None = None
        self._action_shape = (n, 1)
        # Every sub-env steps (no NEXT_STEP reset pending): read-only, so that no hook can keep and change it.
        self._all_live = np.ones(n, dtype=bool)
        self._all_live.flags.writeable = False
        self._info_layout: _InfoLayout | None = None  # built by the first ``_info_blocks`` (``_layout``)

    # ----------------------------------------------------------------------------------------------- hooks
    def _make_spaces(self) -> tuple[Any, Any]:
        """The single env's (observation space, action space)."""
        raise NotImplementedError

    def _make_task(self) -> Any:
        """The batch-first task of ``num_envs`` crawlers (``step``, ``observe``, ``noisy``, ``episode_values``)."""
        raise NotImplementedError

    def _parse_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        """One sub-env's validated reset options."""
        raise NotImplementedError

    def _reset_scenarios(self, ids: np.ndarray, options: Sequence[dict[str, Any]]) -> None:
        """Draw new scenarios of sub-envs ``ids`` (each from its own generator, ``options`` parsed) and reset the
        task's rows ``ids`` to them."""
        raise NotImplementedError

    def _render_frame(self, renderer: CrawlerRenderer, i: int) -> np.ndarray:
        """The rgb frame of sub-env ``i``, drawn by ``renderer`` (``self._renderer``)."""
        raise NotImplementedError

    def _on_seed(self, i: int) -> None:
        """Called when ``reset`` gives sub-env ``i`` a new seeded generator."""

    def _after_task_step(self, live: np.ndarray, success: np.ndarray) -> None:
        """Called after each task step with the sub-envs that stepped (``live``) and the task's success flags."""

    def _extra_state(self, ids: np.ndarray) -> dict[str, Any]:
        """Copies of the subclass's own state of sub-envs ``ids``, one entry per ``_EXTRA_STATE_KEYS`` key."""
        return {}

    def _check_extra_state(self, state: Mapping[str, Any]) -> None:
        """One-line ``ValueError`` unless the ``_EXTRA_STATE_KEYS`` entries of ``state`` fit; called by
        ``set_state`` before it writes anything, so that a bad state leaves the env as it was."""

    def _set_extra_state(self, state: Mapping[str, Any], ids: np.ndarray) -> None:
        """Write the (checked) ``_EXTRA_STATE_KEYS`` entries of ``state`` into sub-envs ``ids`` (a one-row state
        broadcast to all of them)."""

    # ------------------------------------------------------------------------------------------ properties
    @property
    def sim(self) -> BatchSimulator:
        """The underlying ``BatchSimulator(num_envs)``."""
        return self.task.sim

    @property
    def dt(self) -> float:
        """Simulated seconds per step of every sub-env."""
        return self.config.control_dt

    @property
    def np_random_seeds(self) -> list[int | None]:
        """The seed of every sub-env's generator (-1 / None where unknown / not yet created)."""
        return list(self._rng_seeds)

    def _rng(self, i: SupportsIndex) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng, self._rng_seeds[i] = seeding.np_random()
            self._rngs[i] = rng
        return rng

    @property
    def _noisy(self) -> bool:
        """Whether observations draw sensor noise (then each sub-env's generator draws its own)."""
        return self.task.noisy

    # ---------------------------------------------------------------------------------------------- reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | Sequence[dict[str, Any]] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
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
            # The vector env's own generator too, as gymnasium's VectorEnv.reset does.
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        else:
            if isinstance(seed, bool):
                raise ValueError(f"seed must be None, an int or a list of {n} ints / None, got {seed!r}")
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be None, an int or a list of {n} ints / None, got {seed!r}")
        if options is None or isinstance(options, dict):
            parsed = [self._parse_options(options)] * n
        else:
            opts = list(options)
            if len(opts) != n:
                raise ValueError(f"options must be a dict or a list of {n} dicts, got {options!r}")
            parsed = [self._parse_options(o) for o in opts]
        ids = np.flatnonzero(mask)
        for i in ids:
            if seeds[i] is not None:
                self._rngs[i], self._rng_seeds[i] = seeding.np_random(seeds[i])
                self._on_seed(int(i))
        infos = self._reset_ids(ids, [parsed[i] for i in ids], self._obs, {})
        self._needs_reset = False
        return self._obs.copy(), infos

    def _reset_ids(
        self, ids: np.ndarray, options: Sequence[dict[str, Any]], obs: np.ndarray, infos: dict[str, Any]
    ) -> dict[str, Any]:
        """Reset sub-envs ``ids`` (new scenarios from their own generators, ``options`` parsed), write their first
        observations into ``obs`` and their reset infos into ``infos``."""
        self._reset_scenarios(ids, options)
        self._steps[ids] = 0
        self._ended[ids] = False
        obs[ids] = self.task.observe([self._rng(i) for i in ids] if self._noisy else None, ids)
        return self._scenario_infos(ids, infos)

    def _scenario_infos(self, ids: np.ndarray, infos: dict[str, Any]) -> dict[str, Any]:
        """Set the per-episode keys (scenario, randomization draws) of ``ids`` in ``infos`` (masks included)."""
        n = self.num_envs
        # One sub-env (the usual autoreset): a plain index, several times cheaper than an index array per key.
        sel = int(ids[0]) if len(ids) == 1 else ids
        for key, values in self.task.episode_values().items():
            arr = infos.get(key)
            if arr is None:
                arr, mask = np.zeros(n, dtype=values.dtype), np.zeros(n, dtype=bool)
            else:
                mask = infos[f"_{key}"]
            arr[sel] = values[sel]
            mask[sel] = True
            infos[key], infos[f"_{key}"] = arr, mask
        return infos

    # ----------------------------------------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        name = type(self).__name__
        if self._needs_reset:
            raise RuntimeError(f"{name}: call reset() before step()")
        act = check_action(actions, self._action_shape)
        mode = self.autoreset_mode
        ended = self._ended.any()
        if mode == AutoresetMode.DISABLED and ended:
            raise RuntimeError(
                f"{name}: sub-envs {np.flatnonzero(self._ended).tolist()} ended their episodes; "
                "reset them with reset(options={'reset_mask': mask}) first (autoreset_mode=DISABLED)"
            )
        # NEXT_STEP: the sub-envs that ended in the last step reset now; their actions are ignored (the physics
        # advances them too, one batch, and the reset then overwrites their state).
        pending = self._ended.copy() if mode == AutoresetMode.NEXT_STEP and ended else None
        task = self.task
        if pending is None:  # every sub-env steps: whole-batch operations, no index arrays
            reward, terminated, success, terms, flags = task.step(act)
            live = self._all_live
            self._steps += 1
            self._after_task_step(live, success)
            truncated = self._steps >= self.max_episode_steps
            obs = task.observe([self._rng(i) for i in range(self.num_envs)] if self._noisy else None)
        else:
            live = ~pending
            reward, terminated, success, terms, flags = task.step(act, active=live)
            self._steps[live] += 1
            self._after_task_step(live, success)
            truncated = (self._steps >= self.max_episode_steps) & live
            obs = np.empty(self.observation_space.shape, dtype=np.float32)
            stepped = np.flatnonzero(live)
            if len(stepped):
                obs[stepped] = task.observe([self._rng(i) for i in stepped] if self._noisy else None, stepped)
        done = terminated | truncated
        blocks = self._info_blocks(success, terms, flags)
        if pending is not None:
            infos = self._step_infos(blocks, live)
            reset = np.flatnonzero(pending)
            self._reset_ids(reset, [{}] * len(reset), obs, infos)
            self._ended[:] = done
        elif mode == AutoresetMode.SAME_STEP:
            # The ended sub-envs' step infos go to final_info; the others report as usual.
            if done.any():
                ids = np.flatnonzero(done)
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in ids:
                    final_obs[i] = obs[i].copy()
                final_info = self._step_infos([b.copy() for b in blocks], done)
                infos = self._step_infos(blocks, ~done)
                # Autoreset (SAME_STEP): new scenarios from each sub-env's own generator, no options.
                self._reset_ids(ids, [{}] * len(ids), obs, infos)
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"], infos["_final_info"] = final_info, done.copy()
            else:
                infos = self._step_infos(blocks, live)
        else:  # NEXT_STEP resets them on the next step, DISABLED leaves that to the caller
            infos = self._step_infos(blocks, live)
            self._ended[:] = done
        self._obs[:] = obs
        return obs, reward.astype(np.float64), terminated.copy(), truncated, infos

    def _layout(self, values: Mapping[str, np.ndarray]) -> _InfoLayout:
        """How ``_info_blocks`` lays out the step infos: one (rows, num_envs) block per dtype (float64 first, bool
        second), each key a row; the keys in the single env's info order. Built once per env: the keys of
        ``episode_values`` and their dtypes are fixed by the config."""
        keys = [
            "x_position",
            "z_position",
            "pitch",
            "belt_speed",
            "time",
            *(f"reward_{t}" for t in self.REWARD_TERMS),
            "is_success",
            *self.FAIL_FLAGS,
            *values,
        ]
        real, flag = np.dtype(np.float64), np.dtype(np.bool_)
        dtypes = [real] * (5 + len(self.REWARD_TERMS)) + [flag] * (1 + len(self.FAIL_FLAGS))
        dtypes += [v.dtype for v in values.values()]
        kinds = list(dict.fromkeys([real, flag, *dtypes]))
        rows = [[k for k, d in zip(keys, dtypes, strict=True) if d == kind] for kind in kinds]
        where = {k: (b, r) for b, group in enumerate(rows) for r, k in enumerate(group)}
        episode = [(k, *where[k]) for k in values]
        # The order of the infos: key, then its mask, key by key (as SyncVectorEnv adds them).
        order = [where[k] for k in keys]
        names = [name for k in keys for name in (k, f"_{k}")]
        return _InfoLayout(tuple(values), kinds, [len(g) for g in rows], episode, order, names)

    def _info_blocks(self, success: np.ndarray, terms: np.ndarray, flags: np.ndarray) -> list[np.ndarray]:
        """The values of every sub-env's step infos as fresh blocks (``_layout``): a few whole-batch copies
        instead of one copy per key."""
        values = self.task.episode_values()
        layout = self._info_layout
        if layout is None or layout[0] != tuple(values):
            layout = self._info_layout = self._layout(values)
        _, kinds, sizes, episode, _, _ = layout
        n, sim = self.num_envs, self.task.sim
        blocks = [np.empty((size, n), dtype=kind) for kind, size in zip(kinds, sizes, strict=True)]
        _fill_step_infos(sim.state, sim.belt, sim.time, terms, success, flags, blocks[0], blocks[1])
        for key, b, r in episode:
            blocks[b][r] = values[key]
        return blocks

    def _step_infos(self, blocks: list[np.ndarray], mask: np.ndarray) -> dict[str, Any]:
        """The step infos of the sub-envs in ``mask``, as SyncVectorEnv would batch the single env's infos, from
        ``_info_blocks`` (taken over: the infos' arrays are rows of them, each key its own row, none shared)."""
        every = mask is self._all_live
        if not every and not mask.any():  # SyncVectorEnv has no key that no sub-env reported
            return {}
        layout = self._info_layout
        if layout is None:
            raise RuntimeError(f"{type(self).__name__}: _step_infos needs the info layout of _info_blocks")
        _, _, _, _, order, names = layout
        if not every and not mask.all():  # SyncVectorEnv leaves zeros where a sub-env did not report the key
            off = ~mask
            for b in blocks:
                b[:, off] = 0
        if every:
            masks = np.ones((len(order), self.num_envs), dtype=bool)
        else:
            masks = np.empty((len(order), self.num_envs), dtype=bool)
            masks[:] = mask
        arrays: list[np.ndarray] = [None] * len(names)  # type: ignore[list-item]
        arrays[0::2] = [blocks[b][r] for b, r in order]
        arrays[1::2] = masks
        return dict(zip(names, arrays, strict=True))

    # ---------------------------------------------------------------------------------------------- state
    def _indices(self, indices: Sequence[int] | np.ndarray | None) -> np.ndarray:
        ids = np.arange(self.num_envs) if indices is None else np.asarray(indices, dtype=int).reshape(-1)
        if len(ids) == 0 or ids.min() < 0 or ids.max() >= self.num_envs or len(set(ids.tolist())) != len(ids):
            raise ValueError(f"indices must be distinct sub-env indices in [0, {self.num_envs - 1}], got {indices!r}")
        return ids

    def get_state(self, indices: Sequence[int] | np.ndarray | None = None) -> dict[str, Any]:
        """Copies of everything the rest of the episodes of sub-envs ``indices`` (default all) depend on, for
        planning / model-predictive control: ``set_state`` continues them bitwise as they would have continued.

        Keys: ``"config"``, ``"task"`` (the task's ``get_state``, one row per index: ``CrawlerStepTask.get_state``
        / ``TerrainTask.get_state``, physics state, belt, contact displacements and stick / slip states, the task's
        bookkeeping), ``"rng"`` (each sub-env's bit-generator state, None if not created yet), ``"steps"`` (steps
        into the episode, for the time limit), ``"ended"`` (episode ended, awaiting a NEXT_STEP / manual reset),
        ``"obs"`` (the last returned observation), and the subclass's ``_EXTRA_STATE_KEYS`` (the terrain env's
        ``"curriculum"``). The rows (task, steps, ended, obs) have the single env's ``get_state`` layout for its
        ``"task"``."""
        ids = self._indices(indices)
        return {
            "config": self.config,
            "task": self.task.get_state(ids),
            "rng": [generator_state(self._rngs[i]) for i in ids],
            "steps": self._steps[ids].copy(),
            "ended": self._ended[ids].copy(),
            "obs": self._obs[ids].copy(),
            **self._extra_state(ids),
        }

    def set_state(self, state: Mapping[str, Any], indices: Sequence[int] | np.ndarray | None = None) -> None:
        """Restore a ``get_state`` result into sub-envs ``indices`` (default all). A state of one sub-env is
        broadcast to all ``indices`` (e.g. to roll out candidate action sequences from one state; their
        generators then start alike)."""
        ids = self._indices(indices)
        keys = ("config", "task", "rng", "steps", "ended", "obs", *self._EXTRA_STATE_KEYS)
        rows = len(state["rng"]) if isinstance(state, Mapping) and isinstance(state.get("rng"), list) else len(ids)
        check_state(state, keys, self.config, rows if rows == 1 else len(ids))
        if self._needs_reset and len(ids) != self.num_envs:
            raise ValueError("set_state: before the first reset() the state must cover every sub-env")
        self._check_extra_state(state)
        self.task.set_state(state["task"], ids)
        for j, i in enumerate(ids):
            self._rngs[i] = generator_from_state(state["rng"][0 if rows == 1 else j])
        self._steps[ids] = state["steps"]
        self._ended[ids] = state["ended"]
        self._obs[ids] = state["obs"]
        self._set_extra_state(state, ids)
        self._needs_reset = False

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None  # rebuilt on demand
        return d

    # --------------------------------------------------------------------------------------------- render
    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            if self._WARN_NO_RENDER_MODE:
                import gymnasium as gym

                gym.logger.warn("You are calling render method without specifying any render mode.")
            return None
        if self._renderer is None:
            from .rendering import CrawlerRenderer

            self._renderer = CrawlerRenderer(self.width, self.height, "rgb_array", self.metadata["render_fps"])
        renderer = self._renderer
        return tuple(self._render_frame(renderer, i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


@nb.njit(cache=True)
def _fill_step_infos(state, belt, time, terms, success, flags, real, flag):
    """The per-step rows of ``BatchedVectorEnv._info_blocks`` (one call instead of a copy per key): ``real`` rows
    x, z, pitch, belt speed, time, then the reward terms; ``flag`` rows success, then the failure flags."""
    n = state.shape[0]
    for k in range(3):  # row by row: each row written in order
        for b in range(n):
            real[k, b] = state[b, k]
    for b in range(n):
        real[3, b] = belt[b, 1]
        real[4, b] = time[b]
        flag[0, b] = success[b]
    for k in range(terms.shape[1]):
        for b in range(n):
            real[5 + k, b] = terms[b, k]
    for k in range(flags.shape[1]):
        for b in range(n):
            flag[1 + k, b] = flags[b, k]
