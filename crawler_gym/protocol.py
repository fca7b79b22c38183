"""The evaluation protocol: the one home of every default that the envs, the evaluation, the training stack, the
CLIs, the benchmarks and the tests share.

Physics constants live in :mod:`crawler_gym.physics.parameters`; this module only names which of them the protocol
uses and adds the choices that are not physics (start gaps, batch size, episode counts). It imports nothing but
``numpy`` and the parameters, so every layer can import it.
"""

from __future__ import annotations

import numpy as np

from .physics.parameters import CONCRETE, TILE

#: The env the evaluation uses unless told otherwise.
DEFAULT_ENV_ID = "CrawlerStep-v0"

#: Gap from the belt front to the step face at reset [m]. Open: from just clear of the face (0.10) to about half
#: the crawler's length (0.35), so the crawler reaches the face at every phase of its approach.
START_GAP_RANGE: tuple[float, float] = (0.10, 0.35)
#: Spacing of the start-gap grid [m]. Open: 1 cm resolves the climb's dependence on the approach phase.
GAP_GRID_STEP = 0.01
#: The 26-gap grid every published success rate is measured on: 0.10, 0.11, ..., 0.35 m.
GAP_GRID: np.ndarray = np.round(np.arange(START_GAP_RANGE[0], START_GAP_RANGE[1] + 1e-9, GAP_GRID_STEP), 4)
GAP_GRID.setflags(write=False)

#: The paper's concrete step and plastic-tile ground (Table 2), as (mu_s, mu_d).
PAPER_STEP_FRICTION: tuple[float, float] = (CONCRETE.mu_s, CONCRETE.mu_d)
PAPER_GROUND_FRICTION: tuple[float, float] = (TILE.mu_s, TILE.mu_d)

#: Sub-envs of one batched evaluation or training env. Open: the batch at which the compiled kernel's per-call
#: overhead is amortised on a 2-core machine (``benchmarks/bench_env.py`` measures it).
DEFAULT_NUM_ENVS = 256

#: Episodes per evaluated value (height, friction, world) when no grid is given. Open: a Wilson 95 % interval of
#: at most +-10 points at 50 %.
DEFAULT_EPISODES = 100

#: Validation start gaps for checkpoint selection: drawn from the grid's range but off its 1 cm points, so that
#: choosing a checkpoint on them does not choose it on the test grid. Open: 32 gaps (per height) keep a selection
#: pass over a run's checkpoints short; the seed is any seed other than the evaluation's 0.
VALIDATION_GAPS = 32
VALIDATION_SEED = 20261213


def validation_gaps(n: int = VALIDATION_GAPS, seed: int = VALIDATION_SEED) -> np.ndarray:
    """``n`` start gaps [m] drawn uniformly from :data:`START_GAP_RANGE` (seeded): the test grid's distribution,
    other gaps."""
    return np.random.default_rng(seed).uniform(START_GAP_RANGE[0], START_GAP_RANGE[1], n)
