"""benchmarks/recipes.py's --init onto a frame-stacked policy (benchmarks/recipes.py ``load_weights``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401  (registers the env ids)

ROOT = Path(__file__).resolve().parents[1]


def _recipes():
    spec = importlib.util.spec_from_file_location("recipes_under_test", ROOT / "benchmarks" / "recipes.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _venv(n_stack: int | None):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    venv = DummyVecEnv([lambda: gym.make("CrawlerStep-v0")])
    return VecFrameStack(venv, n_stack=n_stack) if n_stack else venv


def test_frame_stacked_copy_acts_as_the_original_on_env_rollouts(tmp_path):
    """The copy sees a 4-frame stack (zeros before the first frame, then real history) and must act and value as
    the original does on the newest frame alone; a copy on the wrong frame or with nonzero history weights would
    not (the first step's older frames are zeros, the later ones are not)."""
    import torch
    from stable_baselines3 import PPO

    rec = _recipes()
    old = PPO("MlpPolicy", _venv(None), seed=3, device="cpu")
    with torch.no_grad():  # a policy whose actions depend strongly on the observation
        for p in old.policy.parameters():
            p.mul_(4.0)
    old.save(tmp_path / "model.zip")
    new = PPO("MlpPolicy", _venv(4), seed=5, device="cpu")
    what = rec.load_weights(new, tmp_path / "model.zip")
    assert "newest of 4 frames" in what
    env_old, env_new = _venv(None), _venv(4)
    env_old.seed(11)
    env_new.seed(11)
    o_old, o_new = env_old.reset(), env_new.reset()
    for t in range(30):
        np.testing.assert_array_equal(o_new[:, -9:], o_old)
        if t:
            assert np.any(o_new[:, :-9] != 0)  # real history from the second step on
        a_old, _ = old.predict(o_old, deterministic=True)
        a_new, _ = new.predict(o_new, deterministic=True)
        np.testing.assert_allclose(a_new, a_old, rtol=0, atol=1e-6)
        v_old = old.policy.predict_values(torch.as_tensor(o_old)).item()
        v_new = new.policy.predict_values(torch.as_tensor(o_new)).item()
        assert v_new == pytest.approx(v_old, abs=1e-5)
        # Both worlds take the same action (the two forward passes sum in a different order: ~1e-8 apart).
        o_old, *_ = env_old.step(a_old)
        o_new, *_ = env_new.step(a_old)


def test_init_from_an_incompatible_observation_is_refused(tmp_path):
    from stable_baselines3 import PPO

    rec = _recipes()
    PPO("MlpPolicy", _venv(None), device="cpu").save(tmp_path / "model.zip")
    other = PPO("MlpPolicy", gym.make("Pendulum-v1"), device="cpu")  # 3 observations: not a stack of 9
    with pytest.raises(ValueError, match="neither equal nor a frame stack"):
        rec.load_weights(other, tmp_path / "model.zip")
