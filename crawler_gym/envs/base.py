"""What the single and the vector env of every crawler task share: action and state checks, generator copies,
and ``CrawlerEnv``, the single-env base class.

``CrawlerEnv`` is to the crawler envs what gymnasium's ``MujocoEnv`` is to ``Hopper-v5``: it holds the config and
the batch-first task (a batch of one), the spaces, the render hook (``render`` / ``close``; the renderer is built
on the first ``render()`` and left out of copies) and the ``reset`` / ``step`` / ``get_state`` / ``set_state``
sequence; a task's env (``CrawlerStepEnv``, ``CrawlerTerrainEnv``) supplies the hooks, as the vector envs do for
``BatchedVectorEnv`` (``batched_vector_env.py``), which uses the checks and generator copies of this module too.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numba as nb
import numpy as np

from ..physics import BatchSimulator

if TYPE_CHECKING:
    from .rendering import CrawlerRenderer


# ------------------------------------------------------------------------------------------------ generators
def generator_state(rng: np.random.Generator | None) -> Mapping[str, Any] | None:
    """A copy of ``rng``'s bit-generator state (None for None), restored by ``generator_from_state``."""
    return None if rng is None else copy.deepcopy(rng.bit_generator.state)


def generator_from_state(state: Mapping[str, Any] | None) -> np.random.Generator | None:
    """A new generator in the bit-generator state ``state`` (a ``generator_state`` result; None for None)."""
    if state is None:
        return None
    try:
        bit_generator = getattr(np.random, state["bit_generator"])()
        bit_generator.state = state
    except (AttributeError, KeyError, TypeError, ValueError):
        raise ValueError(f"state['rng'] entries must be numpy bit-generator states, got {state!r}") from None
    return np.random.Generator(bit_generator)


# ---------------------------------------------------------------------------------------------------- checks
#: Action dtypes that ``check_action`` clips without converting them first.
_ACTION_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """(n,) float64 normalised commands from an action of ``shape``: finite values are clipped to [-1, 1]."""
    if isinstance(action, np.ndarray) and action.dtype in _ACTION_DTYPES:
        a = action  # the clip reads float32 / float64 as they are (float32 -> float64 is exact): no converted copy
    else:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a float array of shape {shape}, got {action!r}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got shape {a.shape}: {action!r}")
    out = np.empty(a.size)
    if not _clip_unit(a.reshape(-1), out):
        raise ValueError(f"action must be finite (a normalised belt speed in [-1, 1]), got {action!r}")
    return out


@nb.njit(cache=True)
def _clip_unit(a, out):
    """Clip ``a`` to [-1, 1] into ``out``; False if any value is NaN or infinite."""
    for i in range(a.shape[0]):
        v = a[i]
        if not math.isfinite(v):
            return False
        out[i] = min(max(v, -1.0), 1.0)
    return True


def check_state(state: Any, keys: tuple[str, ...], config: Any, rows: int) -> None:
    """One-line ``ValueError`` unless ``state`` is a ``get_state`` result of ``config`` with ``rows`` rows."""
    if not isinstance(state, Mapping) or sorted(state) != sorted(keys):
        got = sorted(state) if isinstance(state, Mapping) else type(state).__name__
        raise ValueError(f"state must be a get_state() result with the keys {sorted(keys)}, got {got}")
    if state["config"] != config:
        raise ValueError("state['config'] differs from this env's config: a state only fits an env of its config")
    if not isinstance(state["rng"], Sequence) or len(state["rng"]) != rows:
        raise ValueError(f"state['rng'] must be a list of {rows} generator states, got {state['rng']!r}")


# ------------------------------------------------------------------------------------------------ single env
class CrawlerEnv(gym.Env[np.ndarray, np.ndarray]):
    """One crawler of a batch-first task (its batch of one); see the module docstring.

    A subclass builds its config and passes it to ``__init__`` and implements the hooks ``_make_spaces``,
    ``_make_task``, ``_parse_options`` (the reset options) and ``_draw_scenario`` (the episode's scenario and
    randomization rows); ``_after_reset`` and ``_after_step`` are optional, and so are ``_EXTRA_STATE_KEYS`` with
    ``_extra_state`` / ``_check_extra_state`` / ``_set_extra_state`` for state of its own (the terrain env's
    curriculum), as in ``BatchedVectorEnv``."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}  # render_fps: the config's, in __init__
    #: What ``render()`` without a render mode warns.
    _NO_RENDER_MODE_WARNING = "You are calling render method without specifying any render mode."
    #: ``get_state`` keys of the subclass's own state, between ``"rng"`` and ``"info"`` (``_extra_state``).
    _EXTRA_STATE_KEYS: tuple[str, ...] = ()

    def __init__(self, config: Any, *, render_mode: str | None, width: int, height: int) -> None:
        """``config``: the task's validated config (``EnvConfigMixin``); the render arguments are validated here."""
        self.config = config
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": config.render_fps}
        self.observation_space, self.action_space = self._make_spaces()
        self.task = self._make_task()
        self.width, self.height = int(width), int(height)
        self._renderer: CrawlerRenderer | None = None
        self._last_info: dict[str, Any] = {}

    # ----------------------------------------------------------------------------------------------- hooks
    def _make_spaces(self) -> tuple[gym.spaces.Box, gym.spaces.Box]:
        """The (observation space, action space)."""
        raise NotImplementedError

    def _make_task(self) -> Any:
        """The task of one crawler (``draw``, ``reset``, ``observe``, ``step``, ``noisy``, the infos)."""
        raise NotImplementedError

    def _parse_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        """The validated reset options."""
        raise NotImplementedError

    def _draw_scenario(self, seed: int | None, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """The new episode's scenario row and randomization row (the task's ``draw``), from ``np_random``;
        ``seed``: the seed ``reset`` was given."""
        raise NotImplementedError

    def _after_reset(self, row: np.ndarray) -> None:
        """Called after the task's reset to the scenario ``row``, before the first observation."""

    def _after_step(self, success: bool) -> None:
        """Called after each step with its success flag."""

    def _extra_state(self) -> dict[str, Any]:
        """The subclass's own ``get_state`` entries (keys ``_EXTRA_STATE_KEYS``)."""
        return {}

    def _check_extra_state(self, state: Mapping[str, Any]) -> None:
        """Raise ``ValueError`` unless ``state``'s own entries fit (before anything is written)."""

    def _set_extra_state(self, state: Mapping[str, Any]) -> None:
        """Restore the subclass's own entries of ``state``."""

    # ------------------------------------------------------------------------------------------------- api
    @property
    def sim(self) -> BatchSimulator:
        """The underlying ``BatchSimulator(1)``."""
        return self.task.sim

    @property
    def dt(self) -> float:
        """Simulated seconds per step (``frame_skip * params.dt``), as gymnasium's MuJoCo envs define it."""
        return self.config.control_dt

    def _observe(self) -> np.ndarray:
        # The generator only where sensor noise draws from it (the task's observation ignores it otherwise).
        return self.task.observe((self.np_random,) if self.task.noisy else None)[0]

    def _set_last_info(self, info: dict[str, Any]) -> None:
        """Keep ``info`` as the last one (the renderer shows it; ``step`` needs a reset first) and render it."""
        self._last_info = info
        if self.render_mode == "human":
            self.render()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        row, draws = self._draw_scenario(seed, self._parse_options(options))
        self.task.reset(np.zeros(1, dtype=int), row[None], draws[None])
        self._after_reset(row)
        obs = self._observe()
        info = self.task.scenario_info(0)
        self._set_last_info(info)
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._last_info:
            raise RuntimeError(f"{type(self).__name__}: call reset() before step()")
        act = check_action(action, (1,))
        reward, terminated, success, terms, flags = self.task.step(act)
        obs = self._observe()
        info = self.task.step_info(0, success, terms, flags)
        self._after_step(bool(success[0]))
        self._set_last_info(info)
        return obs, float(reward[0]), bool(terminated[0]), False, info

    # ---------------------------------------------------------------------------------------------- state
    def get_state(self) -> dict[str, Any]:
        """Everything the rest of the episode depends on, as copies, for planning / model-predictive control:
        ``set_state`` of it (on this env or another one of the same config) continues bitwise as this env would.

        Keys: ``"config"`` (the task's config), ``"task"`` (the task's ``get_state``, one row: physics state,
        belt, contact displacements and stick / slip states, the task's bookkeeping and randomization),
        ``"rng"`` (a list of one bit-generator state: scenario and randomization draws, sensor noise), the
        subclass's ``_EXTRA_STATE_KEYS`` (the terrain env's ``"curriculum"``) and ``"info"`` (the last info;
        empty before the first reset). Wrappers keep their own state (e.g. ``TimeLimit``'s step count): to copy
        a wrapped env whole, ``copy.deepcopy`` it (or pickle it)."""
        return {
            "config": self.config,
            "task": self.task.get_state(),
            "rng": [generator_state(self.np_random)],
            **self._extra_state(),
            "info": copy.deepcopy(self._last_info),
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a ``get_state`` result (of this env's config); raises ``ValueError`` naming what does not fit."""
        check_state(state, ("config", "task", "rng", *self._EXTRA_STATE_KEYS, "info"), self.config, 1)
        self._check_extra_state(state)
        self.task.set_state(state["task"])
        self._np_random = generator_from_state(state["rng"][0])
        self._set_extra_state(state)
        self._last_info = copy.deepcopy(dict(state["info"]))

    def __getstate__(self) -> dict[str, Any]:
        # pickle / deepcopy carry the whole env (mid-episode too), not its window or GL context
        d = self.__dict__.copy()
        d["_renderer"] = None  # rebuilt on demand
        return d

    # --------------------------------------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(self._NO_RENDER_MODE_WARNING)
            return None
        if self._renderer is None:
            from .rendering import CrawlerRenderer

            self._renderer = CrawlerRenderer(self.width, self.height, self.render_mode, self.metadata["render_fps"])
        return self._renderer.render(self.task.sim, 0, self._last_info)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
