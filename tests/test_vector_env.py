"""CrawlerStepVectorEnv: make_vec, autoreset (SAME_STEP), seeding, and agreement with the single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)
from crawler_gym.envs import CrawlerStepVectorEnv
from crawler_gym.envs.crawler_step import OBS_HIGH, OBS_LOW

ENV_ID = "crawler_gym:CrawlerStep-v0"


def test_make_vec_builds_the_native_vector_env():
    envs = gym.make_vec(ENV_ID, num_envs=3)
    assert isinstance(envs, CrawlerStepVectorEnv)
    assert envs.num_envs == 3 and envs.max_episode_steps == 1500
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP and envs.metadata["render_fps"] == 50
    single = gym.make(ENV_ID)
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space.shape == (3, 9) and envs.action_space.shape == (3, 1)
    assert envs.sim.batch_size == 3
    assert "num_envs=3" in repr(envs)


def test_runs_through_episode_ends_with_autoreset():
    envs = gym.make_vec(ENV_ID, num_envs=4, max_episode_steps=40)
    obs, info = envs.reset(seed=0)
    # env 0 backs away (fails), env 1 stands still (truncated), 2 and 3 drive on
    actions = np.array([[-1.0], [0.0], [1.0], [0.6]], np.float32)
    ends = np.zeros(4, int)
    for _ in range(90):
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        assert obs.shape == (4, 9) and obs.dtype == np.float32 and np.all(np.isfinite(obs))
        assert np.all(obs >= OBS_LOW.astype(np.float32)) and np.all(obs <= OBS_HIGH.astype(np.float32))
        assert rewards.dtype == np.float64 and np.all(np.isfinite(rewards))
        done = terminated | truncated
        if done.any():
            assert np.array_equal(infos["_final_obs"], done) and np.array_equal(infos["_final_info"], done)
            final = infos["final_info"]
            assert np.array_equal(final["_is_success"], done)
            for i in np.flatnonzero(done):
                assert infos["final_obs"][i].shape == (9,)
                assert isinstance(final["is_success"][i], np.bool_)
                assert not np.array_equal(infos["final_obs"][i], obs[i])  # obs is already the new episode's
                # the new episode's obs: at rest (zero velocities, zero command)
                assert obs[i, 1] == 0.0 and obs[i, 4] == 0.0
            ends += done
    assert ends[0] >= 2  # backed away, twice within 90 steps
    assert ends[1] == 2  # truncated at steps 40 and 80


def test_backing_off_and_truncation_are_reported_in_final_info():
    envs = gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=60)
    envs.reset(seed=1)
    seen_fail = seen_trunc = False
    for _ in range(70):
        _, rewards, terminated, truncated, infos = envs.step(np.array([[-1.0], [0.0]], np.float32))
        if terminated[0]:
            assert infos["final_info"]["backed_off"][0] and not infos["final_info"]["is_success"][0]
            assert rewards[0] < -9.0
            seen_fail = True
        if truncated[1]:
            assert not terminated[1] and not infos["final_info"]["is_success"][1]
            seen_trunc = True
    assert seen_fail and seen_trunc


def test_batch_agrees_with_single_envs_to_1e_12():
    """make_vec(8) sub-env i reset with seed s + i equals gym.make reset with seed s + i, under the same actions
    (the parallel kernel runs for 8 crawlers, the serial one for 1)."""
    n, seed, steps = 8, 11, 250
    rng = np.random.default_rng(0)
    actions = rng.uniform(0.0, 1.0, (steps, n, 1)).astype(np.float32)
    envs = gym.make_vec(ENV_ID, num_envs=n)
    vec_obs, vec_info = envs.reset(seed=seed)
    assert envs.sim.batch_size >= 8  # the parallel path of BatchSimulator.advance
    v_obs, v_rew, v_done, v_state = [vec_obs], [], [], [envs.sim.state.copy()]
    for t in range(steps):
        o, r, te, tr, infos = envs.step(actions[t])
        final = np.array([infos["final_obs"][i] if (te | tr)[i] else o[i] for i in range(n)]) if (te | tr).any() else o
        v_obs.append(final)
        v_rew.append(r)
        v_done.append(te | tr)
        v_state.append(envs.sim.state.copy())
    v_obs, v_rew, v_done, v_state = map(np.array, (v_obs, v_rew, v_done, v_state))
    for i in range(n):
        env = gym.make(ENV_ID)
        obs, info = env.reset(seed=seed + i)
        assert info == {k: vec_info[k][i] for k in info}
        np.testing.assert_allclose(obs, v_obs[0, i], rtol=0, atol=1e-12)
        for t in range(steps):
            obs, reward, terminated, truncated, info = env.step(actions[t, i])
            np.testing.assert_allclose(obs, v_obs[t + 1, i], rtol=0, atol=1e-6)  # float32 observations
            assert abs(reward - v_rew[t, i]) <= 1e-12
            assert (terminated or truncated) == v_done[t, i]
            if terminated or truncated:
                break  # (the vector env's state is already the next episode's)
            np.testing.assert_allclose(env.unwrapped.sim.state[0], v_state[t + 1, i], rtol=0, atol=1e-12)
    assert v_done.any(axis=0).sum() >= 2  # some sub-envs climbed (or failed) within the window


def test_matches_sync_vector_env_of_single_envs_including_infos():
    """Same obs, rewards, flags and the same info layout (masks, final_obs / final_info) as gymnasium's own
    SyncVectorEnv in SAME_STEP mode over gym.make, through autoresets."""
    n, steps = 3, 45
    native = gym.make_vec(ENV_ID, num_envs=n, max_episode_steps=20)
    sync = gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="sync",
        max_episode_steps=20,
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
    )
    assert isinstance(sync, SyncVectorEnv)
    a_obs, a_info = native.reset(seed=5)
    b_obs, b_info = sync.reset(seed=5)
    assert_same(a_obs, b_obs)
    assert_same_infos(a_info, b_info)
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, (steps, n, 1)).astype(np.float32)
    actions[:, 0] = -1.0  # a failure (backing away) within the window as well as truncations
    for t in range(steps):
        a = native.step(actions[t])
        b = sync.step(actions[t])
        for x, y in zip(a[:4], b[:4], strict=True):
            assert_same(x, y)
        assert_same_infos(a[4], b[4])


def assert_same(x, y):
    x, y = np.asarray(x), np.asarray(y)
    assert x.shape == y.shape and x.dtype == y.dtype, (x.dtype, y.dtype)
    np.testing.assert_allclose(x.astype(float), y.astype(float), rtol=0, atol=1e-12)


def assert_same_infos(a: dict, b: dict):
    assert sorted(a) == sorted(b)
    for key in a:
        if isinstance(a[key], dict):
            assert_same_infos(a[key], b[key])
        elif key == "final_obs":
            for x, y in zip(a[key], b[key], strict=True):
                assert (x is None and y is None) or np.allclose(x, y, rtol=0, atol=1e-12)
        else:
            assert_same(a[key], b[key])


def test_seeding_per_sub_env():
    envs = gym.make_vec(ENV_ID, num_envs=4)
    _, info = envs.reset(seed=0)
    assert len(set(info["step_height"].tolist())) == 4  # every sub-env draws its own scenario
    _, again = envs.reset(seed=0)
    assert np.array_equal(info["step_height"], again["step_height"])
    _, listed = envs.reset(seed=[0, 1, 2, 3])
    assert np.array_equal(info["start_gap"], listed["start_gap"])
    _, mixed = envs.reset(seed=[10, None, None, 13])
    single = gym.make(ENV_ID)
    assert mixed["step_height"][0] == single.reset(seed=10)[1]["step_height"]
    assert mixed["step_height"][3] == single.reset(seed=13)[1]["step_height"]
    with pytest.raises(ValueError, match="seed must be None, an int or a list of 4"):
        envs.reset(seed=[1, 2])


def test_reset_options_apply_to_all_sub_envs():
    envs = gym.make_vec(ENV_ID, num_envs=3)
    obs, info = envs.reset(seed=0, options={"step_height": 0.155, "step_friction": (1.44, 1.2)})
    assert np.all(info["step_height"] == 0.155) and np.all(info["step_mu_d"] == 1.2)
    assert np.all(obs[:, 7] == np.float32(0.155))
    assert len(set(info["start_gap"].tolist())) == 3  # the rest is drawn per sub-env
    _, per_env = envs.reset(options=[{"start_gap": 0.1}, {}, {"start_gap": 0.3}])
    assert per_env["start_gap"][0] == 0.1 and per_env["start_gap"][2] == 0.3
    with pytest.raises(ValueError, match="unknown reset option 'gap'"):
        envs.reset(options={"gap": 0.2})
    with pytest.raises(ValueError, match=r"options\['step_height'\] must be in \[0, 0.4\]"):
        envs.reset(options={"step_height": -0.01})


def test_bad_actions_raise_and_large_ones_are_clipped():
    envs = gym.make_vec(ENV_ID, num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 1), np.float32))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        envs.step(np.array([[0.1], [np.nan]], np.float32))
    with pytest.raises(ValueError, match=r"action must have shape \(2, 1\)"):
        envs.step(np.zeros(2, np.float32))
    obs, *_ = envs.step(np.array([[9.0], [-9.0]], np.float32))
    assert obs[:, 4].tolist() == [1.0, -1.0]


def test_constructor_arguments_are_validated():
    with pytest.raises(ValueError, match="num_envs must be an int >= 1"):
        CrawlerStepVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="max_episode_steps must be an int >= 1"):
        CrawlerStepVectorEnv(num_envs=2, max_episode_steps=0)
    with pytest.raises(ValueError, match="render_mode must be None or one of"):
        CrawlerStepVectorEnv(num_envs=2, render_mode="human")
    with pytest.raises(ValueError, match=r"CrawlerStepVectorEnv got an unknown argument 'obs_nois'; allowed: "):
        CrawlerStepVectorEnv(num_envs=2, obs_nois=0.1)
    envs = gym.make_vec(ENV_ID, num_envs=2, frame_skip=5, obs_noise=0.01)
    assert envs.metadata["render_fps"] == 200 and envs.dt == pytest.approx(0.005)


def test_obs_noise_per_sub_env_matches_single_env():
    envs = gym.make_vec(ENV_ID, num_envs=3, obs_noise=0.02, max_episode_steps=10)
    vobs, _ = envs.reset(seed=20)
    single = gym.make(ENV_ID, obs_noise=0.02, max_episode_steps=10)
    sobs, _ = single.reset(seed=22)
    np.testing.assert_allclose(sobs, vobs[2], rtol=0, atol=1e-6)
    for _ in range(15):  # through one autoreset: the reset draws come from the same generator
        vobs, *_ = envs.step(np.full((3, 1), 0.5, np.float32))
        sobs, _, te, tr, _ = single.step(np.array([0.5], np.float32))
        if te or tr:
            sobs, _ = single.reset()
        np.testing.assert_allclose(sobs, vobs[2], rtol=0, atol=1e-6)


def test_render_returns_one_frame_per_sub_env():
    envs = gym.make_vec(ENV_ID, num_envs=2, render_mode="rgb_array", width=320, height=200)
    envs.reset(seed=0)
    frames = envs.render()
    assert isinstance(frames, tuple) and len(frames) == 2
    assert all(f.shape == (200, 320, 3) and f.dtype == np.uint8 for f in frames)
    envs.close()


def test_successes_are_reported_in_final_info():
    envs = gym.make_vec(ENV_ID, num_envs=4)
    envs.reset(seed=0, options={"step_height": 0.12})
    succeeded = np.zeros(4, bool)
    for _ in range(400):
        _, rewards, terminated, truncated, infos = envs.step(np.full((4, 1), 0.5, np.float32))
        for i in np.flatnonzero(terminated & ~succeeded):
            assert infos["final_info"]["is_success"][i] and infos["final_info"]["reward_success"][i] == 10.0
            assert rewards[i] > 9.0
            succeeded[i] = True
        if succeeded.all():
            break
    assert succeeded.all()
