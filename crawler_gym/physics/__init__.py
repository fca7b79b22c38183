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

# The public names, by the module they come from.
__all__ = ["DivergenceError", "ImplausibleStateError", "NonFiniteStateError", "StabilityWarning"]
__all__ += ["build_orbit", "geometric_limit_pitch", "geometric_step_limit", "numeric_step_limit", "paper_step_limit"]
__all__ += ["static_limit_curve"]
__all__ += ["CONCRETE", "DEFAULT_PARAMS", "TILE", "ContactLaw", "CrawlerGeometry", "CrawlerParams", "Friction"]
__all__ += ["MotorLimits", "Trajectory", "climb_threshold", "climbs", "simulate", "BatchSimulator", "settled_pose"]
