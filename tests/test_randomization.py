"""Domain randomization (crawler_gym.envs.randomization): draws, their reach into the physics, latency, sensor
noise and bias, options, infos, the registered CrawlerStepRandomized-v0, and the unchanged default CrawlerStep-v0."""

from __future__ import annotations

import copy
import math
import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from _helpers import (
    assert_matches_reference,
    assert_nominal_crawler_again,
    assert_obs_offset_by,
    check_a_latency_of_k_steps_applies_the_action_k_steps_late,
    check_draws_reproducible_and_in_range,
    check_heavier_draw_gives_a_larger_static_normal_force_sum,
    check_larger_inertia_pitches_slower,
    check_motor_draws_set_the_belt_ramp_and_top_speed,
    check_reset_options_fix_each_draw,
    check_stiffer_contact_sinks_less_and_more_damping_settles_slower,
    noise_diffs_at_rest,
    rand_info,
    record_vector_episodes,
)
from gymnasium.envs.registration import EnvSpec
from reference_trajectory import REFERENCE, record

import crawler_gym  # noqa: F401  (registers the envs)
from crawler_gym.envs import CrawlerStepEnv, CrawlerStepVectorEnv
from crawler_gym.envs.randomization import (
    DRAW_ORDER,
    EVERYTHING_TOGETHER,
    OBS_NAMES,
    DomainRandomization,
    draw_randomization,
)
from crawler_gym.physics import DEFAULT_PARAMS

ENV_ID = "crawler_gym:CrawlerStep-v0"
RAND_ID = "crawler_gym:CrawlerStepRandomized-v0"
#: Enables the randomization without changing the crawler (every other value comes from the options).
ON = {"mass_scale": (0.5, 2.0)}


def settle(opts: dict, steps: int = 5, randomization=None, **kw) -> CrawlerStepEnv:
    """A single env reset with ``opts`` (mass nominal unless given) and ``steps`` steps at rest."""
    env = CrawlerStepEnv(randomization=randomization or ON, **kw)
    env.reset(seed=0, options={"mass_scale": 1.0, "start_gap": 0.3, **opts})
    for _ in range(steps):
        env.step(np.zeros(1, np.float32))
    return env


# ------------------------------------------------------------------------------------------ off: v0 unchanged
def test_default_env_is_bitwise_the_recorded_reference():
    """CrawlerStep-v0 (single and vector, with and without obs_noise, through resets) reproduces, bit for bit,
    the trajectories recorded from the code before domain randomization existed."""
    assert_matches_reference(REFERENCE, record())


def test_off_has_no_draws_and_no_rand_infos():
    for env in (gym.make(ENV_ID), gym.make(ENV_ID, randomization=None), gym.make(ENV_ID, randomization={})):
        assert not env.unwrapped.config.randomization.enabled
        _, info = env.reset(seed=0)
        assert not rand_info(info)
        _, *_, info = env.step(np.zeros(1, np.float32))
        assert not rand_info(info)
    assert DomainRandomization() == DomainRandomization.coerce(None) and not DomainRandomization().enabled


# ---------------------------------------------------------------------------------------------------- draws
def test_draws_are_reproducible_per_seed_and_reported():
    r = EVERYTHING_TOGETHER
    a, _, drawn = check_draws_reproducible_and_in_range(RAND_ID, r, DRAW_ORDER, 40)
    for info in drawn:
        assert all(info[f"rand_obs_bias_{n}"] == 0.0 for n in OBS_NAMES)
    # the draws are what the pure function draws after the scenario (4 uniforms), from the env's generator
    rng = np.random.default_rng(123)
    _, info = a.reset(seed=123)
    rng.uniform(size=4)
    expected = draw_randomization(r, rng)
    assert {f"rand_{k}": v for k, v in expected.items()} == rand_info(info)


def test_widening_one_range_leaves_the_other_draws_of_a_seed():
    narrow = draw_randomization(DomainRandomization(mass_scale=(0.9, 1.1)), np.random.default_rng(5))
    wide = draw_randomization(
        DomainRandomization(mass_scale=(0.9, 1.1), latency_steps=(0, 4), contact_k_scale=(0.5, 2.0)),
        np.random.default_rng(5),
    )
    assert narrow["mass_scale"] == wide["mass_scale"] and list(narrow) == list(wide) == list(DRAW_ORDER)


def test_reset_options_fix_each_draw():
    env = gym.make(RAND_ID)
    fixed = {"mass_scale": 1.1, "latency_steps": 2, "cg_forward_offset": 0.004, "obs_bias_pitch": 0.03}
    info, free = check_reset_options_fix_each_draw(env, fixed)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"mass_scale": 0.0}, r"options\['mass_scale'\] must be in \[0.05, 20\]"),
        ({"latency_steps": 1.5}, r"options\['latency_steps'\] must be an int in \[0, 50\]"),
        ({"cg_up_offset": 0.5}, r"options\['cg_up_offset'\] must be in \[-0.1, 0.1\]"),
        ({"obs_bias_pitch": float("nan")}, r"options\['obs_bias_pitch'\] must be finite"),
        ({"mass": 1.0}, r"unknown reset option 'mass'; allowed options: step_height, .*mass_scale"),
    ],
)
def test_bad_draw_options_raise(options, match):
    with pytest.raises(ValueError, match=match):
        gym.make(RAND_ID).reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("randomization", "match"),
    [
        ({"mass": (0.8, 1.2)}, r"^randomization: unknown field 'mass'; allowed: mass_scale, inertia_scale, "),
        ({"mass_scale": (1.2, 0.8)}, r"^randomization.mass_scale\[1\] must be in \[1.2, 20\], got 0.8$"),
        ({"mass_scale": 1.2}, r"^randomization.mass_scale must be a \(low, high\) pair of numbers"),
        ({"latency_steps": (0, 2.5)}, r"^randomization.latency_steps must be a \(low, high\) pair of ints"),
        ({"obs_noise_std": {"pich": 0.1}}, r"^randomization.obs_noise_std: unknown observation 'pich'; allowed: pitch"),
        ({"obs_bias_std": {"pitch": -1}}, r"^randomization.obs_bias_std\['pitch'\] must be in \[0, 10\]"),
        ("strong", r"^randomization must be a DomainRandomization, a dict of its fields or None, got str$"),
    ],
)
def test_bad_randomization_arguments_raise_one_line(randomization, match):
    with pytest.raises(ValueError, match=match):
        CrawlerStepEnv(randomization=randomization)
    with pytest.raises(ValueError, match=match):
        CrawlerStepVectorEnv(num_envs=2, randomization=randomization)


# ------------------------------------------------------------------------------------- each reaches the physics
def test_heavier_draw_gives_a_larger_static_normal_force_sum():
    check_heavier_draw_gives_a_larger_static_normal_force_sum(settle)


def test_stiffer_contact_sinks_less_and_more_damping_settles_slower():
    check_stiffer_contact_sinks_less_and_more_damping_settles_slower(settle)


def test_larger_inertia_pitches_slower():
    check_larger_inertia_pitches_slower(settle, DEFAULT_PARAMS.geometry.pitch_inertia)


def test_motor_draws_set_the_belt_ramp_and_top_speed():
    check_motor_draws_set_the_belt_ramp_and_top_speed(settle)


def test_cg_offset_moves_the_cg_and_the_belt_geometry_with_it():
    base = settle({})
    for dx, dz in ((0.01, 0.0), (-0.01, 0.005)):
        env = settle({"cg_forward_offset": dx, "cg_up_offset": dz})
        sim = env.sim
        assert sim.crawler_values("cg_forward")[0] == pytest.approx(0.236 + dx)
        assert np.allclose(sim.body_offset[0], (-dx, -dz))
        assert sim.state[0, 2] != base.sim.state[0, 2]  # another rest pitch
        # the start gap and the front distance are measured from the (shifted) belt front
        front = sim.outline_world(4096)[0, :, 0].max()
        obs = env.task.observe([env.np_random])[0]
        assert obs[6] == pytest.approx(sim.scen[0, 0] - front, abs=1e-4)
        assert sim.scen[0, 0] - front == pytest.approx(0.3, abs=5e-3)


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_a_latency_of_k_steps_applies_the_action_k_steps_late(k):
    check_a_latency_of_k_steps_applies_the_action_k_steps_late(settle, k)


# ------------------------------------------------------------------------------------------ sensor noise, bias
def test_noise_std_per_component_is_measured_in_its_unit():
    std = {n: 0.004 * (j + 1) for j, n in enumerate(OBS_NAMES)}  # 4 mm .. 36 mm, distinct per component
    clean = settle({}, steps=0)
    noisy = settle({}, steps=0, randomization={"obs_noise_std": std})
    diffs = noise_diffs_at_rest(clean, noisy)
    measured = diffs.std(axis=0)
    np.testing.assert_allclose(measured, [std[n] for n in OBS_NAMES], rtol=0.08)
    assert np.all(np.abs(diffs.mean(axis=0)) < 0.15 * measured)  # zero mean, no bias configured


def test_bias_is_constant_within_an_episode_and_drawn_per_episode():
    bias_std = {"pitch": 0.02, "step_distance": 0.01, "cg_height": 0.005}
    noisy = CrawlerStepEnv(randomization={"obs_bias_std": bias_std})
    clean = CrawlerStepEnv()
    seen = []
    for episode in range(3):
        _, info = noisy.reset(seed=episode, options={"start_gap": 0.3})
        clean.reset(seed=episode, options={"start_gap": 0.3})
        bias = np.array([info[f"rand_obs_bias_{n}"] for n in OBS_NAMES])
        assert np.count_nonzero(bias) == 3 and all(info[f"rand_obs_bias_{n}"] != 0.0 for n in bias_std)
        assert_obs_offset_by(noisy, clean, bias)
        seen.append(bias)
    assert len({tuple(b) for b in seen}) == 3


def test_scalar_obs_noise_and_per_component_noise_add_in_quadrature():
    env = CrawlerStepEnv(obs_noise=0.03, randomization={"obs_noise_std": {"pitch": 0.04, "belt_command": 0.01}})
    expected = np.full(9, 0.03)
    expected[4] = 0.01
    expected[0] = 0.05
    np.testing.assert_allclose(env.task.noise_std, expected, rtol=1e-12)


# --------------------------------------------------------------------------------------- the registered variant
def test_registered_variant_has_the_everything_together_ranges():
    spec = gym.spec("CrawlerStepRandomized-v0")
    assert spec.entry_point == gym.spec("CrawlerStep-v0").entry_point and spec.max_episode_steps == 1500
    assert spec.vector_entry_point == gym.spec("CrawlerStep-v0").vector_entry_point
    r = gym.make(RAND_ID).unwrapped.config.randomization
    assert r == EVERYTHING_TOGETHER
    assert (r.mass_scale, r.inertia_scale, r.contact_k_scale, r.contact_b_scale, r.max_accel_scale) == (
        (0.8, 1.2),
        (0.8, 1.2),
        (0.5, 2.0),
        (0.5, 2.0),
        (0.7, 1.3),
    )
    assert r.latency_steps == (0, 3) and r.max_speed_scale == (1.0, 1.0)
    assert round(3 * gym.make(RAND_ID).unwrapped.dt, 9) == 0.06  # 3 steps = 60 ms at 50 Hz
    assert r.obs_noise_std == {
        "pitch": 0.02,
        "pitch_rate": 0.1,
        "forward_velocity": 0.05,
        "vertical_velocity": 0.05,
        "belt_command": 0.0,
        "belt_speed": 0.02,
        "step_distance": 0.01,
        "step_height": 0.005,
        "cg_height": 0.01,
    }
    assert max(abs(v) for v in r.cg_forward_offset + r.cg_up_offset) <= 0.01


def test_gymnasium_check_env_is_clean_for_the_randomized_variant():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(RAND_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not caught, [str(w.message) for w in caught]


def test_randomized_spec_json_round_trip():
    env = gym.make(RAND_ID, randomization=replace(EVERYTHING_TOGETHER, obs_bias_std={"pitch": 0.01}))
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.config == env.unwrapped.config
    assert env.reset(seed=1)[0].tobytes() == again.reset(seed=1)[0].tobytes()


def test_vector_equals_single_per_seed_with_randomization():
    """make_vec(CrawlerStepRandomized-v0, 8) sub-env i equals gym.make reset with seed s + i: draws (infos),
    latency, noise and physics, through autoresets (the parallel kernel for 8, the serial one for 1)."""
    n, seed, steps = 8, 30, 120
    actions = np.random.default_rng(4).uniform(0.0, 1.0, (steps, n, 1)).astype(np.float32)
    envs = gym.make_vec(RAND_ID, num_envs=n, max_episode_steps=50)
    v_obs, v_rew, v_done, v_info = record_vector_episodes(envs, actions, seed)
    assert np.array(v_done).sum() >= 8
    for i in range(n):
        env = gym.make(RAND_ID, max_episode_steps=50)
        obs, info = env.reset(seed=seed + i)
        assert rand_info(info) == {k: v_info[0][k][i] for k in rand_info(info)}
        np.testing.assert_allclose(obs, v_obs[0][i], rtol=0, atol=1e-6)
        for t in range(steps):
            obs, reward, terminated, truncated, info = env.step(actions[t, i])
            np.testing.assert_allclose(obs, v_obs[t + 1][i], rtol=0, atol=1e-5)
            assert abs(reward - v_rew[t][i]) <= 1e-9 and (terminated or truncated) == v_done[t][i]
            if terminated or truncated:
                obs, info = env.reset()  # the autoreset's draws: the same generator
                nxt = {k: v_info[t + 1][k][i] for k in rand_info(info)}
                assert rand_info(info) == nxt


def test_copies_and_states_carry_the_latency_queue_and_draws():
    env = gym.make(RAND_ID)
    env.reset(seed=2, options={"latency_steps": 3})
    acts = np.random.default_rng(0).uniform(0.0, 1.0, (80, 1)).astype(np.float32)
    for a in acts[:10]:
        env.step(a)
    clone = copy.deepcopy(env)
    state = env.unwrapped.get_state()
    ref = [env.step(a)[0].tobytes() for a in acts[10:]]
    assert [clone.step(a)[0].tobytes() for a in acts[10:]] == ref
    fresh = gym.make(RAND_ID).unwrapped
    fresh.set_state(state)
    assert [fresh.step(a)[0].tobytes() for a in acts[10:]][:50] == ref[:50]
    assert fresh.sim.crawler_values("mass")[0] == env.unwrapped.sim.crawler_values("mass")[0] != 25.0


def test_nominal_crawler_after_a_randomized_episode_is_the_nominal_one_again():
    env = CrawlerStepEnv(randomization=ON)
    env.reset(seed=0, options={"mass_scale": 1.5, "cg_forward_offset": 0.01})
    _, info = env.reset(seed=0, options={"mass_scale": 1.0})
    assert info["rand_mass_scale"] == 1.0
    ref = CrawlerStepEnv()
    ref.reset(seed=0)
    assert_nominal_crawler_again(env, ref)
    assert math.isclose(env.sim.state[0, 1], ref.sim.state[0, 1], abs_tol=0.0)


@pytest.mark.parametrize("mode", ["SameStep", "NextStep"])
def test_randomized_vector_infos_match_sync_vector_env(mode):
    """rand_* infos (floats; the latency an int array) with SyncVectorEnv's layout, in both autoreset modes."""
    from gymnasium.vector import AutoresetMode
    from test_vector_env import assert_same, assert_same_infos

    native = gym.make_vec(RAND_ID, num_envs=3, max_episode_steps=12, autoreset_mode=mode)
    sync = gym.make_vec(
        RAND_ID,
        num_envs=3,
        vectorization_mode="sync",
        max_episode_steps=12,
        vector_kwargs={"autoreset_mode": AutoresetMode(mode)},
    )
    a, b = native.reset(seed=3), sync.reset(seed=3)
    assert_same(a[0], b[0])
    assert_same_infos(a[1], b[1])
    assert a[1]["rand_latency_steps"].dtype == b[1]["rand_latency_steps"].dtype == np.int64
    for act in np.random.default_rng(1).uniform(-1.0, 1.0, (30, 3, 1)).astype(np.float32):
        x, y = native.step(act), sync.step(act)
        for p, q in zip(x[:4], y[:4], strict=True):
            np.testing.assert_allclose(np.asarray(p, float), np.asarray(q, float), rtol=0, atol=1e-6)
        assert_same_infos_close(x[4], y[4])


def assert_same_infos_close(a: dict, b: dict):
    assert sorted(a) == sorted(b)
    for key, x in a.items():
        y = b[key]
        if isinstance(x, dict):
            assert_same_infos_close(x, y)
        elif key == "final_obs":
            assert all(
                (p is None and q is None) or np.allclose(p, q, rtol=0, atol=1e-6) for p, q in zip(x, y, strict=True)
            )
        else:
            assert np.asarray(x).dtype == np.asarray(y).dtype, key
            np.testing.assert_allclose(np.asarray(x, float), np.asarray(y, float), rtol=0, atol=1e-9)


def test_sb3_check_env_is_clean_for_the_randomized_variant():
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(RAND_ID).unwrapped, warn=True)
    assert not caught, [str(w.message) for w in caught]
