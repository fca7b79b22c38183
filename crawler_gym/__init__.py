"""crawler_gym: a physically validated Gymnasium environment for a tracked crawler climbing a step."""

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

__all__ = [
    "BatchSimulator", "CONCRETE", "ContactLaw", "CrawlerGeometry", "CrawlerParams", "DEFAULT_PARAMS", "Friction",
    "MotorLimits", "TILE", "Trajectory", "__version__", "climb_threshold", "geometric_step_limit", "simulate",
]  # fmt: skip
