"""Deprecated import path: the evaluation command line is :mod:`crawler_gym.evaluation.cli` (``crawler-gym
evaluate``), the evaluation itself :mod:`crawler_gym.evaluation.evaluate`, the runner
:mod:`crawler_gym.evaluation.runner`. This module only re-exports their names for code that still imports them
from here."""

from __future__ import annotations

import sys
import warnings

from ..cli_args import parse_friction, parse_range
from ..evaluation.cli import build_parser, main, parse_env_kwargs, parse_heights
from ..evaluation.runner import DEFAULT_ENV_ID, NamedPolicy, Scenario, load_policies, run_episodes, start_gaps
from ..evaluation.statistics import fit_height_50, height_at_rate, wilson_interval
from ..evaluation.sweeps import (
    DEFAULT_GROUND_FRICTION,
    DEFAULT_STEP_FRICTION,
    EPISODE_COLUMNS,
    FRICTION_COLUMNS,
    HEIGHT_COLUMNS,
    PROFILE_COLUMNS,
)
from ..physics.parameters import PAPER_STATIC_LIMIT

__all__ = [
    "DEFAULT_ENV_ID",
    "DEFAULT_GROUND_FRICTION",
    "DEFAULT_STEP_FRICTION",
    "EPISODE_COLUMNS",
    "FRICTION_COLUMNS",
    "HEIGHT_COLUMNS",
    "PAPER_STATIC_LIMIT",
    "PROFILE_COLUMNS",
    "NamedPolicy",
    "Scenario",
    "build_parser",
    "fit_height_50",
    "height_at_rate",
    "load_policies",
    "main",
    "parse_env_kwargs",
    "parse_friction",
    "parse_heights",
    "parse_range",
    "run_episodes",
    "start_gaps",
    "wilson_interval",
]

warnings.warn(
    "crawler_gym.training.evaluate is deprecated: import from crawler_gym.evaluation (cli, evaluate, runner)",
    DeprecationWarning,
    stacklevel=2,
)

if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
