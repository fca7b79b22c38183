"""Robustness suite: the CSV / JSON / PNG files and their columns, Wilson intervals, the constant-speed reference,
and the evaluation-side action delay."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401
from crawler_gym.evaluation import robustness
from crawler_gym.evaluation.statistics import wilson_interval
from crawler_gym.policies import ConstantSpeedPolicy, DelayedActionPolicy


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    summary = robustness.main(
        [
            "--policy",
            "baseline",
            "--heights",
            "0.155,0.165",
            "--gaps",
            "0.10:0.30:0.2",
            "--seeds",
            "0,1",
            "--perturbations",
            "none,mass_x0.8,latency_60ms,rand_max_accel",
            "--speeds",
            "0.12:0.12:0.1",
            "--tolerance",
            "0.003",
            "--num-envs",
            "16",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    return out, summary


def _read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_files_and_columns(suite):
    out, summary = suite
    for name in ("robustness.csv", "reference.csv", "robustness.json", "robustness.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    with open(out / "robustness.csv", newline="") as fh:
        expected = "perturbation policy step_height_m episodes successes success_rate ci_low ci_high"
        expected += " reference_height_m reference_speed_m_s"
        assert next(csv.reader(fh)) == list(robustness.ROBUSTNESS_COLUMNS) == expected.split()
    with open(out / "reference.csv", newline="") as fh:
        assert next(csv.reader(fh)) == ["perturbation", "speed_m_s", "height_m", "episodes_per_height"]
    per = {r["perturbation"]: int(r["episodes_per_height"]) for r in _read(out / "reference.csv")}
    assert per == {"none": 2, "mass_x0.8": 2, "latency_60ms": 2, "rand_max_accel": 4}  # 1 seed unless drawn
    rows = _read(out / "robustness.csv")
    assert [(r["perturbation"], float(r["step_height_m"])) for r in rows] == [
        ("none", 0.155),
        ("none", 0.165),
        ("mass_x0.8", 0.155),
        ("mass_x0.8", 0.165),
        ("latency_60ms", 0.155),
        ("latency_60ms", 0.165),
        ("rand_max_accel", 0.155),
        ("rand_max_accel", 0.165),
    ]
    for r in rows:
        k, n = int(r["successes"]), int(r["episodes"])
        assert n == 4  # 2 gaps x 2 seeds
        lo, hi = wilson_interval(k, n)
        assert float(r["ci_low"]) == pytest.approx(lo, abs=1e-5) and float(r["ci_high"]) == pytest.approx(hi, abs=1e-5)
    js = json.loads((out / "robustness.json").read_text())
    assert js["table"] == json.loads(json.dumps(summary["table"]))
    worlds = {w["name"]: w for w in js["worlds"]}
    assert set(worlds) == {"none", "mass_x0.8", "latency_60ms", "rand_max_accel"}
    assert worlds["mass_x0.8"]["env_kwargs"] == {
        "randomization": {"mass_scale": [0.8, 0.8]}
    }  # a fixed value: a degenerate range
    assert worlds["latency_60ms"]["env_kwargs"]["randomization"]["latency_steps"] == [3, 3]  # 60 ms at 50 Hz


def test_nominal_results_are_the_physics(suite):
    """The constant 0.12 m/s climbs 155 mm and fails 165 mm from every gap; its reference height is the
    constant-speed threshold (162.4-162.7 mm, crawler-gym reproduce) to the 3 mm tolerance; a 60 ms latency of a
    constant command changes neither."""
    out, _ = suite
    rows = {(r["perturbation"], float(r["step_height_m"])): r for r in _read(out / "robustness.csv")}
    for world in ("none", "latency_60ms"):
        assert int(rows[(world, 0.155)]["successes"]) == 4 and int(rows[(world, 0.165)]["successes"]) == 0
        ref = float(rows[(world, 0.155)]["reference_height_m"])
        assert 0.1595 <= ref <= 0.1627
        assert float(rows[(world, 0.155)]["reference_speed_m_s"]) == pytest.approx(0.12)
    refs = {r["perturbation"]: float(r["height_m"]) for r in _read(out / "reference.csv")}
    assert refs["latency_60ms"] == refs["none"]


def test_reference_search_matches_a_direct_check():
    """The bisected reference height is climbed by >= 50 % of the grid and ``tolerance`` above it is not."""
    world = robustness.Perturbation("mass_x0.8", "", {"params": robustness.scaled_params(mass=0.8)})
    gaps = np.array([0.15, 0.3])
    ref = robustness.constant_speed_reference(world, np.array([0.3]), gaps, [0], tolerance=0.004)[0.3]
    assert ref is not None
    from crawler_gym.evaluation.runner import Scenario, run_episodes

    pol = ConstantSpeedPolicy(0.3)
    for h, expect in ((ref, True), (ref + 0.004 * 1.34, False)):  # the bracket above ref is < 4 mm * 4/3 wide
        scen = [Scenario(h, (1.44, 1.2), (0.6, 0.5), g) for g in gaps]
        res = run_episodes(pol, scen, env_kwargs=world.env_kwargs, num_envs=2)
        assert (res["success"].mean() >= 0.5) == expect, (h, res)


def test_unknown_world_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        robustness.main(["--perturbations", "none,mass_x9"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mass_x9" in err[0] and "obs_noise_0.01" in err[0]


def test_delayed_action_reaches_the_env_k_steps_late():
    """Through the env: the command channel (observation 4) shows 0 for the first k steps, then the command."""
    env = gym.make("CrawlerStep-v0")
    obs, _ = env.reset(seed=0, options={"step_height": 0.1, "start_gap": 0.3})
    pol = DelayedActionPolicy(ConstantSpeedPolicy(0.3), steps=3)
    seen = []
    start = True
    for _ in range(6):
        act, _ = pol.predict(obs, episode_start=np.array([start]))
        start = False
        obs, *_ = env.step(act)
        seen.append(float(obs[4]))
    assert seen[:3] == [0.0, 0.0, 0.0] and seen[3:] == pytest.approx([0.5] * 3)
    # A new episode restarts the delay line.
    act, _ = pol.predict(obs, episode_start=np.array([True]))
    assert float(act[0]) == 0.0
    with pytest.raises(ValueError, match="steps must be an int"):
        DelayedActionPolicy(pol, steps=-1)


def test_printed_table_has_a_line_per_world(suite):
    _, summary = suite
    lines = robustness.format_table(summary["table"]).splitlines()
    assert lines[0] == "| perturbation | baseline 155 mm | baseline 165 mm | constant-speed reference |"
    assert [ln.split(" | ")[0] for ln in lines[2:]] == ["| none", "| mass_x0.8", "| latency_60ms", "| rand_max_accel"]
    assert lines[2].startswith("| none | 100 % (51-100) | 0 % (0-49) | 16")  # 4 episodes: Wilson 51-100 %


def test_delayed_policy_keeps_the_runner_hooks():
    """A latency world wraps the policy: the runner's hooks (a planner's binding to the env) reach the inner one."""
    seen = []

    class Hooked(ConstantSpeedPolicy):
        def bind_env(self, env):
            seen.append(("bind_env", env))

        def set_active(self, active):
            seen.append(("set_active", active))

    wrapped = robustness._delayed(Hooked(0.3), 2)
    wrapped.bind_env("env")
    wrapped.set_active("rows")
    assert seen == [("bind_env", "env"), ("set_active", "rows")]
    assert not hasattr(robustness._delayed(ConstantSpeedPolicy(0.3), 2), "bind_env")
