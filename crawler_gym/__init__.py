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

    if "CrawlerStep-v0" not in registry:
        register(
            id="CrawlerStep-v0",
            entry_point="crawler_gym.envs.crawler_step:CrawlerStepEnv",
            vector_entry_point="crawler_gym.envs.crawler_step_vector:CrawlerStepVectorEnv",
            max_episode_steps=_MAX_EPISODE_STEPS,
        )


_register_envs()

__all__ = [
    "BatchSimulator", "CONCRETE", "ContactLaw", "CrawlerGeometry", "CrawlerParams", "CrawlerStepEnv",
    "CrawlerStepVectorEnv", "DEFAULT_PARAMS", "Friction", "MotorLimits", "TILE", "Trajectory", "__version__",
    "climb_threshold", "geometric_step_limit", "simulate",
]  # fmt: skip
