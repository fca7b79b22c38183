"""Stable-Baselines3 adapter: ``CrawlerVecEnv``, an SB3 ``VecEnv`` over the native ``CrawlerStepVectorEnv``.

SB3 takes its own ``VecEnv``, not a gymnasium ``VectorEnv``, and wrapping ``num_envs``
single envs in a ``DummyVecEnv`` would step the physics one crawler at a time. ``CrawlerVecEnv`` steps all
crawlers in one ``BatchSimulator`` call and translates the API:

- ``step_wait`` returns ``(obs, rewards, dones, infos)`` with ``dones = terminated | truncated`` and a list of
  one info dict per env. At an episode end the info is the ended episode's last info (with ``is_success``, the
  reward terms, ...), plus ``terminal_observation`` and ``TimeLimit.truncated`` (truncated and not terminated),
  as SB3's ``DummyVecEnv`` gives them; the returned observation is already the next episode's, and that
  episode's reset info goes to ``reset_infos``. Correct over the native env in any ``autoreset_mode``: in
  ``SAME_STEP`` (the default) the native env has already reset the ended sub-envs; in ``NEXT_STEP`` or
  ``DISABLED`` the adapter resets them itself, in the same ``step_wait``, with the native env's partial reset
  (``reset(options={"reset_mask": dones})``). Both give the same observations, rewards, dones and infos (the
  same draws from each sub-env's generator), so the mode only matters to other users of the wrapped env.
- ``seed(s)`` / ``set_options(...)`` apply at the next ``reset()``, per env as SB3 prescribes.
- ``get_attr`` / ``set_attr`` / ``env_method`` act on the one native vector env, which all sub-envs share:
  ``get_attr`` returns its attribute once per requested index, ``env_method`` calls the method once and returns
  the result once per index. ``env_is_wrapped`` is False (there are no per-env gymnasium wrappers).

```python
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
from crawler_gym.sb3 import make_sb3_vec_env

venv = VecNormalize(VecMonitor(make_sb3_vec_env(8, seed=0)))
PPO("MlpPolicy", venv).learn(10_000)
```
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from .envs.crawler_step_vector import CrawlerStepVectorEnv
from .envs.step_task import CRAWLER_STEP_MAX_EPISODE_STEPS


def _unbatch(
    infos: dict[str, Any], n: int, skip: tuple[str, ...] = (), keep: frozenset[str] | None = None
) -> list[dict[str, Any]]:
    """A gymnasium vector info dict (arrays with ``_key`` masks) as ``n`` per-env dicts of Python scalars; ``keep``:
    only these keys (None: all)."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_") or key in skip or (keep is not None and key not in keep):
            continue
        mask = infos.get(f"_{key}")
        if isinstance(value, dict):
            continue  # nested infos (final_info) are unbatched by the caller
        values = value.tolist() if isinstance(value, np.ndarray) and value.dtype != object else list(value)
        for i in np.flatnonzero(mask) if mask is not None else range(n):
            out[i][key] = values[i]
    return out


class CrawlerVecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` CrawlerStep crawlers (one native vector env, one physics batch).

    Args:
        num_envs: number of crawlers.
        seed: seed of the first reset (env ``i`` gets ``seed + i``); None: random.
        max_episode_steps: time limit [steps]; None: the registered limit of ``env_id`` (1500 for CrawlerStep).
        env: an existing ``CrawlerStepVectorEnv`` to wrap instead (then ``num_envs`` and ``env_kwargs`` are
            ignored).
        env_id: a registered crawler_gym id with a native vector env (e.g. ``"CrawlerStepRandomized-v0"``,
            ``"CrawlerStairs-v0"``): its registered kwargs apply, ``env_kwargs`` override them. Default: the plain
            ``CrawlerStepVectorEnv`` (``CrawlerStep-v0``).
        info_keys: the native env's info keys that the per-env step infos carry (besides SB3's
            ``terminal_observation`` and ``TimeLimit.truncated``); None: all of them. Per-env dicts of every key
            (~20 Python scalars each) are a sizeable part of a step at large batches, so ``training.train`` passes
            the keys its callbacks read. Reset infos always carry every key.
        env_kwargs: ``CrawlerStepVectorEnv`` / ``CrawlerStepEnv`` arguments (reward weights, ranges,
            ``randomization``, ``autoreset_mode``, ...).
    """

    def __init__(
        self,
        num_envs: int = 8,
        seed: int | None = None,
        max_episode_steps: int | None = None,
        env: CrawlerStepVectorEnv | None = None,
        env_id: str | None = None,
        info_keys: Sequence[str] | None = None,
        **env_kwargs: Any,
    ) -> None:
        if info_keys is not None and (isinstance(info_keys, str) or not all(isinstance(k, str) for k in info_keys)):
            raise ValueError(f"info_keys must be a sequence of info key names or None, got {info_keys!r}")
        self._info_keys = None if info_keys is None else frozenset(info_keys)
        if env is None and env_id is not None:
            env = _make_native(env_id, num_envs, max_episode_steps, env_kwargs)
        if env is None:
            steps = CRAWLER_STEP_MAX_EPISODE_STEPS if max_episode_steps is None else max_episode_steps
            env = CrawlerStepVectorEnv(num_envs, max_episode_steps=steps, **env_kwargs)
        self.venv = env
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    # ----------------------------------------------------------------------------------------------- api
    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        opts = self._options
        if all(not o for o in opts):
            options: Any = None
        elif all(o == opts[0] for o in opts):
            options = opts[0]
        else:
            options = [o or {} for o in opts]
        obs, infos = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = _unbatch(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, 1)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("CrawlerVecEnv: step_async() must come before step_wait()")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        n = self.num_envs
        step_infos = _unbatch(infos, n, skip=("final_obs",), keep=self._info_keys)
        if not dones.any():
            for info in step_infos:
                info["TimeLimit.truncated"] = False
            return obs, rewards.astype(np.float32), dones, step_infos
        if "final_info" in infos:  # SAME_STEP: the native env has reset the ended sub-envs already
            final = _unbatch(infos["final_info"], n, keep=self._info_keys)
            final_obs = infos["final_obs"]
            # the reset infos of the new episodes are in this step's infos: with every key (info_keys selects
            # the step infos only)
            new_reset_infos = step_infos if self._info_keys is None else _unbatch(infos, n, skip=("final_obs",))
        else:  # NEXT_STEP / DISABLED: this step's infos are the ended episodes' last; reset those sub-envs now
            final, final_obs = step_infos, obs.copy()
            obs, reset_info = self.venv.reset(options={"reset_mask": dones.copy()})
            new_reset_infos = _unbatch(reset_info, n)
        out: list[dict[str, Any]] = []
        for i in range(n):
            if dones[i]:
                info = final[i]
                info["terminal_observation"] = final_obs[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                self.reset_infos[i] = new_reset_infos[i]  # the new episode's reset info (scenario)
            else:
                info = step_infos[i]
                info["TimeLimit.truncated"] = False
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render() or [None] * self.num_envs)

    # ------------------------------------------------------------------------------------ attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        # One native env serves every index: the attribute is shared by all sub-envs.
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def _make_native(env_id: str, num_envs: int, max_episode_steps: int | None, kwargs: dict[str, Any]):
    """The native vector env of a registered crawler_gym id (``module:`` prefixes allowed), through the registry;
    ``max_episode_steps`` None: the id's registered limit."""
    name = env_id.split(":")[-1]
    try:
        spec = gym.spec(name)
    except gym.error.Error as exc:
        raise ValueError(f"env_id {env_id!r} is not registered ({exc})") from None
    entry = spec.vector_entry_point
    if not isinstance(entry, str) or not entry.startswith("crawler_gym.envs."):
        raise ValueError(
            f"env_id {env_id!r} is not a crawler_gym env with a native vector env (vector entry point "
            f"in crawler_gym.envs), got {entry!r}"
        )
    steps = spec.max_episode_steps if max_episode_steps is None else max_episode_steps
    return gym.make_vec(
        name, num_envs=num_envs, vectorization_mode="vector_entry_point", max_episode_steps=steps, **kwargs
    )


def make_sb3_vec_env(num_envs: int = 8, seed: int | None = None, **env_kwargs: Any) -> CrawlerVecEnv:
    """``CrawlerVecEnv(num_envs, seed, **env_kwargs)`` (``env_id=`` picks a registered variant, e.g.
    ``"CrawlerStepRandomized-v0"``); wrap it in ``VecMonitor`` (episode statistics, success rate) and
    ``VecNormalize`` as usual."""
    return CrawlerVecEnv(num_envs=num_envs, seed=seed, **env_kwargs)
