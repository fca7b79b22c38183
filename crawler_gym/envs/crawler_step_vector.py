"""CrawlerStepVectorEnv: ``num_envs`` CrawlerStep crawlers advanced by one ``BatchSimulator(num_envs)`` call.

The native vector version of ``CrawlerStepEnv`` (``gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=N)``
creates it through the registered ``vector_entry_point``). Observation, reward and termination are the same
``CrawlerStepTask`` code as the single env's, batch-first, so sub-env ``i`` reset with seed ``s + i`` follows the
trajectory of ``gym.make("crawler_gym:CrawlerStep-v0")`` reset with seed ``s + i`` under the same actions.

- Spaces: ``single_observation_space`` / ``single_action_space`` are the single env's; ``observation_space`` is
  ``(num_envs, 9)`` float32 and ``action_space`` ``(num_envs, 1)`` float32 in [-1, 1].
- Seeding: each sub-env has its own generator; ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i`` (a list seeds
  them one by one, ``None`` entries keep their generator). Scenarios and sensor noise of sub-env ``i`` come from
  its generator only, so they do not depend on ``num_envs`` or on the other sub-envs' episode ends.
- ``reset(options=...)`` takes the single env's options, applied to every sub-env (or a list of ``num_envs``
  option dicts, one per sub-env). Autoresets draw new scenarios without options.
- Time limit: the vector env truncates itself after ``max_episode_steps`` steps (make_vec passes the registered
  1500), as ``TimeLimit`` does for the single env.
- Autoreset: the keyword argument ``autoreset_mode`` (an ``AutoresetMode`` or its value string), see
  https://farama.org/Vector-Autoreset-Mode:

  - ``SAME_STEP`` (the default, also of ``gym.make_vec``): a sub-env whose episode ends is reset within the same
    ``step``; its last observation is ``infos["final_obs"][i]`` and its last info (with ``is_success``) is in
    ``infos["final_info"]``, masked by ``infos["_final_obs"]`` / ``infos["_final_info"]``; the returned
    observation and info of that sub-env are those of the new episode. The infos have exactly the layout that
    ``gymnasium.vector.SyncVectorEnv`` in SAME_STEP mode builds from the single env's infos.
  - ``NEXT_STEP`` (gymnasium's own default): the step that ends an episode returns its last observation and
    info; the sub-env's next ``step`` ignores its action, resets it and returns the new episode's first
    observation and reset info with reward 0 and ``terminated = truncated = False`` (the infos are
    ``SyncVectorEnv``'s in NEXT_STEP mode).
  - ``DISABLED``: no autoreset; reset ended sub-envs with ``reset(options={"reset_mask": mask})`` before the next
    ``step`` (a ``step`` with an ended sub-env raises ``RuntimeError``).

  ``reset(options={"reset_mask": mask})`` ((num_envs,) bool, gymnasium's partial reset) resets only the masked
  sub-envs in every mode; the other options in that dict apply to them, the unmasked sub-envs keep their state
  and their current observation is returned.

  Which to use: ``SAME_STEP`` for this project's training (``crawler_gym.sb3.CrawlerVecEnv``, which is
  correct over either mode, and code that reads ``final_obs`` to bootstrap truncated episodes); ``NEXT_STEP``
  for gymnasium's vector wrappers (``NormalizeObservation``, ``TransformObservation``, ``DtypeObservation``,
  ``FlattenObservation``, ... refuse SAME_STEP; ``RecordEpisodeStatistics`` handles both) and CleanRL-style
  loops; the same seeds and actions give the same episodes in both modes (NEXT_STEP spends one extra call per
  episode on the reset). ``DISABLED`` for callers that manage episode ends themselves.
- Domain randomization (``randomization=``, or ``gym.make_vec("crawler_gym:CrawlerStepRandomized-v0", ...)``):
  each sub-env draws its own crawler at each reset from its own generator (so sub-env ``i`` with seed ``s + i``
  is the single env with seed ``s + i``); the draws are in the infos as ``rand_<name>`` arrays with masks, like
  the scenario keys (``rand_latency_steps`` an int array, as ``SyncVectorEnv`` batches it).
- States: ``get_state(indices)`` / ``set_state(state, indices)`` copy and restore sub-envs (see
  ``CrawlerStepEnv``); ``copy.deepcopy`` and pickle copy the whole vector env.
- Rendering: ``render_mode="rgb_array"``; ``render()`` returns a tuple of one frame per sub-env.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..physics import BatchSimulator
from .crawler_step import (
    FAIL_FLAGS,
    MAX_EPISODE_STEPS,
    REWARD_TERMS,
    CrawlerStepConfig,
    CrawlerStepTask,
    check_action,
    check_state,
    generator_from_state,
    generator_state,
    make_spaces,
    parse_options,
)


class CrawlerStepVectorEnv(VectorEnv):
    """``num_envs`` crawlers, one physics batch; see the module docstring and ``CrawlerStepEnv`` for the task."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.SAME_STEP}
    #: ``autoreset_mode`` unless given (``metadata`` of an instance carries its own).
    DEFAULT_AUTORESET_MODE = AutoresetMode.SAME_STEP

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = DEFAULT_AUTORESET_MODE,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 400,
        **config: Any,
    ) -> None:
        """``config``: any ``CrawlerStepConfig`` field by name, as for ``CrawlerStepEnv``."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = ", ".join(f"{m.name} ({m.value!r})" for m in AutoresetMode)
            raise ValueError(f"autoreset_mode must be one of {allowed}, got {autoreset_mode!r}") from None
        self.config = CrawlerStepConfig.from_kwargs(config, "CrawlerStepVectorEnv")
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.config.render_fps,
                         "autoreset_mode": self.autoreset_mode}  # fmt: skip
        self.single_observation_space, self.single_action_space = make_spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.task = CrawlerStepTask(self.num_envs, self.config)
        self.width, self.height = int(width), int(height)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._rng_seeds: list[int | None] = [None] * self.num_envs
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        # Sub-envs whose episode ended in the last step (NEXT_STEP: reset by the next step; DISABLED: must be
        # reset by the caller) and the last returned observation (what a partial reset returns for the others).
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        self._needs_reset = True
        self._renderer = None
        self._action_shape = (self.num_envs, 1)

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

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._rng_seeds[i] = seeding.np_random()
        return self._rngs[i]  # type: ignore[return-value]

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
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be None, an int or a list of {n} ints / None, got {seed!r}")
        if options is None or isinstance(options, dict):
            parsed = [parse_options(options)] * n
        else:
            opts = list(options)
            if len(opts) != n:
                raise ValueError(f"options must be a dict or a list of {n} dicts, got {options!r}")
            parsed = [parse_options(o) for o in opts]
        ids = np.flatnonzero(mask)
        for i in ids:
            if seeds[i] is not None:
                self._rngs[i], self._rng_seeds[i] = seeding.np_random(seeds[i])
        infos = self._reset_ids(ids, [parsed[i] for i in ids], self._obs, {})
        self._needs_reset = False
        return self._obs.copy(), infos

    def _reset_ids(
        self, ids: np.ndarray, options: Sequence[dict[str, Any]], obs: np.ndarray, infos: dict[str, Any]
    ) -> dict[str, Any]:
        """Reset sub-envs ``ids`` (new scenarios from their own generators, ``options`` parsed), write their first
        observations into ``obs`` and their reset infos into ``infos``."""
        task = self.task
        drawn = [task.draw(self._rng(i), o) for i, o in zip(ids, options, strict=True)]
        task.reset(ids, np.stack([row for row, _ in drawn]), np.stack([d for _, d in drawn]))
        self._steps[ids] = 0
        self._ended[ids] = False
        obs[ids] = task.observe([self._rng(i) for i in ids] if self._noisy else None, ids)
        return self._scenario_infos(ids, infos)

    def _scenario_infos(self, ids: np.ndarray, infos: dict[str, Any]) -> dict[str, Any]:
        """Set the per-episode keys (scenario, randomization draws) of ``ids`` in ``infos`` (masks included)."""
        n = self.num_envs
        for key, values in self.task.episode_values().items():
            arr = infos.get(key)
            if arr is None:
                arr, mask = np.zeros(n, dtype=values.dtype), np.zeros(n, dtype=bool)
            else:
                mask = infos[f"_{key}"]
            arr[ids] = values[ids]
            mask[ids] = True
            infos[key], infos[f"_{key}"] = arr, mask
        return infos

    # ----------------------------------------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("CrawlerStepVectorEnv: call reset() before step()")
        act = check_action(actions, self._action_shape)
        mode = self.autoreset_mode
        pending = self._ended if mode == AutoresetMode.NEXT_STEP and self._ended.any() else None
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise RuntimeError(
                f"CrawlerStepVectorEnv: sub-envs {np.flatnonzero(self._ended).tolist()} ended their episodes; "
                "reset them with reset(options={'reset_mask': mask}) first (autoreset_mode=DISABLED)"
            )
        if pending is not None:
            return self._step_next(act, pending.copy())
        task = self.task
        reward, terminated, success, terms, flags = task.step(act)
        self._steps += 1
        truncated = self._steps >= self.max_episode_steps
        done = terminated | truncated
        rngs = [self._rng(i) for i in range(self.num_envs)] if self._noisy else None
        obs = task.observe(rngs)
        same_step = mode == AutoresetMode.SAME_STEP
        # SAME_STEP: the ended sub-envs' step infos go to final_info; otherwise they report like the others.
        infos = self._step_infos(success, terms, flags, ~done if same_step else np.ones(self.num_envs, dtype=bool))
        if done.any():
            if same_step:
                ids = np.flatnonzero(done)
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in ids:
                    final_obs[i] = obs[i].copy()
                final_info = self._step_infos(success, terms, flags, done)
                # Autoreset (SAME_STEP): new scenarios from each sub-env's own generator, no options.
                self._reset_ids(ids, [{}] * len(ids), obs, infos)
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"], infos["_final_info"] = final_info, done.copy()
            else:  # NEXT_STEP resets them on the next step, DISABLED leaves that to the caller
                self._ended[:] = done
        self._obs[:] = obs
        return obs, reward.astype(np.float64), terminated.copy(), truncated, infos

    def _step_next(
        self, act: np.ndarray, pending: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """A NEXT_STEP step in which the sub-envs ``pending`` reset (their actions are ignored: the physics
        advances them too, one batch, and the reset then overwrites their state)."""
        task = self.task
        active = ~pending
        reward, terminated, success, terms, flags = task.step(act, active=active)
        self._steps[active] += 1
        truncated = (self._steps >= self.max_episode_steps) & active
        done = terminated | truncated
        obs = np.empty(self.observation_space.shape, dtype=np.float32)
        stepped = np.flatnonzero(active)
        if len(stepped):
            obs[stepped] = task.observe([self._rng(i) for i in stepped] if self._noisy else None, stepped)
        infos = self._step_infos(success, terms, flags, active)
        reset = np.flatnonzero(pending)
        self._reset_ids(reset, [{}] * len(reset), obs, infos)
        self._ended[:] = done
        self._obs[:] = obs
        return obs, reward.astype(np.float64), terminated.copy(), truncated, infos

    @property
    def _noisy(self) -> bool:
        """Whether observations draw sensor noise (then each sub-env's generator draws its own)."""
        return self.task.noisy

    def _step_infos(self, success: np.ndarray, terms: np.ndarray, flags: np.ndarray, mask: np.ndarray) -> dict:
        """The step infos of the sub-envs in ``mask``, as SyncVectorEnv would batch the single env's infos."""
        sim = self.task.sim
        infos: dict[str, Any] = {}
        if not mask.any():  # SyncVectorEnv has no key that no sub-env reported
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
        if not mask.all():  # SyncVectorEnv leaves zeros where a sub-env did not report the key
            for key in list(infos):
                if not key.startswith("_"):
                    infos[key][~mask] = 0
        return infos

    # ---------------------------------------------------------------------------------------------- state
    def _indices(self, indices: Sequence[int] | np.ndarray | None) -> np.ndarray:
        ids = np.arange(self.num_envs) if indices is None else np.asarray(indices, dtype=int).reshape(-1)
        if len(ids) == 0 or ids.min() < 0 or ids.max() >= self.num_envs or len(set(ids.tolist())) != len(ids):
            raise ValueError(f"indices must be distinct sub-env indices in [0, {self.num_envs - 1}], got {indices!r}")
        return ids

    def get_state(self, indices: Sequence[int] | np.ndarray | None = None) -> dict[str, Any]:
        """Copies of everything the rest of the episodes of sub-envs ``indices`` (default all) depend on, for
        planning / model-predictive control: ``set_state`` continues them bitwise as they would have continued.

        Keys: ``"config"``, ``"task"`` (``CrawlerStepTask.get_state``: physics state, belt, contact
        displacements and stick / slip states, step and friction, the task's bookkeeping; one row per index),
        ``"rng"`` (each sub-env's bit-generator state, None if not created yet), ``"steps"`` (steps into the
        episode, for the time limit), ``"ended"`` (episode ended, awaiting a NEXT_STEP / manual reset) and
        ``"obs"`` (the last returned observation). The rows (task, steps, ended, obs) have the single env's
        ``get_state`` layout for its ``"task"``."""
        ids = self._indices(indices)
        return {"config": self.config, "task": self.task.get_state(ids),
                "rng": [generator_state(self._rngs[i]) for i in ids], "steps": self._steps[ids].copy(),
                "ended": self._ended[ids].copy(), "obs": self._obs[ids].copy()}  # fmt: skip

    def set_state(self, state: dict[str, Any], indices: Sequence[int] | np.ndarray | None = None) -> None:
        """Restore a ``get_state`` result into sub-envs ``indices`` (default all). A state of one sub-env is
        broadcast to all ``indices`` (e.g. to roll out candidate action sequences from one state; their
        generators then start alike)."""
        ids = self._indices(indices)
        keys = ("config", "task", "rng", "steps", "ended", "obs")
        rows = len(state["rng"]) if isinstance(state, dict) and isinstance(state.get("rng"), list) else len(ids)
        check_state(state, keys, self.config, rows if rows == 1 else len(ids))
        if self._needs_reset and len(ids) != self.num_envs:
            raise ValueError("set_state: before the first reset() the state must cover every sub-env")
        self.task.set_state(state["task"], ids)
        for j, i in enumerate(ids):
            self._rngs[i] = generator_from_state(state["rng"][0 if rows == 1 else j])
        self._steps[ids] = state["steps"]
        self._ended[ids] = state["ended"]
        self._obs[ids] = state["obs"]
        self._needs_reset = False

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None  # rebuilt on demand
        return d

    # --------------------------------------------------------------------------------------------- render
    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from .rendering import CrawlerRenderer

            self._renderer = CrawlerRenderer(self.width, self.height, "rgb_array", self.metadata["render_fps"])
        return tuple(self._renderer.render(self.task.sim, i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __repr__(self) -> str:
        spec_id = self.spec.id if getattr(self, "spec", None) is not None else "CrawlerStep"
        return f"CrawlerStepVectorEnv({spec_id}, num_envs={self.num_envs})"
