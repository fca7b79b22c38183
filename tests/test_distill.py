"""Distillation (``crawler_gym.training.distill``): the student loads as a frame-stacked policy that acts as it did
in training, a killed run resumes, bad settings are one line."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

import crawler_gym  # noqa: F401  (registers the ids)
from crawler_gym.inference import FrameStack
from crawler_gym.training import distill

SMALL = {"n_envs": 4, "steps_per_round": 8, "updates_per_round": 2, "batch_size": 16, "beta_rounds": 1}


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    """An untrained PPO on the privileged observation, saved as a run folder (model, statistics, config)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    run = tmp_path_factory.mktemp("teacher")
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("CrawlerStepRandomized-v0", privileged_obs=True)]))
    venv.reset()
    for _ in range(20):
        venv.step(np.array([[0.5]], dtype=np.float32))
    PPO("MlpPolicy", venv, seed=0, device="cpu").save(run / "model.zip")
    venv.save(str(run / "vecnormalize.pkl"))
    cfg = {"algo": "PPO", "env_id": "CrawlerStepRandomized-v0", "env_kwargs": {"privileged_obs": True}}
    (run / "config.yaml").write_text(yaml.safe_dump({**cfg, "max_episode_steps": 40}))
    return run


def test_student_loads_and_acts_as_in_training(teacher, tmp_path):
    from crawler_gym.policies import load_policy

    cfg = distill.DistillConfig(rounds=2, frame_stack=5, **SMALL)
    summary = distill.distill(teacher, tmp_path / "s", cfg)
    assert summary["rounds"] == 2 and summary["num_timesteps"] == 2 * 4 * 8 and summary["privileged_columns"] == 33
    run_cfg = yaml.safe_load((tmp_path / "s" / "config.yaml").read_text())
    assert run_cfg["frame_stack"] == 5 and "privileged_obs" not in run_cfg["env_kwargs"]
    assert run_cfg["policy_kwargs"] == {"net_arch": {"pi": [256, 256], "vf": [64, 64]}, "activation_fn": "tanh"}
    student = load_policy(tmp_path / "s")
    # The same actions by hand: the teacher's statistics of the 9 sensed columns, a 5-frame stack, the actor's mean.
    with open(teacher / "vecnormalize.pkl", "rb") as fh:
        tvn = pickle.load(fh)
    import torch
    from stable_baselines3 import PPO

    model = PPO.load(tmp_path / "s" / "model.zip", device="cpu")
    stack = FrameStack(5)
    env = gym.make_vec("CrawlerStepRandomized-v0", num_envs=3)
    obs, _ = env.reset(seed=5)
    start = np.ones(3, dtype=bool)
    for _ in range(30):
        act, _ = student.predict(obs, episode_start=start)
        norm = np.clip((obs - tvn.obs_rms.mean[:9]) / np.sqrt(tvn.obs_rms.var[:9] + tvn.epsilon), -10, 10)
        hist = stack(norm.astype(np.float32), start)
        with torch.no_grad():
            mean = model.policy.get_distribution(torch.as_tensor(hist)).distribution.mean.numpy()
        np.testing.assert_allclose(act, np.clip(mean, -1, 1), atol=1e-5)
        obs, _, term, trunc, _ = env.step(act)
        start = term | trunc


def test_killed_run_resumes_and_refuses_other_settings(teacher, tmp_path):
    out = tmp_path / "s"
    distill.distill(teacher, out, distill.DistillConfig(rounds=1, **SMALL))
    with pytest.raises(ValueError, match="is not empty: pass --resume"):
        distill.distill(teacher, out, distill.DistillConfig(rounds=2, **SMALL))
    with pytest.raises(ValueError, match="other settings"):
        distill.distill(teacher, out, distill.DistillConfig(rounds=2, **{**SMALL, "n_envs": 5}), resume=True)
    first = json.loads((out / "training_summary.json").read_text())["history"]
    summary = distill.distill(teacher, out, distill.DistillConfig(rounds=2, **SMALL), resume=True)
    assert [h["round"] for h in summary["history"]] == [1, 2] and summary["history"][0] == first[0]


def test_beta_and_buffer():
    assert [distill.beta(r, 4) for r in range(6)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    assert distill.beta(0, 0) == 0.0
    buf = distill.LabelBuffer(5, 2)
    buf.add(np.arange(14, dtype=np.float32).reshape(7, 2), np.arange(7, dtype=np.float32))
    assert buf.count == 5 and sorted(buf.act.tolist()) == [2, 3, 4, 5, 6]  # the newest five
    buf.add(np.zeros((1, 2), dtype=np.float32), np.array([9.0], dtype=np.float32))
    assert sorted(buf.act.tolist()) == [3, 4, 5, 6, 9]
    o, a = buf.sample(50, np.random.default_rng(0))
    assert set(a.tolist()) <= {3, 4, 5, 6, 9} and np.all(o[a == 9] == 0)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--frame-stack", "1"], "frame_stack must be an int >= 2"),
        (["--learning-rate", "0"], "learning_rate must be in (0, 1]"),
        (["--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
    ],
)
def test_cli_errors_are_one_line(teacher, tmp_path, argv, message):
    run = subprocess.run(
        [sys.executable, "-m", "training.distill", "--teacher", str(teacher), "--out", str(tmp_path / "x"), *argv],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 2 and message in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr


def test_teacher_without_a_model_is_refused(tmp_path):
    with pytest.raises(ValueError, match="--teacher: no model"):
        distill.distill(tmp_path, tmp_path / "s", distill.DistillConfig(**SMALL))
