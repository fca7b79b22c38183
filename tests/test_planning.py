"""The privileged planner: its settings, its rollouts under the env's own rules (bitwise the env's trajectory), its
score's ranking, reproducibility per seed, a climb that no constant speed makes, and the ceiling command."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401
from crawler_gym.evaluation import ceiling
from crawler_gym.evaluation.runner import Scenario, load_policies, run_episodes
from crawler_gym.planning import PlannerConfig, PlannerPolicy, Rollouts, SamplingPlanner, score
from crawler_gym.planning.sampling import knot_matrix
from crawler_gym.policies import ConstantSpeedPolicy
from crawler_gym.protocol import PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION

#: A small budget for the tests that only check plumbing (not strength).
TINY = "planner:samples=4,horizon=0.2,knots=3,replan_every=5"


def _scenario(height: float, gap: float) -> Scenario:
    return Scenario(height, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, gap)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"method": "mppi"}, "planner method must be one of sampling, cem"),
        ({"samples": 1}, r"planner samples must be an int in \[2, 100000\]"),
        ({"horizon": 0.0}, r"planner horizon must be a number in \[0.02, 30.0\]"),
        ({"noise": -0.1}, "planner noise"),
        ({"knots": 1.5}, "planner knots must be an int"),
        ({"method": "cem", "samples": 4, "elites": 0.1}, "at least 1 elite"),
        ({"seed": -1}, "planner seed must be an int >= 0"),
    ],
)
def test_config_errors_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlannerConfig(**kwargs)


def test_spec_round_trip_and_errors():
    cfg = PlannerConfig.from_spec("planner:samples=64,horizon=1.5,method=cem")
    assert (cfg.samples, cfg.horizon, cfg.method) == (64, 1.5, "cem")
    assert PlannerConfig.from_spec(cfg.spec()) == cfg
    assert PlannerConfig.from_spec("planner") == PlannerConfig()
    with pytest.raises(ValueError, match="key one of method, samples"):
        PlannerConfig.from_spec("planner:speed=3")
    with pytest.raises(ValueError, match="samples must be a number"):
        PlannerConfig.from_spec("planner:samples=many")
    assert isinstance(load_policies([TINY])[0].policy, PlannerPolicy)


def test_knots_interpolate_linearly():
    w = knot_matrix(3, 5)
    np.testing.assert_allclose(np.array([0.0, 1.0, 0.0]) @ w, [0.0, 0.5, 1.0, 0.5, 0.0])
    np.testing.assert_allclose(w.sum(axis=0), 1.0)


def test_score_ranks_climb_then_running_then_failure():
    s = score(
        success=np.array([True, True, False, False, False, False]),
        failed=np.array([False, False, False, False, True, True]),
        end_step=np.array([10, 40, 50, 50, 5, 45]),
        horizon=50,
        progress=np.array([0.0, 0.0, 0.5, 0.1, 1.0, 1.0]),
        max_pitch=np.array([1.0, 1.0, 0.2, 0.2, 1.4, 1.4]),
        pitch_limit=1.396,
        progress_scale=0.3,
    )
    assert list(np.argsort(-s)) == [0, 1, 2, 3, 5, 4]  # sooner climb, later climb, more progress, later failure
    assert 2 < s[1] < s[0] <= 3 and 1 <= s[3] < s[2] < 2 and 0 <= s[4] < s[5] < 1


@pytest.mark.parametrize("env_id", ["CrawlerStepRandomized-v0", "CrawlerStairs-v0"])
def test_rollout_is_bitwise_the_env(env_id):
    """A sequence simulated by the planner's rollouts ends in exactly the state the env reaches with it."""
    env = gym.make_vec(env_id, num_envs=2)
    env.reset(seed=3)
    for _ in range(30):  # mid-episode, belt moving, contacts and (randomized) latency queue filled
        env.step(np.full((2, 1), 0.6, dtype=np.float32))
    task = env.unwrapped.task
    ro = Rollouts(task, 6)
    ro.load(task, np.array([1, 0]), 3)
    seq = np.linspace(-0.3, 1.0, 20)
    actions = np.tile(seq, (6, 1))
    ro.run(actions)
    for a in seq:
        env.step(np.full((2, 1), a, dtype=np.float32))
    np.testing.assert_array_equal(ro.task.sim.state[0], task.sim.state[1])
    np.testing.assert_array_equal(ro.task.sim.state[3], task.sim.state[0])
    np.testing.assert_array_equal(ro.task.sim.belt[5], task.sim.belt[0])
    env.close()


def test_same_seed_same_plan_whatever_the_batch():
    """An episode's commands depend on its own key and state, not on which episodes share the batch."""
    alone = run_episodes(PlannerPolicy.from_spec(TINY), [_scenario(0.15, 0.2)], num_envs=1)
    pol = PlannerPolicy.from_spec(TINY)
    both = run_episodes(pol, [_scenario(0.15, 0.2), _scenario(0.15, 0.3)], num_envs=2)
    again = run_episodes(PlannerPolicy.from_spec(TINY), [_scenario(0.15, 0.2), _scenario(0.15, 0.3)], num_envs=2)
    assert alone["steps"][0] == both["steps"][0] and alone["outcome"][0] == both["outcome"][0]
    assert list(both["steps"]) == list(again["steps"]) and pol.planner.rollout_steps > 0


def test_single_env_and_errors():
    env = gym.make("CrawlerStep-v0")
    obs, _ = env.reset(seed=0, options={"step_height": 0.1})
    pol = PlannerPolicy.from_spec(TINY)
    with pytest.raises(RuntimeError, match="call bind_env"):
        pol.predict(obs)
    pol.bind_env(env)
    act, _ = pol.predict(obs, episode_start=np.array([True]))
    assert act.shape == (1,) and -1 <= act[0] <= 1
    env.step(act)
    with pytest.raises(TypeError, match="not a crawler_gym env"):
        pol.bind_env(gym.make("CartPole-v1"))
    env.close()


def test_warm_start_shift_holds_the_last_command():
    planner = SamplingPlanner(PlannerConfig(samples=2, horizon=0.1, knots=2), 0.02)
    planner.reset(np.array([7]))
    planner._nominal[7] = np.arange(5.0)
    planner.shift(np.array([7]), 2)
    np.testing.assert_array_equal(planner.sequence(7), [2.0, 3.0, 4.0, 4.0, 4.0])


@pytest.mark.slow
def test_planner_climbs_what_no_constant_speed_climbs():
    """175 mm on the paper's frictions: every constant speed from 0.1 to 0.6 m/s fails, the planner climbs."""
    gaps = (0.15, 0.3)
    scen = [_scenario(0.175, g) for g in gaps]
    for speed in (0.1, 0.2, 0.3, 0.45, 0.6):
        got = run_episodes(ConstantSpeedPolicy(speed), scen, num_envs=len(scen))
        assert not got["success"].any(), speed
    got = run_episodes(PlannerPolicy(), scen, num_envs=len(scen))
    assert got["success"].all(), got["outcome"]


def test_ceiling_writes_resumes_and_refuses_other_settings(tmp_path):
    out = tmp_path / "c"
    args = ["--step-height", "0.1", "0.12", "--start-gaps", "0.2", "--planner", TINY, "--out", str(out)]
    summary = ceiling.main([*args, "--no-progress"])
    rows = list(csv.DictReader((out / "ceiling.csv").open()))
    assert [r["value"] for r in rows] == ["0.1", "0.12"] and {r["env_id"] for r in rows} == {"CrawlerStep-v0"}
    assert summary["per_value"][0]["episodes"] == 1 and (out / "summary.md").is_file()
    assert json.loads((out / "summary.json").read_text())["cost"]["rollout_steps_per_control_step"] > 0
    # Killed after the first episode: the rerun does only the second one.
    lines = (out / "ceiling.csv").read_text().splitlines()
    (out / "ceiling.csv").write_text("\n".join(lines[:2]) + "\n")
    ceiling.main([*args, "--no-progress"])
    rows = list(csv.DictReader((out / "ceiling.csv").open()))
    assert [r["value"] for r in rows] == ["0.1", "0.12"]
    with pytest.raises(SystemExit) as err:
        ceiling.main(["--step-height", "0.13", "--start-gaps", "0.2", "--planner", TINY, "--out", str(out)])
    assert err.value.code == 2


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--rise", "0.15"], "--rise does not apply to CrawlerStep-v0"),
        (["--step-height", "0.9"], "--step-height must be in [0, 0.4]"),
        (["--env", "Nope-v0", "--step-height", "0.1"], "is not a registered env id"),
        (["--env", "CrawlerStairs-v0"], "--rise is required"),
        (["--step-height", "0.1", "--planner", "planner:samples=0"], "planner samples must be an int"),
        (["--env", "CrawlerTerrain-v0", "--difficulty", "0.5", "--start-gaps", "0.2"], "does not apply"),
        (["--step-height", "0.1", "--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
        (["--step-height", "0.1", "--env-kwargs", '{"privileged_obs": 3}'], "privileged_obs must be True or False"),
        (["--step-height", "0.1", "--env-kwargs", '{"nope": 1}'], "unknown argument 'nope'"),
        (["--step-height", "0.1", "--start-gaps", "0.2", "--planner", "nope.zip"], "policy file not found: nope.zip"),
        (["--env", "CrawlerTerrain-v1", "--difficulty", "1.5"], "--difficulty must be in [0, 1]"),
    ],
)
def test_ceiling_cli_errors(tmp_path, argv, message):
    run = subprocess.run(
        [sys.executable, "-m", "crawler_gym.evaluation.ceiling", *argv, "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert message in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr


def test_prior_rows_are_the_policy_in_closed_loop():
    """A prior row with no offset applies exactly what the policy commands on the env's own observations."""
    from crawler_gym.policies import load_policy, shipped_model

    policy = load_policy(shipped_model(), backend="numpy")
    env = gym.make_vec("CrawlerStep-v0", num_envs=1)
    obs, _ = env.reset(seed=0, options={"step_height": 0.18, "start_gap": 0.2})
    task = env.unwrapped.task
    ro = Rollouts(task, 2)
    ro.load(task, np.array([0]), 2)
    _, applied = ro.run(np.zeros((2, 40)), policy, np.array([0]))
    for h in range(40):
        act, _ = policy.predict(obs, deterministic=True)
        assert np.float32(act[0, 0]) == np.float32(applied[0, h]), h
        obs, *_ = env.step(np.asarray(act, dtype=np.float32))
    np.testing.assert_array_equal(ro.task.sim.state[0], task.sim.state[0])
    assert not applied[1].any()  # the open-loop row held its zero command
    env.close()


def test_prior_spec_errors():
    with pytest.raises(ValueError, match="neither a shipped model nor a model path"):
        PlannerPolicy.from_spec("planner:prior=no_such_model").bind_env(gym.make("CrawlerStep-v0"))


def test_planner_runs_in_the_terrain_sweep():
    from crawler_gym.evaluation.terrain_sweeps import parse_policies, run_sweep

    (named,) = parse_policies([TINY])
    rows = run_sweep("stairs", named.policy, [0.12], episodes=1, seed=0)
    assert rows[0]["episodes"] == 1 and named.policy.planner.rollout_steps > 0


def test_commit_follows_a_climbing_plan_without_replanning():
    """Once a plan climbs it is followed open loop (bitwise the env, so it climbs); with commit off the planner
    keeps replanning, at a higher cost, to the same outcome here."""
    scen = [_scenario(0.12, 0.12)]
    spec = "planner:samples=8,horizon=2.0,knots=5"
    committed = PlannerPolicy.from_spec(spec)
    free = PlannerPolicy.from_spec(spec + ",commit=false")
    a = run_episodes(committed, scen, num_envs=1)
    b = run_episodes(free, scen, num_envs=1)
    assert a["success"][0] and b["success"][0]
    assert committed.planner.rollout_steps < free.planner.rollout_steps
    assert PlannerConfig.from_spec("planner:commit=false").spec() == "planner:commit=false"
    with pytest.raises(ValueError, match="commit must be true or false"):
        PlannerConfig.from_spec("planner:commit=maybe")


def test_prior_under_sensor_noise_is_reproducible():
    scen = [_scenario(0.17, 0.2)]
    spec = "planner:samples=6,horizon=0.5,knots=3,prior=crawler_step_robust,prior_samples=2"
    env_id = "CrawlerStepRandomized-v0"
    runs = [run_episodes(PlannerPolicy.from_spec(spec), scen, num_envs=1, env_id=env_id) for _ in range(2)]
    assert runs[0]["steps"][0] == runs[1]["steps"][0] and runs[0]["outcome"][0] == runs[1]["outcome"][0]


def test_ceiling_runs_a_policy_on_the_same_episodes(tmp_path):
    summary = ceiling.main(
        ["--step-height", "0.17", "--start-gaps", "0.2", "0.3", "--planner", "constant:0.45", "--out", str(tmp_path)]
    )
    assert summary["planner"] == "constant:0.45" and summary["per_value"][0]["episodes"] == 2
    assert summary["cost"]["rollout_steps"] == 0


def test_ceiling_env_kwargs_reach_the_episodes(tmp_path):
    """A policy on the privileged observation (33 columns) runs where the env is built with it."""
    summary = ceiling.main(
        [
            "--step-height",
            "0.17",
            "--start-gaps",
            "0.2",
            "--planner",
            "constant:0.45",
            "--out",
            str(tmp_path),
            "--env-kwargs",
            '{"privileged_obs": true}',
            "--no-progress",
        ]
    )
    assert summary["per_value"][0]["episodes"] == 1
    assert json.loads((tmp_path / "ceiling_config.json").read_text())["env_kwargs"] == {"privileged_obs": True}
