"""training.train: smoke run (save, reload, predict), --resume after a kill, config validation; the shipped policy."""

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

import crawler_gym
from crawler_gym.policies import load_policy, shipped_model
from crawler_gym.sb3 import make_sb3_vec_env
from crawler_gym.training import train

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "ppo_smoke.yaml"
SHIPPED = shipped_model().parent


def _obs(n=4):
    env = make_sb3_vec_env(n, seed=0)
    obs = env.reset()
    env.close()
    return obs


def test_smoke_training_saves_a_model_that_reloads_and_predicts(tmp_path):
    out = tmp_path / "run"
    summary = train.main(["--config", str(SMOKE), "--out", str(out), "--no-progress-bar"])
    for name in (
        "model.zip",
        "vecnormalize.pkl",
        "config.yaml",
        "training_summary.json",
        "best_model/best_model.zip",
        "best_model/vecnormalize.pkl",
        "eval/evaluations.npz",
    ):
        assert (out / name).is_file(), name
    assert list((out / "tb").glob("PPO_1/events.out.tfevents.*"))
    assert sorted(p.name for p in (out / "checkpoints").glob("rl_model_*")) == [
        "rl_model_1024_steps.zip",
        "rl_model_2048_steps.zip",
        "rl_model_vecnormalize_1024_steps.pkl",
        "rl_model_vecnormalize_2048_steps.pkl",
    ]
    assert not list(out.rglob("*.tmp"))
    js = json.loads((out / "training_summary.json").read_text())
    assert js == json.loads(json.dumps(summary))
    assert js["num_timesteps"] == 2048 and js["versions"]["crawler_gym"] == crawler_gym.__version__
    assert js["wall_time_s"] > 0 and js["last_eval"]["success_rate"] is not None
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["total_timesteps"] == 2048 and cfg["n_envs"] == 8 and cfg["env_kwargs"]["step_height_range"]

    pol = load_policy(out / "model.zip")
    assert pol.vecnormalize is not None and pol.vecnormalize.training is False
    obs = _obs()
    act, _ = pol.predict(obs, deterministic=True)
    assert act.shape == (4, 1) and np.all(np.abs(act) <= 1)
    act2, _ = pol.predict(obs, deterministic=True)
    assert np.array_equal(act, act2)
    assert pol.predict(obs[0])[0].shape == (1,)
    assert pol.model.num_timesteps == 2048


def test_resume_after_a_kill_continues_the_step_count(tmp_path):
    """Kill a long run after its first checkpoints, resume: step count, checkpoint names and logs continue."""
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "training.train",
        "--config",
        str(SMOKE),
        "--out",
        str(out),
        "--total-timesteps",
        "1000000",
        "--no-progress-bar",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not train.find_checkpoints(out):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (out / "model.zip").exists()  # killed before the end
    done = train.find_checkpoints(out)
    k = done[-1][0]
    assert k % 1024 == 0 and k >= 1024
    for _, model_zip, _ in done:  # every complete checkpoint is a valid zip (atomic writes)
        assert zipfile.is_zipfile(model_zip)

    summary = train.main(["--resume", "--out", str(out), "--total-timesteps", str(k + 2048), "--no-progress-bar"])
    assert summary["resumed_from_steps"] == k and summary["num_timesteps"] == k + 2048
    assert summary["session_steps"] == 2048
    names = {p.name for p in (out / "checkpoints").glob("rl_model_*_steps.zip")}
    assert {f"rl_model_{k + 1024}_steps.zip", f"rl_model_{k + 2048}_steps.zip"} <= names
    assert load_policy(out / "model.zip").model.num_timesteps == k + 2048
    assert [p.name for p in (out / "tb").iterdir()] == ["PPO_1"]  # the TensorBoard run continues
    with np.load(out / "eval" / "evaluations.npz") as ev:
        ts = list(ev["timesteps"])
    assert ts == sorted(ts) and ts[-1] == k + 2048


def test_find_checkpoints_ignores_incomplete_ones(tmp_path):
    ck = tmp_path / "checkpoints"
    ck.mkdir()
    for name in (
        "rl_model_100_steps.zip",
        "rl_model_vecnormalize_100_steps.pkl",  # complete
        "rl_model_200_steps.zip",  # its statistics missing
        ".rl_model_300_steps.zip.99.tmp",
        "rl_model_vecnormalize_300_steps.pkl",
    ):
        (ck / name).write_bytes(b"x")
    assert [s for s, _, _ in train.find_checkpoints(tmp_path)] == [100]
    assert train.find_checkpoints(tmp_path / "nothing") == []


def test_resume_without_checkpoints_starts_a_new_run(tmp_path, capsys):
    out = tmp_path / "run"
    summary = train.main(
        ["--config", str(SMOKE), "--out", str(out), "--resume", "--total-timesteps", "1024", "--no-progress-bar"]
    )
    assert summary["resumed_from_steps"] is None and summary["num_timesteps"] == 1024
    assert "no checkpoint" in capsys.readouterr().err


def test_config_validation(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env_id: CrawlerStep-v0\nn_stepz: 64\n")
    with pytest.raises(ValueError, match="n_stepz"):
        train.load_config(bad)
    bad.write_text("env_id: Pendulum-v1\n")
    with pytest.raises(ValueError, match="env_id"):
        train.load_config(bad)
    with pytest.raises(SystemExit):
        train.main(["--config", str(bad), "--out", str(tmp_path / "x")])
    with pytest.raises(SystemExit):
        train.main(["--resume"])  # no --config and no run directory config
    cfg = train.load_config(ROOT / "configs" / "ppo.yaml")
    assert cfg["env_id"] == "CrawlerStep-v0" and cfg["seed"] is not None
    assert callable(train.ppo_kwargs({**cfg, "learning_rate": "lin_3e-4"})["learning_rate"])


# ------------------------------------------------------------------------------------------ the shipped policy
def test_shipped_policy_files():
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "training_summary.json"):
        assert (SHIPPED / name).is_file(), name
        assert (SHIPPED / name).stat().st_size < 2_000_000
    js = json.loads((SHIPPED / "training_summary.json").read_text())
    assert js["wall_time_s"] <= 40 * 60 and js["num_timesteps"] > 0
    cfg = yaml.safe_load((SHIPPED / "config.yaml").read_text())
    committed = train.load_config(ROOT / "configs" / "ppo.yaml")
    assert cfg["seed"] == committed["seed"] and cfg["env_kwargs"] == committed["env_kwargs"]


def test_shipped_policy_beats_the_baseline_above_the_static_limit():
    """A regression guard on the shipped model (the full sweep is in `python -m training.evaluate`)."""
    from crawler_gym.policies import ConstantSpeedPolicy
    from crawler_gym.training.evaluate import Scenario, run_episodes, start_gaps

    pol = load_policy(SHIPPED / "model.zip")
    scen = [Scenario(0.175, (1.44, 1.2), (0.6, 0.5), float(g)) for g in start_gaps(32, seed=7)]
    learned = run_episodes(pol, scen, num_envs=32)["success"].mean()
    base = run_episodes(ConstantSpeedPolicy(), scen, num_envs=32)["success"].mean()
    assert base == 0.0 and learned >= 0.7
    low = [Scenario(h, (1.44, 1.2), (0.6, 0.5), 0.2) for h in (0.10, 0.12, 0.14, 0.16)]
    assert run_episodes(pol, low, num_envs=4)["success"].all()
