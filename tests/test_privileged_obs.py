"""The privileged observation (``privileged_obs=True``): the sensed columns unchanged, the appended columns what the
simulator knows (true state, draws, latency queue, frictions), single and vector env alike."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401  (registers the env ids)
from crawler_gym.envs.privileged import PRIVILEGED_OBS_NAMES

N = len(PRIVILEGED_OBS_NAMES)
COL = {name: 9 + k for k, name in enumerate(PRIVILEGED_OBS_NAMES)}


def _actions(steps: int) -> list[np.ndarray]:
    return [np.array([np.sin(t / 7.0)], dtype=np.float32) for t in range(steps)]


@pytest.mark.parametrize("env_id", ["CrawlerStep-v0", "CrawlerStepRandomized-v0"])
def test_sensed_columns_are_bitwise_the_plain_env(env_id):
    """Noise and bias included (the randomized env): the option adds columns and draws nothing."""
    plain, priv = gym.make(env_id), gym.make(env_id, privileged_obs=True)
    assert plain.observation_space.shape == (9,) and priv.observation_space.shape == (9 + N,)
    o_a, _ = plain.reset(seed=4)
    o_b, _ = priv.reset(seed=4)
    for act in _actions(300):
        np.testing.assert_array_equal(o_b[:9], o_a)
        assert priv.observation_space.contains(o_b)
        o_a, r_a, term_a, trunc_a, _ = plain.step(act)
        o_b, r_b, term_b, trunc_b, _ = priv.step(act)
        assert (r_a, term_a, trunc_a) == (r_b, term_b, trunc_b)
        if term_a or trunc_a:
            break


def test_privileged_columns_hold_the_truth():
    env = gym.make("CrawlerStepRandomized-v0", privileged_obs=True)
    obs, info = env.reset(seed=7, options={"latency_steps": 2, "mass_scale": 1.15, "step_friction": (1.3, 1.1)})
    assert obs[COL["latency_steps"]] == 2 and obs[COL["mass_scale"]] == pytest.approx(1.15)
    for name in ("inertia_scale", "contact_k_scale", "cg_forward_offset", "max_accel_scale"):
        assert obs[COL[name]] == pytest.approx(info[f"rand_{name}"], abs=1e-6)
    assert obs[COL["step_mu_s"]] == pytest.approx(1.3) and obs[COL["step_mu_d"]] == pytest.approx(1.1)
    assert obs[COL["ground_mu_d"]] == pytest.approx(info["ground_mu_d"])
    sent = []
    for act in _actions(5):
        obs, *_ = env.step(act)
        sent.append(float(act[0]))
        # With a latency of 2 the last two commands sent are still on their way: due in 1 and 2 steps.
        expect = ([0.0, 0.0] + sent)[-2:]
        np.testing.assert_allclose(obs[[COL["queued_command_1"], COL["queued_command_2"]]], expect, atol=1e-6)
        assert obs[COL["queued_command_3"]] == 0.0
    # Noise-free sensing (CrawlerStep-v0): the true state is the sensed one, command left out.
    clean = gym.make("CrawlerStep-v0", privileged_obs=True)
    obs, _ = clean.reset(seed=1)
    for act in _actions(40):
        obs, *_ = clean.step(act)
    np.testing.assert_array_equal(obs[9:17], np.delete(obs[:9], 4))
    # ... and under noise they differ by it.
    noisy = gym.make("CrawlerStep-v0", privileged_obs=True, obs_noise=0.05)
    obs, _ = noisy.reset(seed=1)
    obs, *_ = noisy.step(np.zeros(1, dtype=np.float32))
    assert np.all(obs[9:17] != np.delete(obs[:9], 4)) and np.abs(obs[9:17] - np.delete(obs[:9], 4)).max() < 0.3


def test_vector_env_rows_are_the_single_env():
    vec = gym.make_vec("CrawlerStepRandomized-v0", num_envs=3, privileged_obs=True)
    singles = [gym.make("CrawlerStepRandomized-v0", privileged_obs=True) for _ in range(3)]
    o_v, _ = vec.reset(seed=20)
    o_s = [e.reset(seed=20 + i)[0] for i, e in enumerate(singles)]
    assert vec.single_observation_space.shape == (9 + N,)
    for act in _actions(50):
        np.testing.assert_array_equal(o_v, np.stack(o_s))
        o_v, *_ = vec.step(np.full((3, 1), act[0], dtype=np.float32))
        o_s = [e.step(act)[0] for e in singles]


def test_state_copies_continue_with_the_same_privileged_columns():
    env = gym.make("CrawlerStepRandomized-v0", privileged_obs=True).unwrapped
    env.reset(seed=2, options={"latency_steps": 3})
    for act in _actions(20):
        env.step(act)
    state = env.get_state()
    after = [env.step(a)[0] for a in _actions(10)]
    env.set_state(state)
    np.testing.assert_array_equal([env.step(a)[0] for a in _actions(10)], after)


def test_bad_value_is_one_line():
    with pytest.raises(ValueError, match=r"^privileged_obs must be True or False, got 'yes'$"):
        gym.make("CrawlerStep-v0", privileged_obs="yes")
