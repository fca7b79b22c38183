"""Physics core: the paper's single crawler with Hunt-Crossley / Coulomb belt contacts (batch-first, compiled)."""

from .errors import DivergenceError, ImplausibleStateError, NonFiniteStateError, StabilityWarning
from .geometry import (
    build_orbit,
    geometric_limit_pitch,
    geometric_step_limit,
    numeric_step_limit,
    paper_step_limit,
    static_limit_curve,
)
from .parameters import (
    CONCRETE,
    DEFAULT_PARAMS,
    TILE,
    ContactLaw,
    CrawlerGeometry,
    CrawlerParams,
    Friction,
    MotorLimits,
)
from .simulate import Trajectory, climb_threshold, climbs, simulate
from .simulator import BatchSimulator, settled_pose

__all__ = [
    "BatchSimulator",
    "CONCRETE",
    "ContactLaw",
    "CrawlerGeometry",
    "CrawlerParams",
    "DEFAULT_PARAMS",
    "DivergenceError",
    "Friction",
    "ImplausibleStateError",
    "MotorLimits",
    "NonFiniteStateError",
    "StabilityWarning",
    "TILE",
    "Trajectory",
    "build_orbit",
    "climb_threshold",
    "climbs",
    "geometric_limit_pitch",
    "geometric_step_limit",
    "numeric_step_limit",
    "paper_step_limit",
    "settled_pose",
    "simulate",
    "static_limit_curve",
]
