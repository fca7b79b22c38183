"""crawler_gym.sb3.CrawlerVecEnv (SB3 VecEnv over the native vector env) and crawler_gym.policies."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from crawler_gym.envs import CrawlerStepVectorEnv
from crawler_gym.policies import ConstantSpeedPolicy, SB3Policy, load_policy
from crawler_gym.sb3 import CrawlerVecEnv, make_sb3_vec_env


def test_is_an_sb3_vec_env_with_the_single_spaces():
    venv = make_sb3_vec_env(4, seed=0)
    assert isinstance(venv, VecEnv) and isinstance(venv.venv, CrawlerStepVectorEnv)
    assert venv.num_envs == 4
    assert venv.observation_space == gym.make("crawler_gym:CrawlerStep-v0").observation_space
    assert venv.action_space.shape == (1,)
    obs = venv.reset()
    assert obs.shape == (4, 9) and obs.dtype == np.float32
    assert set(venv.reset_infos[0]) >= {"step_height", "start_gap"}
    obs, rewards, dones, infos = venv.step(np.zeros((4, 1), np.float32))
    assert rewards.shape == (4,) and rewards.dtype == np.float32 and dones.dtype == np.bool_
    assert len(infos) == 4 and all(info["TimeLimit.truncated"] is False for info in infos)
    assert all(isinstance(info["is_success"], bool) for info in infos)


def test_terminal_observation_and_time_limit_on_dones():
    venv = CrawlerVecEnv(num_envs=3, seed=1, max_episode_steps=60)
    venv.reset()
    actions = np.array([[-1.0], [0.0], [0.2]], np.float32)  # fail (backs away), truncated, truncated
    seen = {"fail": False, "trunc": False}
    for _ in range(61):
        obs, rewards, dones, infos = venv.step(actions)
        for i in np.flatnonzero(dones):
            info = infos[i]
            term = info["terminal_observation"]
            assert term.shape == (9,) and term.dtype == np.float32 and not np.array_equal(term, obs[i])
            assert "is_success" in info and info["is_success"] is False
            if info["backed_off"]:
                assert info["TimeLimit.truncated"] is False and rewards[i] < -9.0
                seen["fail"] = True
            else:
                assert info["TimeLimit.truncated"] is True
                seen["trunc"] = True
            assert set(venv.reset_infos[i]) >= {"step_height", "start_gap"}
    assert seen == {"fail": True, "trunc": True}


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_info_keys_select_the_step_infos(mode):
    """``info_keys``: the per-env step infos (also at an episode's end) carry only those keys besides SB3's; the
    values are those of the full infos; reset infos keep every key."""
    kw = {"num_envs": 3, "seed": 1, "max_episode_steps": 30, "autoreset_mode": mode}
    full, lean = CrawlerVecEnv(**kw), CrawlerVecEnv(info_keys=("is_success", "pitch"), **kw)
    full.reset(), lean.reset()
    actions = np.array([[-1.0], [0.0], [0.5]], np.float32)
    ends = 0
    for _ in range(31):
        *_, dones, infos_full = full.step(actions)
        *_, dones_lean, infos_lean = lean.step(actions)
        assert np.array_equal(dones, dones_lean)
        for i, (a, b) in enumerate(zip(infos_full, infos_lean, strict=True)):
            sb3 = {"TimeLimit.truncated", "terminal_observation"} if dones[i] else {"TimeLimit.truncated"}
            assert set(b) == {"is_success", "pitch"} | sb3
            assert all(np.array_equal(b[k], a[k]) for k in b)
            ends += int(dones[i])
    assert ends >= 3  # every env ended an episode: final infos were checked too
    assert set(lean.reset_infos[0]) >= {"step_height", "start_gap"}
    with pytest.raises(ValueError, match="info_keys must be a sequence"):
        CrawlerVecEnv(num_envs=1, info_keys="is_success")


def test_is_success_passes_through():
    venv = CrawlerVecEnv(num_envs=2, seed=0)
    venv.set_options({"step_height": 0.11})
    venv.reset()
    successes = 0
    for _ in range(400):
        _, _, dones, infos = venv.step(np.full((2, 1), 0.6, np.float32))
        successes += sum(info["is_success"] for info, done in zip(infos, dones, strict=True) if done)
        if successes >= 2:
            break
    assert successes >= 2


def test_seed_and_options_reach_the_next_reset():
    a, b = CrawlerVecEnv(num_envs=2), CrawlerVecEnv(num_envs=2)
    assert a.seed(3) == [3, 4]
    b.seed(3)
    assert np.array_equal(a.reset(), b.reset())
    a.set_options({"step_height": 0.111})
    a.reset()
    assert [info["step_height"] for info in a.reset_infos] == [0.111, 0.111]
    a.set_options([{"start_gap": 0.2}, {"start_gap": 0.3}])
    a.reset()
    assert [info["start_gap"] for info in a.reset_infos] == [0.2, 0.3]
    a.reset()  # options are used once
    assert [info["start_gap"] for info in a.reset_infos] != [0.2, 0.3]


def test_attribute_access():
    venv = CrawlerVecEnv(num_envs=3, seed=0, render_mode="rgb_array", width=160, height=100)
    assert venv.get_attr("render_mode") == ["rgb_array"] * 3
    assert venv.get_attr("max_episode_steps", indices=[0, 2]) == [1500, 1500]
    venv.set_attr("max_episode_steps", 77)
    assert venv.venv.max_episode_steps == 77
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    assert venv.env_method("__repr__", indices=1) == [repr(venv.venv)]
    assert venv.has_attr("sim")
    venv.reset()
    images = venv.get_images()
    assert len(images) == 3 and images[0].shape == (100, 160, 3)
    venv.close()


def test_bad_actions_raise():
    venv = CrawlerVecEnv(num_envs=2, seed=0)
    venv.reset()
    with pytest.raises(ValueError, match="action must be finite"):
        venv.step(np.array([[np.inf], [0.0]], np.float32))


@pytest.mark.slow
def test_ppo_learns_on_it_with_vecnormalize_and_vecmonitor(tmp_path):
    venv = VecNormalize(VecMonitor(CrawlerVecEnv(num_envs=8, seed=0, max_episode_steps=40)))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    # VecMonitor saw whole episodes (40-step limit) and their success flags
    assert len(model.ep_info_buffer) >= 8 and len(model.ep_success_buffer) >= 8
    # save as the training code does, and load through crawler_gym.policies
    model.save(tmp_path / "model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    policy = load_policy(tmp_path / "model.zip")
    assert isinstance(policy, SB3Policy) and policy.vecnormalize is not None
    raw = np.random.default_rng(0).uniform(-0.5, 0.5, (5, 9)).astype(np.float32)
    expected, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    got, _ = policy.predict(raw, deterministic=True)
    np.testing.assert_array_equal(got, expected)
    single, _ = policy.predict(raw[0])
    assert single.shape == (1,)
    assert isinstance(load_policy(tmp_path), SB3Policy)  # a folder holding model.zip
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path / "missing.zip")


def test_constant_speed_policy():
    policy = ConstantSpeedPolicy()
    assert policy.speed == 0.12
    action, state = policy.predict(np.zeros(9, np.float32))
    assert action.shape == (1,) and action.dtype == np.float32 and action[0] == np.float32(0.2) and state is None
    batch, _ = policy.predict(np.zeros((4, 9), np.float32), state="s")
    assert batch.shape == (4, 1) and np.all(batch == np.float32(0.2))
    assert ConstantSpeedPolicy(0.6).predict(np.zeros(9))[0][0] == 1.0
    with pytest.raises(ValueError, match=r"speed must be in \[-0.6, 0.6\]"):
        ConstantSpeedPolicy(0.7)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_same_results_over_a_native_env_in_any_autoreset_mode(mode):
    """Over NEXT_STEP / DISABLED the adapter resets ended sub-envs itself: observations, rewards, dones, infos
    (terminal_observation, TimeLimit.truncated, is_success) and reset_infos are those over SAME_STEP."""
    kw = {"num_envs": 3, "seed": 5, "max_episode_steps": 40, "obs_noise": 0.01}
    ref, other = CrawlerVecEnv(**kw), CrawlerVecEnv(autoreset_mode=mode, **kw)
    assert other.venv.metadata["autoreset_mode"] == mode
    assert np.array_equal(ref.reset(), other.reset())
    acts = np.random.default_rng(0).uniform(-0.2, 1.0, (130, 3, 1)).astype(np.float32)
    acts[:, 0] = -1.0  # backs away: terminations too
    ended = 0
    for a in acts:
        o1, r1, d1, i1 = ref.step(a)
        o2, r2, d2, i2 = other.step(a)
        assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes() and np.array_equal(d1, d2)
        for x, y in zip(i1, i2, strict=True):
            assert sorted(x) == sorted(y)
            for key in x:
                assert np.array_equal(x[key], y[key]), key
        assert ref.reset_infos == other.reset_infos
        ended += int(d1.sum())
    assert ended >= 4


def test_registered_variants_through_env_id():
    from crawler_gym.envs.randomization import EVERYTHING_TOGETHER

    venv = make_sb3_vec_env(3, seed=0, env_id="crawler_gym:CrawlerStepRandomized-v0", max_episode_steps=30)
    assert venv.venv.config.randomization == EVERYTHING_TOGETHER and venv.venv.max_episode_steps == 30
    venv.reset()
    assert 0 <= venv.reset_infos[1]["rand_latency_steps"] <= 3
    _, _, _, infos = venv.step(np.zeros((3, 1), np.float32))
    assert 0.8 <= infos[2]["rand_mass_scale"] <= 1.2
    over = make_sb3_vec_env(2, env_id="CrawlerStepRandomized-v0", randomization=None)  # kwargs override the spec
    assert not over.venv.config.randomization.enabled
    with pytest.raises(ValueError, match=r"env_id 'CartPole-v1' is not a crawler_gym env with a native vector env"):
        make_sb3_vec_env(2, env_id="CartPole-v1")
    stairs = make_sb3_vec_env(2, seed=0, env_id="CrawlerStairs-v0")  # any crawler_gym id, its registered limit
    assert stairs.venv.max_episode_steps == gym.spec("CrawlerStairs-v0").max_episode_steps
    assert stairs.reset().shape == (2, *gym.spec("CrawlerStairs-v0").make().observation_space.shape)
    with pytest.raises(ValueError, match=r"env_id 'Nope-v0' is not registered"):
        make_sb3_vec_env(2, env_id="Nope-v0")
