"""Gymnasium's vector wrappers on ``gym.make_vec("CrawlerStep-v0", autoreset_mode=NEXT_STEP)``, and the three
autoreset modes of the native vector env (same episodes, SyncVectorEnv's layout, partial resets)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.spaces import Box
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import vector as vw

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)
from crawler_gym.envs import CrawlerStepVectorEnv

ENV_ID = "crawler_gym:CrawlerStep-v0"
NEXT = AutoresetMode.NEXT_STEP
#: gymnasium's DtypeObservation builds its float64 Box through a float32 cast that numpy warns about (not ours).
BOX_CAST = pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")


def make(n: int = 3, mode: AutoresetMode = NEXT, **kw) -> CrawlerStepVectorEnv:
    return gym.make_vec(ENV_ID, num_envs=n, autoreset_mode=mode, max_episode_steps=kw.pop("steps", 20), **kw)


def actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    a = np.random.default_rng(seed).uniform(-0.2, 1.0, (steps, n, 1)).astype(np.float32)
    a[:, 0] = -1.0  # sub-env 0 backs away: terminations as well as truncations
    return a


# ------------------------------------------------------------------------------------------------ the wrappers
@BOX_CAST
def test_same_step_is_refused_by_the_observation_wrappers_and_next_step_is_not():
    with pytest.raises(ValueError, match="Expected autoreset_mode to be NEXT_STEP or DISABLED"):
        vw.DtypeObservation(gym.make_vec(ENV_ID, num_envs=2), np.float64)  # make_vec's default: SAME_STEP
    env = make()
    assert env.metadata["autoreset_mode"] == NEXT and env.autoreset_mode == NEXT
    vw.DtypeObservation(env, np.float64)


@BOX_CAST
def test_dtype_observation_and_transform_observation_are_the_raw_run_transformed():
    raw, dtype, transform = make(), vw.DtypeObservation(make(), np.float64), None
    space = Box(-1.0, 1.0, (9,), np.float32)
    transform = vw.TransformObservation(
        make(), np.tanh, observation_space=gym.vector.utils.batch_space(space, 3), single_observation_space=space
    )
    o_raw, _ = raw.reset(seed=1)
    o_dt, _ = dtype.reset(seed=1)
    o_tr, _ = transform.reset(seed=1)
    for a in actions(3, 50):
        assert o_dt.dtype == np.float64 and np.array_equal(o_dt, o_raw.astype(np.float64))
        assert np.array_equal(o_tr, np.tanh(o_raw))
        o_raw, r_raw, te_raw, tr_raw, _ = raw.step(a)
        o_dt, r_dt, te_dt, tr_dt, _ = dtype.step(a)
        o_tr, r_tr, te_tr, tr_tr, _ = transform.step(a)
        assert np.array_equal(r_raw, r_dt) and np.array_equal(r_raw, r_tr)
        assert np.array_equal(te_raw | tr_raw, te_dt | tr_dt) and np.array_equal(te_raw, te_tr)
    assert dtype.observation_space.dtype == np.float64 and dtype.single_observation_space.dtype == np.float64


def test_flatten_observation_keeps_the_batch_of_flat_observations():
    env = vw.FlattenObservation(make())
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3, 9) and env.single_observation_space.shape == (9,)
    for a in actions(3, 30):
        obs, *_ = env.step(a)
        assert obs.shape == (3, 9) and np.all(np.isfinite(obs))


def test_normalize_observation_standardises_with_running_statistics():
    env = vw.NormalizeObservation(make(8, steps=40))
    raw_obs = []
    obs, _ = env.reset(seed=0)
    for a in actions(8, 120):
        obs, *_ = env.step(a)
    rms = env.obs_rms
    assert rms.count > 8 * 120  # every step of every sub-env (resets included) updated the statistics
    assert np.all(rms.var[[0, 2, 8]] > 0)  # pitch, forward velocity, CG height vary
    # the returned observation is the raw one standardised by the running mean and variance
    env.update_running_mean = False
    obs, *_ = env.step(actions(8, 1, seed=5)[0])
    raw_obs = env.env._obs
    expected = (raw_obs - rms.mean) / np.sqrt(rms.var + env.epsilon)
    np.testing.assert_allclose(obs, expected.astype(obs.dtype), rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(obs.mean(axis=0)) < 5.0)


@pytest.mark.parametrize("mode", [NEXT, AutoresetMode.SAME_STEP])
def test_record_episode_statistics_counts_whole_episodes(mode):
    env = vw.RecordEpisodeStatistics(make(3, mode, steps=60))
    env.reset(seed=2)
    returns, lengths, seen = np.zeros(3), np.zeros(3, int), []
    pending = np.zeros(3, bool)
    for a in actions(3, 130):
        _, rewards, terminated, truncated, infos = env.step(a)
        if mode == NEXT:  # the reset step (reward 0) does not belong to an episode
            returns[pending], lengths[pending] = 0.0, 0
        live = ~pending if mode == NEXT else np.ones(3, bool)
        returns[live] += rewards[live]
        lengths[live] += 1
        done = terminated | truncated
        if done.any():
            ep = infos["episode"]
            for i in np.flatnonzero(done):
                assert ep["l"][i] == lengths[i] and ep["r"][i] == pytest.approx(returns[i], abs=1e-9)
                seen.append(int(ep["l"][i]))
            if mode == AutoresetMode.SAME_STEP:
                returns[done], lengths[done] = 0.0, 0
        pending = done
    assert 60 in seen and min(seen) < 60  # truncations at 60 steps and a failure (sub-env 0 backs away)


# ------------------------------------------------------------------------------------------- autoreset modes
def episodes(mode: AutoresetMode, n: int = 4, steps: int = 150, obs_noise: float = 0.01) -> list[list[dict]]:
    """Per sub-env, its episodes (observations, rewards, last info) under actions that depend only on the
    sub-env and the step within its episode, so both modes see the same actions."""
    table = actions(n, 60, seed=9)
    env = make(n, mode, steps=60, obs_noise=obs_noise)
    obs, info = env.reset(seed=4)
    eps: list[list[dict]] = [[] for _ in range(n)]
    cur = [{"obs": [obs[i]], "rew": [], "scenario": info["step_height"][i]} for i in range(n)]
    k = np.zeros(n, int)
    pending = np.zeros(n, bool)
    for _ in range(steps):
        a = table[np.minimum(k, 59), np.arange(n)]
        obs, rew, te, tr, infos = env.step(a)
        for i in range(n):
            if pending[i]:  # NEXT_STEP: the reset step starts the new episode
                assert rew[i] == 0.0 and not te[i] and not tr[i]
                cur[i] = {"obs": [obs[i]], "rew": [], "scenario": infos["step_height"][i]}
                k[i] = 0
                continue
            k[i] += 1
            cur[i]["rew"].append(rew[i])
            if te[i] or tr[i]:
                final = infos["final_info"] if mode == AutoresetMode.SAME_STEP else infos
                cur[i]["obs"].append(infos["final_obs"][i] if mode == AutoresetMode.SAME_STEP else obs[i])
                cur[i]["end"] = (bool(te[i]), bool(tr[i]), bool(final["is_success"][i]), bool(final["backed_off"][i]))
                eps[i].append(cur[i])
                if mode == AutoresetMode.SAME_STEP:
                    cur[i] = {"obs": [obs[i]], "rew": [], "scenario": infos["step_height"][i]}
                    k[i] = 0
            else:
                cur[i]["obs"].append(obs[i])
        pending = (te | tr) if mode == NEXT else np.zeros(n, bool)
    return eps


def test_next_step_and_same_step_give_the_same_episodes():
    same, nxt = episodes(AutoresetMode.SAME_STEP), episodes(NEXT)
    for i in range(4):
        assert len(nxt[i]) >= 2  # (NEXT_STEP spends one call per episode on the reset)
        for a, b in zip(same[i][: len(nxt[i])], nxt[i], strict=True):
            assert a["scenario"] == b["scenario"] and a["end"] == b["end"]
            assert np.array(a["obs"]).tobytes() == np.array(b["obs"]).tobytes()
            assert np.array(a["rew"]).tobytes() == np.array(b["rew"]).tobytes()
    assert any(e["end"][0] for e in same[0]) and any(e["end"][1] for e in same[1])


@pytest.mark.parametrize("obs_noise", [0.0, 0.02])
def test_next_step_matches_sync_vector_env_including_infos(obs_noise):
    from test_vector_env import assert_same, assert_same_infos

    n = 3
    native = make(n, steps=15, obs_noise=obs_noise)
    sync = gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="sync",
        max_episode_steps=15,
        obs_noise=obs_noise,
        vector_kwargs={"autoreset_mode": NEXT},
    )
    assert isinstance(sync, SyncVectorEnv)
    a_obs, a_info = native.reset(seed=8)
    b_obs, b_info = sync.reset(seed=8)
    assert_same(a_obs, b_obs)
    assert_same_infos(a_info, b_info)
    for act in actions(n, 40, seed=3):
        a = native.step(act)
        b = sync.step(act)
        for x, y in zip(a[:4], b[:4], strict=True):
            assert_same(x, y)
        assert_same_infos(a[4], b[4])


def test_disabled_mode_and_partial_resets():
    env = make(3, AutoresetMode.DISABLED, steps=5)
    obs0, _ = env.reset(seed=0)
    for _ in range(5):
        obs, _, te, tr, infos = env.step(np.full((3, 1), 0.3, np.float32))
    assert tr.all() and "final_obs" not in infos
    with pytest.raises(RuntimeError, match=r"sub-envs \[0, 1, 2\] ended their episodes; reset them"):
        env.step(np.zeros((3, 1), np.float32))
    mask = np.array([True, False, True])
    new, info = env.reset(options={"reset_mask": mask, "step_height": 0.13})
    assert np.array_equal(new[1], obs[1]) and not np.array_equal(new[0], obs[0])  # sub-env 1 kept its state
    assert np.array_equal(info["_step_height"], mask) and info["step_height"][0] == 0.13
    with pytest.raises(RuntimeError, match=r"sub-envs \[1\] ended"):
        env.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ValueError, match=r"options\['reset_mask'\] must be a \(3,\) bool numpy array"):
        env.reset(options={"reset_mask": [True, True, True]})


def test_bad_autoreset_mode_raises():
    with pytest.raises(ValueError, match=r"autoreset_mode must be one of NEXT_STEP \('NextStep'\)"):
        CrawlerStepVectorEnv(num_envs=2, autoreset_mode="next")
    assert CrawlerStepVectorEnv(num_envs=1, autoreset_mode="NextStep").metadata["autoreset_mode"] == NEXT
