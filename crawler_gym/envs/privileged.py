"""The privileged observation of ``CrawlerStep-v0`` (``privileged_obs=True``): what the simulator knows and a real
crawler does not, appended after the 9 sensed columns as a teacher's (or an asymmetric critic's) input. The columns,
in order (``PRIVILEGED_OBS_NAMES``; the env card in ``crawler_step.py`` has the table): the true state of the sensed
components (the command is known already), the episode's physics draws and latency (``randomization.DRAW_ORDER``),
the commands already sent and still in the latency queue, and the scenario's frictions. ``CrawlerStepTask``
assembles them (``privileged_columns``)."""

from __future__ import annotations

import numpy as np

from ..physics.parameters import MU_MAX
from .randomization import DRAW_ORDER, LATENCY_LIMITS, OBS_NAMES, OFFSET_LIMITS, OFFSETS, SCALE_LIMITS

PRIVILEGED_STATE = tuple(f"true_{n}" for n in OBS_NAMES if n != "belt_command")
#: Queued commands shown: the registered latency range's longest delay (0-3 steps, ``EVERYTHING_TOGETHER``); a
#: longer latency's later commands are not shown.
PRIVILEGED_QUEUE = 3
#: The physics draws and the latency: the first ``N_DRAWS`` columns of ``DRAW_ORDER``.
N_DRAWS = DRAW_ORDER.index("latency_steps") + 1
PRIVILEGED_FRICTIONS = ("step_mu_s", "step_mu_d", "ground_mu_s", "ground_mu_d")
PRIVILEGED_OBS_NAMES = (
    *PRIVILEGED_STATE,
    *DRAW_ORDER[:N_DRAWS],
    *(f"queued_command_{k}" for k in range(1, PRIVILEGED_QUEUE + 1)),
    *PRIVILEGED_FRICTIONS,
)
#: The sensed column of each true-state column.
TRUE_COLUMNS = np.array([OBS_NAMES.index(n[len("true_") :]) for n in PRIVILEGED_STATE])
_DRAW_LIMITS = [OFFSET_LIMITS if n in OFFSETS else SCALE_LIMITS for n in DRAW_ORDER[: N_DRAWS - 1]] + [LATENCY_LIMITS]


def privileged_bounds(obs_low: np.ndarray, obs_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the privileged columns: the sensed bounds ``obs_low`` / ``obs_high`` for the true state, the
    draws' allowed ranges, a command's [-1, 1], friction's [0, MU_MAX]."""
    n_fric = len(PRIVILEGED_FRICTIONS)
    low = np.concatenate(
        [obs_low[TRUE_COLUMNS], [lo for lo, _ in _DRAW_LIMITS], -np.ones(PRIVILEGED_QUEUE), np.zeros(n_fric)]
    )
    high = np.concatenate(
        [obs_high[TRUE_COLUMNS], [hi for _, hi in _DRAW_LIMITS], np.ones(PRIVILEGED_QUEUE), np.full(n_fric, MU_MAX)]
    )
    return low, high


def privileged_columns(
    true: np.ndarray, draws: np.ndarray, queue: np.ndarray, frictions: np.ndarray, low: np.ndarray, high: np.ndarray
) -> np.ndarray:
    """(B, len(PRIVILEGED_OBS_NAMES)) float32: the true state (B, 8), the draws (B, >= N_DRAWS), the latency queue
    (B, >= PRIVILEGED_QUEUE) and the frictions (B, 4), clipped to ``low`` / ``high``."""
    cols = np.concatenate([true, draws[:, :N_DRAWS], queue[:, :PRIVILEGED_QUEUE], frictions], axis=1)
    return np.clip(cols, low, high).astype(np.float32)
