"""crawler_gym: a physically validated Gymnasium environment for a tracked crawler climbing a step."""

from .envs import CrawlerStepEnv, CrawlerStepVectorEnv
from .envs.crawler_step import MAX_EPISODE_STEPS as _MAX_EPISODE_STEPS
from .physics import (
    CONCRETE,
    DEFAULT_PARAMS,
    TILE,
    BatchSimulator,
    ContactLaw,
    CrawlerGeometry,
    CrawlerParams,
    Friction,
    MotorLimits,
    Trajectory,
    climb_threshold,
    geometric_step_limit,
    simulate,
)

__version__ = "0.1.0"


def _register_envs() -> None:
    # gym.make("crawler_gym:CrawlerStep-v0") imports this module first; guard against a second registration
    # (re-import, importlib.reload), which gymnasium would warn about.
    from gymnasium.envs.registration import register, registry

    from .envs.randomization import EVERYTHING_TOGETHER, EVERYTHING_TOGETHER_TERRAIN

    # Variants of one task share the entry points and differ in their kwargs (as gymnasium's
    # BipedalWalkerHardcore-v3 does): CrawlerStepRandomized-v0 is CrawlerStep-v0 with issue 7's "everything
    # together" domain randomization (crawler_gym.envs.randomization).
    variants = {"CrawlerStep-v0": {}, "CrawlerStepRandomized-v0": {"randomization": EVERYTHING_TOGETHER}}
    for env_id, kwargs in variants.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="crawler_gym.envs.crawler_step:CrawlerStepEnv",
                vector_entry_point="crawler_gym.envs.crawler_step_vector:CrawlerStepVectorEnv",
                max_episode_steps=_MAX_EPISODE_STEPS,
                kwargs=kwargs,
            )
    # The terrain envs: one entry point, the task picked by ``kind`` (crawler_gym.envs.crawler_terrain).
    from .envs.crawler_terrain import MAX_EPISODE_STEPS as terrain_steps

    # Their randomized variants: issue 7's "everything together" world with the height scan's noise in place of the
    # step env's range-sensor readings (crawler_gym.envs.randomization.EVERYTHING_TOGETHER_TERRAIN).
    for env_id, kind, extra in (
        ("CrawlerStairs-v0", "stairs", {}), ("CrawlerTerrain-v0", "course", {}),
        ("CrawlerStairsRandomized-v0", "stairs", {"randomization": EVERYTHING_TOGETHER_TERRAIN}),
        ("CrawlerTerrainRandomized-v0", "course", {"randomization": EVERYTHING_TOGETHER_TERRAIN}),
    ):  # fmt: skip
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="crawler_gym.envs.crawler_terrain:CrawlerTerrainEnv",
                vector_entry_point="crawler_gym.envs.crawler_terrain:CrawlerTerrainVectorEnv",
                max_episode_steps=terrain_steps[kind],
                kwargs={"kind": kind, **extra},
            )


_register_envs()

__all__ = [
    "BatchSimulator", "CONCRETE", "ContactLaw", "CrawlerGeometry", "CrawlerParams", "CrawlerStepEnv",
    "CrawlerStepVectorEnv", "DEFAULT_PARAMS", "Friction", "MotorLimits", "TILE", "Trajectory", "__version__",
    "climb_threshold", "geometric_step_limit", "simulate",
]  # fmt: skip
