"""Gymnasium environments of crawler_gym: ``CrawlerStep-v0`` and ``CrawlerStepRandomized-v0`` (single and native
vector version)."""

from .crawler_step import MAX_EPISODE_STEPS, CrawlerStepConfig, CrawlerStepEnv, CrawlerStepTask
from .crawler_step_vector import CrawlerStepVectorEnv
from .randomization import EVERYTHING_TOGETHER, DomainRandomization, draw_randomization

__all__ = [
    "EVERYTHING_TOGETHER", "MAX_EPISODE_STEPS", "CrawlerStepConfig", "CrawlerStepEnv", "CrawlerStepTask",
    "CrawlerStepVectorEnv", "DomainRandomization", "draw_randomization",
]  # fmt: skip
