"""Gymnasium environments of crawler_gym: ``CrawlerStep-v0`` and ``CrawlerStepRandomized-v0`` (single and native
vector version); the terrain envs ``CrawlerStairs-v0`` / ``CrawlerTerrain-v0`` are in ``crawler_terrain``.

Layout: ``base.py`` (what the single and vector envs share; ``CrawlerEnv``, the single-env base),
``batched_vector_env.py`` (``BatchedVectorEnv``, the vector-env base), ``config.py`` (config plumbing and the
episode rules), ``task.py`` (``BatchTask``, the batch-first task base), ``randomization.py`` and ``curriculum.py``;
per task its config and task (``step_task.py``, ``terrain_task.py``) and its envs (``crawler_step.py`` with
``crawler_step_vector.py``, ``crawler_terrain.py``), whose docstrings are the env cards.
"""

from .crawler_step import (
    CRAWLER_STEP_MAX_EPISODE_STEPS,
    MAX_EPISODE_STEPS,
    CrawlerStepConfig,
    CrawlerStepEnv,
    CrawlerStepTask,
)
from .crawler_step_vector import CrawlerStepVectorEnv
from .randomization import EVERYTHING_TOGETHER, DomainRandomization, draw_randomization

__all__ = [
    "CRAWLER_STEP_MAX_EPISODE_STEPS",
    "EVERYTHING_TOGETHER",
    "MAX_EPISODE_STEPS",
    "CrawlerStepConfig",
    "CrawlerStepEnv",
    "CrawlerStepTask",
    "CrawlerStepVectorEnv",
    "DomainRandomization",
    "draw_randomization",
]
