"""crawler_gym.protocol is the one home of the shared defaults: its values are the protocol's, and the evaluation,
its commands and the env use exactly them (a literal re-typed somewhere and changed there fails here)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from crawler_gym import protocol
from crawler_gym.cli_args import parse_friction, parse_range
from crawler_gym.protocol import (
    DEFAULT_ENV_ID,
    DEFAULT_EPISODES,
    DEFAULT_NUM_ENVS,
    GAP_GRID,
    PAPER_GROUND_FRICTION,
    PAPER_STEP_FRICTION,
    START_GAP_RANGE,
)


def test_the_protocol_values():
    assert len(GAP_GRID) == 26 and GAP_GRID[0] == 0.10 and GAP_GRID[-1] == 0.35
    np.testing.assert_allclose(np.diff(GAP_GRID), 0.01, atol=1e-12)
    assert not GAP_GRID.flags.writeable
    assert START_GAP_RANGE == (0.10, 0.35)
    assert PAPER_STEP_FRICTION == (1.44, 1.2) and PAPER_GROUND_FRICTION == (0.6, 0.5)  # Table 2: concrete, tile
    assert DEFAULT_ENV_ID == "CrawlerStep-v0" and DEFAULT_NUM_ENVS == 256 and DEFAULT_EPISODES == 100
    v = protocol.validation_gaps()
    assert len(v) == protocol.VALIDATION_GAPS and v.min() >= 0.10 and v.max() <= 0.35
    assert np.abs(v[:, None] - GAP_GRID[None, :]).min() > 1e-6  # off the test grid
    np.testing.assert_array_equal(v, protocol.validation_gaps())  # seeded


def test_the_env_draws_start_gaps_from_the_protocol_range():
    from crawler_gym.evaluation.runner import env_config

    assert tuple(env_config(DEFAULT_ENV_ID).start_gap_range) == START_GAP_RANGE


def test_the_evaluation_names_are_the_protocol_values():
    from crawler_gym.evaluation import runner, sweeps

    assert runner.DEFAULT_ENV_ID is DEFAULT_ENV_ID
    assert sweeps.DEFAULT_STEP_FRICTION is PAPER_STEP_FRICTION
    assert sweeps.DEFAULT_GROUND_FRICTION is PAPER_GROUND_FRICTION
    # The grid spec the commands take gives exactly the protocol's grid.
    assert runner.GAP_GRID_SPEC == "0.10:0.35:0.01"
    np.testing.assert_array_equal(parse_range(runner.GAP_GRID_SPEC, "--gaps", low_open=False), GAP_GRID)


def _defaults(func) -> dict:
    return {k: p.default for k, p in inspect.signature(func).parameters.items()}


def test_the_evaluation_functions_default_to_the_protocol():
    from crawler_gym.evaluation import evaluate, robustness, runner, seeds, sweeps

    d = _defaults(runner.run_episodes)
    assert d["num_envs"] == DEFAULT_NUM_ENVS and d["env_id"] == DEFAULT_ENV_ID
    d = _defaults(evaluate.evaluate_policies)
    assert d["episodes"] == DEFAULT_EPISODES and d["num_envs"] == DEFAULT_NUM_ENVS and d["env_id"] == DEFAULT_ENV_ID
    assert d["step_friction"] == PAPER_STEP_FRICTION and d["ground_friction"] == PAPER_GROUND_FRICTION
    for func in (robustness.run_suite, robustness.constant_speed_reference):
        d = _defaults(func)
        assert d["num_envs"] == DEFAULT_NUM_ENVS and d["env_id"] == DEFAULT_ENV_ID
        assert d["step_friction"] == PAPER_STEP_FRICTION and d["ground_friction"] == PAPER_GROUND_FRICTION
    d = _defaults(seeds.evaluate_run)
    assert d["num_envs"] == DEFAULT_NUM_ENVS and d["env_id"] == DEFAULT_ENV_ID
    for func in (sweeps.height_sweep, sweeps.friction_sweep, sweeps.speed_profiles):
        assert _defaults(func)["env_id"] == DEFAULT_ENV_ID


def test_the_evaluate_command_defaults_to_the_protocol():
    from crawler_gym.evaluation import cli

    args = cli.build_parser().parse_args([])
    assert parse_friction(args.step_friction, "--step-friction") == PAPER_STEP_FRICTION
    assert parse_friction(args.ground_friction, "--ground-friction") == PAPER_GROUND_FRICTION
    assert args.env_id == DEFAULT_ENV_ID and args.episodes == DEFAULT_EPISODES and args.num_envs == DEFAULT_NUM_ENVS


@pytest.mark.parametrize("module", ["robustness", "seeds"])
def test_the_robustness_and_seeds_commands_default_to_the_protocol(module):
    import importlib

    mod = importlib.import_module(f"crawler_gym.evaluation.{module}")
    argv = ["--group", "a=baseline"] if module == "seeds" else []
    args = mod.build_parser().parse_args(argv)
    assert args.num_envs == DEFAULT_NUM_ENVS
    np.testing.assert_array_equal(parse_range(args.gaps, "--gaps", low_open=False), GAP_GRID)


def test_crawler_gym_all_defaults_to_the_protocol():
    from crawler_gym.cli import build_parser

    args = build_parser().parse_args(["all"])
    assert args.episodes == DEFAULT_EPISODES and args.num_envs == DEFAULT_NUM_ENVS
