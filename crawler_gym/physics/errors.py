"""What a flagged ``status`` means: the status codes of ``BatchSimulator``, the errors a diverged crawler raises, and
the warning for a time step beyond the integrator's measured range.
"""

from __future__ import annotations

import numpy as np

from .layout import EDGE_OVERFLOW, IMPLAUSIBLE, NON_FINITE, OK

#: Codes of ``BatchSimulator.status``: 0 healthy; 1 the state turned NaN or infinite; 2 physically impossible
#: (kinetic energy above ``kernel.energy_cap``: more than the drive and the deepest fall in the scene can give).
#: 3 more convex terrain corners touched the belt at once than the crawler has edge slots.
STATUS_OK, STATUS_NON_FINITE, STATUS_IMPLAUSIBLE = OK, NON_FINITE, IMPLAUSIBLE
STATUS_EDGE_OVERFLOW = EDGE_OVERFLOW


class StabilityWarning(UserWarning):
    """A crawler's ``stability_number`` exceeds ``STABILITY_LIMIT``: its time step is beyond what the integrator
    was measured to handle for its contact stiffness and mass."""


class DivergenceError(FloatingPointError):
    """A crawler's state diverged (``status`` != 0; the kernel froze it)."""


class NonFiniteStateError(DivergenceError):
    """Raised when a crawler's state turned NaN or infinite (``status`` 1)."""


class ImplausibleStateError(DivergenceError):
    """Raised when a crawler reached a physically impossible kinetic energy (``status`` 2)."""


class EdgeSlotsExceededError(RuntimeError):
    """Raised when more convex terrain corners touched a crawler's belt at once than it has edge slots (``status``
    3; the crawler is frozen). Use ``BatchSimulator(edge_slots=...)``."""


def raise_diverged(status: np.ndarray, what: str = "batch entries") -> None:
    """Raise the ``DivergenceError`` of the flagged ``status`` entries (``what``: how to name them), or the
    ``EdgeSlotsExceededError`` of crawlers out of edge slots."""
    over = np.flatnonzero(status == STATUS_EDGE_OVERFLOW).tolist()
    if over:
        raise EdgeSlotsExceededError(
            f"more convex terrain corners touched the belt at once than the crawler has edge slots in {what} {over}; "
            "use a larger BatchSimulator(edge_slots=...)"
        )
    nonfin = np.flatnonzero(status == STATUS_NON_FINITE).tolist()
    implaus = np.flatnonzero(status == STATUS_IMPLAUSIBLE).tolist()
    if nonfin:
        extra = f"; physically impossible energy in {implaus}" if implaus else ""
        raise NonFiniteStateError(f"crawler state became non-finite in {what} {nonfin}{extra}")
    raise ImplausibleStateError(
        f"crawler state became physically impossible (kinetic energy above kernel.energy_cap: the integrator lost "
        f"stability, see CrawlerParams.stability_number) in {what} {implaus}"
    )
