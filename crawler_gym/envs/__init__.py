"""Gymnasium environments of crawler_gym: ``CrawlerStep-v0`` (single and native vector version)."""

from .crawler_step import MAX_EPISODE_STEPS, CrawlerStepConfig, CrawlerStepEnv, CrawlerStepTask
from .crawler_step_vector import CrawlerStepVectorEnv

__all__ = ["MAX_EPISODE_STEPS", "CrawlerStepConfig", "CrawlerStepEnv", "CrawlerStepTask", "CrawlerStepVectorEnv"]
