"""The recipes: ``--init`` onto a frame-stacked policy (``crawler_gym.training.recipes.load_weights``), the totals
of a chain of stages, and the selection defaults of ``python -m training.recipes``."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401  (registers the env ids)
from crawler_gym.training import recipes


def _venv(n_stack: int | None):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    venv = DummyVecEnv([lambda: gym.make("CrawlerStep-v0")])
    return VecFrameStack(venv, n_stack=n_stack) if n_stack else venv


def _sharp_policy(venv, path):
    """A saved PPO whose actions depend strongly on the observation (its weights x 4)."""
    import torch
    from stable_baselines3 import PPO

    old = PPO("MlpPolicy", venv, seed=3, device="cpu")
    with torch.no_grad():
        for p in old.policy.parameters():
            p.mul_(4.0)
    old.save(path)
    return old


def _assert_acts_alike(old, new, env_old, env_new, check_obs) -> None:
    """30 steps of both envs (seed 11) under the old policy's actions: ``check_obs(t, o_old, o_new)`` on each
    pair of observations, and the new policy's actions and values equal the old one's."""
    import torch

    env_old.seed(11)
    env_new.seed(11)
    o_old, o_new = env_old.reset(), env_new.reset()
    for t in range(30):
        check_obs(t, o_old, o_new)
        a_old, _ = old.predict(o_old, deterministic=True)
        a_new, _ = new.predict(o_new, deterministic=True)
        np.testing.assert_allclose(a_new, a_old, rtol=0, atol=1e-6)
        v_old = old.policy.predict_values(torch.as_tensor(o_old)).item()
        v_new = new.policy.predict_values(torch.as_tensor(o_new)).item()
        assert v_new == pytest.approx(v_old, abs=1e-5)
        # Both worlds take the same action (the two forward passes sum in a different order: ~1e-8 apart).
        o_old, *_ = env_old.step(a_old)
        o_new, *_ = env_new.step(a_old)


def test_frame_stacked_copy_acts_as_the_original_on_env_rollouts(tmp_path):
    """The copy sees a 4-frame stack (zeros before the first frame, then real history) and must act and value as
    the original does on the newest frame alone; a copy on the wrong frame or with nonzero history weights would
    not (the first step's older frames are zeros, the later ones are not)."""
    from stable_baselines3 import PPO

    old = _sharp_policy(_venv(None), tmp_path / "model.zip")
    new = PPO("MlpPolicy", _venv(4), seed=5, device="cpu")
    what = recipes.load_weights(new, tmp_path / "model.zip")
    assert "newest of 4 frames" in what

    def check(t, o_old, o_new):
        np.testing.assert_array_equal(o_new[:, -9:], o_old)
        if t:
            assert np.any(o_new[:, :-9] != 0)  # real history from the second step on

    _assert_acts_alike(old, new, _venv(None), _venv(4), check)


def test_extended_copy_acts_as_the_original_on_privileged_rollouts(tmp_path):
    """The copy sees the privileged observation (9 sensed columns, then 24 more) and must act and value as the
    original does on the 9 alone; weights on the wrong columns would not (the privileged columns are nonzero)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    def venv(privileged):
        return DummyVecEnv([lambda: gym.make("CrawlerStepRandomized-v0", privileged_obs=privileged)])

    old = _sharp_policy(venv(False), tmp_path / "model.zip")
    new = PPO("MlpPolicy", venv(True), seed=5, device="cpu")
    with pytest.raises(ValueError, match="neither equal nor a frame stack"):
        recipes.load_weights(new, tmp_path / "model.zip")  # 33 is no stack of 9
    assert "first 9 of 33" in recipes.load_weights(new, tmp_path / "model.zip", extended=True)

    def check(t, o_old, o_new):
        np.testing.assert_array_equal(o_new[:, :9], o_old)
        assert np.any(o_new[:, 9:] != 0)

    _assert_acts_alike(old, new, venv(False), venv(True), check)
    small = PPO("MlpPolicy", venv(False), device="cpu")
    PPO("MlpPolicy", venv(True), device="cpu").save(tmp_path / "big.zip")
    with pytest.raises(ValueError, match="fewer"):
        recipes.load_weights(small, tmp_path / "big.zip", extended=True)


def test_extended_statistics_keep_the_saved_columns():
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    from crawler_gym.training.weights import extend_statistics

    src, fresh = RunningMeanStd(shape=(3,)), RunningMeanStd(shape=(5,))
    src.update(np.array([[1.0, 2.0, 3.0], [3.0, 6.0, 9.0]]))
    fresh.update(np.full((4, 5), 7.0))
    out = extend_statistics(src, fresh)
    np.testing.assert_array_equal(out.mean, [*src.mean, *fresh.mean[3:]])
    np.testing.assert_allclose(out.mean, [2.0, 4.0, 6.0, 7.0, 7.0], rtol=1e-3)
    np.testing.assert_array_equal(out.var, [*src.var, *fresh.var[3:]])
    assert out.count == src.count and out is not fresh
    assert extend_statistics(src, fresh, count=1.0).count == 1.0
    assert extend_statistics(src, fresh, count=1e9).count == src.count


def test_init_from_an_incompatible_observation_is_refused(tmp_path):
    from stable_baselines3 import PPO

    PPO("MlpPolicy", _venv(None), device="cpu").save(tmp_path / "model.zip")
    other = PPO("MlpPolicy", gym.make("Pendulum-v1"), device="cpu")  # 3 observations: not a stack of 9
    with pytest.raises(ValueError, match="neither equal nor a frame stack"):
        recipes.load_weights(other, tmp_path / "model.zip")


def test_chain_totals_follow_the_init_links(tmp_path):
    a, b, c = (tmp_path / n for n in "abc")
    for run, steps, wall, init in ((a, 100, 10.0, None), (b, 50, 5.0, a), (c, 7, 1.0, b)):
        run.mkdir()
        (run / "training_summary.json").write_text(json.dumps({"num_timesteps": steps, "wall_time_s": wall}))
        (run / "recipe_summary.json").write_text(json.dumps({"init_from": str(init) if init else None}))
    assert recipes.chain_totals(c) == (157, 16.0)
    assert recipes.chain_totals(str(b)) == (150, 15.0)
    assert recipes.chain_totals(None) == (0, 0.0)
    (a / "recipe_summary.json").write_text(json.dumps({"init_from": str(c)}))  # a loop ends at the first repeat
    assert recipes.chain_totals(c) == (157, 16.0)


def test_select_defaults_are_the_protocols_validation_set():
    from crawler_gym import protocol
    from crawler_gym.training.recipes_cli import build_parser

    args = build_parser().parse_args(["select", "--run", "r", "--out", "o"])
    assert (args.gaps, args.seed) == (protocol.VALIDATION_GAPS, protocol.VALIDATION_SEED) == (32, 20261213)
    # The gaps the shipped selections recorded: uniform over the grid's range with that seed.
    expected = np.random.default_rng(20261213).uniform(0.10, 0.35, 32)
    np.testing.assert_array_equal(protocol.validation_gaps(), expected)


def test_a_stages_select_defaults_are_the_select_commands():
    """A recipe stage's ``select: {}`` validates on what ``python -m training.recipes select`` does by default."""
    from crawler_gym import protocol
    from crawler_gym.training import stages
    from crawler_gym.training.recipes_cli import build_parser

    args = build_parser().parse_args(["select", "--run", "r", "--out", "o"])
    sel = stages.resolve_recipe({"stages": [{"select": {}}]}).stages[0].select
    assert sel is not None
    assert sel["heights"] == [float(h) for h in args.heights.split(",")] == [0.185, 0.19, 0.195]
    assert (sel["gaps"], sel["seed"], sel["env_ids"]) == (args.gaps, args.seed, [protocol.DEFAULT_ENV_ID])
