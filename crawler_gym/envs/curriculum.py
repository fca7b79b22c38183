"""Terrain curriculum: a difficulty level per sub-env, moved on every episode end (as legged_gym's
``_update_terrain_curriculum`` does inside ``reset_idx``), and an SB3 callback that logs the mean level.

Levels run from 0 to ``n_levels - 1``; ``TerrainTaskConfig.level_value`` maps a level linearly onto the stair
rise range (``CrawlerStairs-v0``) or the course difficulty range (``CrawlerTerrain-v0``). When an episode ends:

- success: one level up; a success at the top level sends the sub-env to a uniformly drawn level (legged_gym
  does the same so that solved sub-envs keep the lower levels in the training data instead of all piling up at the
  top);
- failure (tipped, backed off, diverged) or time-out without success: one level down (not below 0).

Initial levels are drawn uniformly in ``[0, max_init_level]`` (at the first reset and after a reseed). All draws
come from each sub-env's own generator, just before its scenario draw (the level shapes the scenario), so sub-env
``i`` follows the single env seeded alike.

Turn it on with the env argument ``curriculum=True`` (``gym.make``, ``gym.make_vec``, or a training config's
``env_kwargs``). Every info carries ``level`` (the episode's level); the vector env's infos carry it per sub-env
and ``CurriculumLogCallback`` writes the mean over the sub-envs' current levels to TensorBoard as
``curriculum/mean_level`` (and the mean level fraction as ``curriculum/mean_difficulty``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def initial_level(rng: np.random.Generator, max_init_level: int) -> int:
    """A first level, uniform in [0, ``max_init_level``]."""
    return int(rng.integers(0, max_init_level + 1))


def next_level(level: int, success: bool, n_levels: int, rng: np.random.Generator) -> int:
    """The level after an episode at ``level`` that ended with ``success`` (see the module docstring). Always
    draws one integer from ``rng`` (so the generator advances alike whatever the outcome)."""
    resample = int(rng.integers(0, n_levels))
    if success:
        return resample if level >= n_levels - 1 else level + 1
    return max(level - 1, 0)


def update_levels(levels: np.ndarray, success: np.ndarray, n_levels: int, rngs) -> np.ndarray:
    """Batch form of ``next_level``: (K,) levels and outcomes, one generator per row."""
    return np.array(
        [next_level(int(lv), bool(s), n_levels, r) for lv, s, r in zip(levels, success, rngs, strict=True)],
        dtype=np.int64,
    )


def _make_callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    class CurriculumLogCallback(BaseCallback):
        """Logs ``curriculum/mean_level`` (mean of the ``level`` info over the sub-envs, each sub-env's latest)
        and ``curriculum/mean_difficulty`` (that level as a fraction of the top level) every rollout."""

        def __init__(self, n_levels: int | None = None, verbose: int = 0) -> None:
            super().__init__(verbose)
            self.n_levels = n_levels
            self.levels: np.ndarray | None = None
            self.history: list[tuple[int, float]] = []

        def _on_step(self) -> bool:
            infos: list[dict[str, Any]] = self.locals.get("infos") or []
            if self.levels is None:
                self.levels = np.full(len(infos), np.nan)
            for i, info in enumerate(infos):
                if "level" in info:
                    self.levels[i] = info["level"]
            return True

        def _on_rollout_end(self) -> None:
            if self.levels is None or np.all(np.isnan(self.levels)):
                return
            mean = float(np.nanmean(self.levels))
            self.history.append((self.num_timesteps, mean))
            self.logger.record("curriculum/mean_level", mean)
            n = self.n_levels
            if n is None:
                try:
                    n = int(self.training_env.get_attr("config")[0].n_levels)
                except Exception:  # an env without a terrain config: the level alone
                    n = None
            if n:
                self.logger.record("curriculum/mean_difficulty", mean / (n - 1))

    return CurriculumLogCallback


def __getattr__(name: str):
    # SB3 (and torch) load only when the callback is asked for: the envs do not need them.
    if name == "CurriculumLogCallback":
        cls = _make_callback_class()
        globals()[name] = cls
        return cls
    raise AttributeError(name)
