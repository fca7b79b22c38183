"""Domain randomization of CrawlerStairs-v0 / CrawlerTerrain-v0 (the step env's ``randomization.py`` code, shared):
off is bitwise the recorded trajectories; draws, their reach into the physics, latency, sensor noise and bias of the
terrain observation (height scan included), options, infos, the registered randomized variants."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _helpers import (
    ZERO,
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
from terrain_reference_trajectory import REFERENCE, record

import crawler_gym  # noqa: F401  (registers the envs)
from crawler_gym.envs import CrawlerStepEnv
from crawler_gym.envs.crawler_terrain import CrawlerTerrainEnv, CrawlerTerrainVectorEnv
from crawler_gym.envs.randomization import (
    EVERYTHING_TOGETHER,
    EVERYTHING_TOGETHER_TERRAIN,
    OFFSETS,
    SCALES,
    TERRAIN_OBS_NAMES,
    DomainRandomization,
    TerrainDomainRandomization,
    draw_randomization,
)
from crawler_gym.envs.terrain_task import DRAW_ORDER
from crawler_gym.physics import DEFAULT_PARAMS

IDS = ("CrawlerStairs-v0", "CrawlerTerrain-v0")
RAND_IDS = ("CrawlerStairsRandomized-v0", "CrawlerTerrainRandomized-v0")
#: Enables the randomization without changing the crawler (every other value comes from the options).
ON = {"mass_scale": (0.5, 2.0)}
#: A stairs scenario with 0.3 m of flat ground ahead of the belt: settling and short drives stay on the ground.
FLAT = {"n_steps": 3, "rise": 0.12, "run": 0.35, "start_gap": 0.3}


def settle(opts: dict, steps: int = 5, randomization=None, **kw) -> CrawlerTerrainEnv:
    """A stairs env reset with ``opts`` (mass nominal unless given) and ``steps`` steps at rest."""
    env = CrawlerTerrainEnv(kind="stairs", randomization=randomization or ON, **kw)
    env.reset(seed=0, options={"mass_scale": 1.0, **FLAT, **opts})
    for _ in range(steps):
        env.step(ZERO)
    return env


# ------------------------------------------------------------------------------------------ off: v0 unchanged
def test_default_terrain_envs_are_bitwise_the_recorded_reference():
    """Both terrain envs (single and vector, clean and noisy with the curriculum on, through resets) reproduce, bit
    for bit, the trajectories recorded from the code before their domain randomization existed."""
    assert_matches_reference(REFERENCE, record())


@pytest.mark.parametrize("env_id", IDS)
def test_off_has_no_draws_and_no_rand_infos(env_id):
    for env in (gym.make(env_id), gym.make(env_id, randomization=None), gym.make(env_id, randomization={})):
        assert not env.unwrapped.config.randomization.enabled
        _, info = env.reset(seed=0)
        assert not rand_info(info)
        _, *_, info = env.step(ZERO)
        assert not rand_info(info)
    assert TerrainDomainRandomization() == TerrainDomainRandomization.coerce(None)
    assert not TerrainDomainRandomization().enabled and TerrainDomainRandomization(latency_steps=(0, 1)).enabled


# ---------------------------------------------------------------------------------------------------- draws
@pytest.mark.parametrize("env_id", RAND_IDS)
def test_draws_are_reproducible_per_seed_and_reported(env_id):
    r = EVERYTHING_TOGETHER_TERRAIN
    a, infos, _ = check_draws_reproducible_and_in_range(env_id, r, DRAW_ORDER, 30)
    assert "rand_obs_bias_height_scan" in infos[0] and "rand_obs_bias_step_distance" not in infos[0]
    # the draws are the pure function's, from the env's generator right after the scenario's draws
    rng = np.random.default_rng(123)
    _, info = a.reset(seed=123)
    if "Stairs" in env_id:
        rng.integers(3, 6)
        rng.uniform(size=3)  # rise, run, start gap
    else:
        rng.integers(0, 2**31 - 1)
        rng.uniform()  # course seed, difficulty
    expected = draw_randomization(r, rng)
    assert {f"rand_{k}": v for k, v in expected.items()} == rand_info(info)


def test_reset_options_fix_each_draw():
    env = gym.make("CrawlerStairsRandomized-v0")
    fixed = {"mass_scale": 1.1, "latency_steps": 2, "cg_forward_offset": 0.004, "obs_bias_height_scan": 0.03}
    info, free = check_reset_options_fix_each_draw(env, fixed)
    assert (info["rise"], info["run"]) == (free["rise"], free["run"])  # the scenario too


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"mass_scale": 0.0}, r"options\['mass_scale'\] must be in \[0.05, 20\]"),
        ({"latency_steps": 1.5}, r"options\['latency_steps'\] must be an int in \[0, 50\]"),
        ({"cg_up_offset": 0.5}, r"options\['cg_up_offset'\] must be in \[-0.1, 0.1\]"),
        ({"obs_bias_height_scan": float("nan")}, r"options\['obs_bias_height_scan'\] must be finite"),
        ({"obs_bias_step_distance": 0.1}, r"unknown reset option 'obs_bias_step_distance' for kind 'course'"),
        ({"mass": 1.0}, r"unknown reset option 'mass' for kind 'course'; allowed: course_seed, .*mass_scale"),
    ],
)
def test_bad_draw_options_raise(options, match):
    with pytest.raises(ValueError, match=match):
        gym.make("CrawlerTerrainRandomized-v0").reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("randomization", "match"),
    [
        ({"mass": (0.8, 1.2)}, r"^randomization: unknown field 'mass'; allowed: mass_scale, inertia_scale, "),
        ({"mass_scale": (1.2, 0.8)}, r"^randomization.mass_scale\[1\] must be in \[1.2, 20\], got 0.8$"),
        (
            {"obs_noise_std": {"step_distance": 0.01}},
            r"^randomization.obs_noise_std: unknown observation 'step_distance'; allowed: pitch, .*, height_scan$",
        ),
        (EVERYTHING_TOGETHER, r"^randomization.obs_noise_std: unknown observation 'step_distance'"),
        ({"obs_bias_std": {"height_scan": -1}}, r"^randomization.obs_bias_std\['height_scan'\] must be in \[0, 10\]"),
        ("strong", r"^randomization must be a DomainRandomization, a dict of its fields or None, got str$"),
    ],
)
def test_bad_randomization_arguments_raise_one_line(randomization, match):
    for make in (
        lambda: CrawlerTerrainEnv(randomization=randomization),
        lambda: CrawlerTerrainVectorEnv(2, kind="course", randomization=randomization),
    ):
        with pytest.raises(ValueError, match=match) as exc:
            make()
        assert "\n" not in str(exc.value)


def test_randomizations_convert_between_the_envs_where_the_components_exist():
    """One set of ranges for both observations where they share their components; a name that only one of them
    has is refused by the other (no silent drop)."""
    shared = DomainRandomization(mass_scale=(0.9, 1.1), latency_steps=(0, 2), obs_noise_std={"pitch": 0.02})
    env = CrawlerTerrainEnv(randomization=shared)
    assert env.config.randomization == TerrainDomainRandomization(
        mass_scale=(0.9, 1.1), latency_steps=(0, 2), obs_noise_std={"pitch": 0.02}
    )
    back = CrawlerStepEnv(randomization=env.config.randomization).config.randomization
    assert type(back) is DomainRandomization and back == shared
    with pytest.raises(ValueError, match=r"unknown observation 'height_scan'; allowed: pitch, .*, cg_height$"):
        CrawlerStepEnv(randomization=EVERYTHING_TOGETHER_TERRAIN)


# ------------------------------------------------------------------------------------- each reaches the physics
def test_heavier_draw_gives_a_larger_static_normal_force_sum():
    check_heavier_draw_gives_a_larger_static_normal_force_sum(settle)


def test_stiffer_contact_sinks_less_and_more_damping_settles_slower():
    check_stiffer_contact_sinks_less_and_more_damping_settles_slower(settle)


def test_larger_inertia_pitches_slower():
    check_larger_inertia_pitches_slower(settle, DEFAULT_PARAMS.geometry.pitch_inertia)


def test_motor_draws_set_the_belt_ramp_and_top_speed():
    check_motor_draws_set_the_belt_ramp_and_top_speed(settle, {"start_gap": 1.0})  # 40 steps on flat ground


def test_cg_offset_moves_the_cg_the_belt_the_start_gap_and_the_climb_outline():
    base = settle({})
    for dx, dz in ((0.01, 0.0), (-0.01, 0.005)):
        env = settle({"cg_forward_offset": dx, "cg_up_offset": dz}, steps=0)
        sim, task = env.sim, env.task
        assert sim.crawler_values("cg_forward")[0] == pytest.approx(0.236 + dx)
        assert np.allclose(sim.body_offset[0], (-dx, -dz))
        assert sim.state[0, 2] != base.sim.state[0, 2]  # another rest pitch
        # the start gap is measured from this crawler's (shifted) belt front at its rest pose
        face = task.terrains[0].vertices[np.flatnonzero(np.diff(task.terrains[0].vertices[:, 0]) == 0.0)[0], 0]
        assert face - sim.outline_world(256)[0, :, 0].max() == pytest.approx(0.3, abs=1e-9)
        # the climb criterion tests this crawler's own outline
        np.testing.assert_array_equal(task._outline[0], sim.climb_outline()[0])
        assert not np.array_equal(task._outline[0], base.task._outline[0])


def test_a_crawler_with_a_shifted_cg_still_succeeds_on_the_top_landing():
    """The 0.12 m/s climb of test_terrain_envs' easy flight, by a crawler whose CG sits 1 cm forward and 5 mm up:
    the success test uses its own belt outline, so it ends as a success on the top landing."""
    env = gym.make("CrawlerStairs-v0", randomization=ON)
    env.reset(
        seed=0,
        options={
            "n_steps": 3,
            "rise": 0.12,
            "run": 0.35,
            "start_gap": 0.2,
            "mass_scale": 1.0,
            "cg_forward_offset": 0.01,
            "cg_up_offset": 0.005,
        },
    )
    for _ in range(2000):
        _, _, term, trunc, info = env.step(np.array([0.2], dtype=np.float32))
        if term or trunc:
            break
    assert info["is_success"] and info["z_position"] > 3 * 0.12 and info["rand_cg_forward_offset"] == 0.01


@pytest.mark.parametrize("k", [0, 1, 3])
def test_a_latency_of_k_steps_applies_the_action_k_steps_late(k):
    check_a_latency_of_k_steps_applies_the_action_k_steps_late(settle, k)


# ------------------------------------------------------------------------------------------ sensor noise, bias
def test_noise_std_per_component_is_measured_in_its_unit_and_the_scan_samples_are_independent():
    std = {n: 0.004 * (j + 1) for j, n in enumerate(TERRAIN_OBS_NAMES)}  # 4 mm .. 32 mm, distinct per name
    clean = settle({}, steps=0)
    noisy = settle({}, steps=0, randomization={"obs_noise_std": std})
    diffs = noise_diffs_at_rest(clean, noisy)
    want = [std[n] for n in TERRAIN_OBS_NAMES[:7]] + [std["height_scan"]] * 16
    np.testing.assert_allclose(diffs.std(axis=0), want, rtol=0.08)
    assert np.all(np.abs(diffs.mean(axis=0)) < 0.15 * diffs.std(axis=0))  # zero mean, no bias configured
    corr = np.corrcoef(diffs[:, 7:].T)[np.triu_indices(16, 1)]
    assert np.abs(corr).max() < 0.15  # white across the scan: one normal per sample


def test_bias_is_constant_within_an_episode_one_for_the_whole_scan_and_drawn_per_episode():
    bias_std = {"pitch": 0.02, "cg_height": 0.005, "height_scan": 0.01}
    noisy = CrawlerTerrainEnv(kind="course", randomization={"obs_bias_std": bias_std})
    clean = CrawlerTerrainEnv(kind="course")
    seen = []
    for episode in range(3):
        _, info = noisy.reset(seed=episode)
        clean.reset(seed=episode)
        names = TERRAIN_OBS_NAMES[:7] + ("height_scan",) * 16
        bias = np.array([info[f"rand_obs_bias_{n}"] for n in names])
        assert all(info[f"rand_obs_bias_{n}"] != 0.0 for n in bias_std)
        assert sum(info[f"rand_obs_bias_{n}"] != 0.0 for n in TERRAIN_OBS_NAMES) == 3
        assert_obs_offset_by(noisy, clean, bias)
        seen.append(bias)
    assert len({tuple(b) for b in seen}) == 3


def test_scalar_noise_arguments_and_per_component_noise_add_in_quadrature():
    env = CrawlerTerrainEnv(
        obs_noise=0.03,
        scan_noise=0.02,
        scan_points=4,
        randomization={"obs_noise_std": {"pitch": 0.04, "belt_command": 0.01, "height_scan": math.sqrt(0.0012)}},
    )
    expected = np.array([0.05, 0.03, 0.03, 0.03, 0.01, 0.03, 0.03, 0.04, 0.04, 0.04, 0.04])
    np.testing.assert_allclose(env.task.noise_std, expected, rtol=1e-12)


# --------------------------------------------------------------------------------------- the registered variants
@pytest.mark.parametrize(("env_id", "base"), list(zip(RAND_IDS, IDS, strict=True)))
def test_registered_variants_have_the_everything_together_ranges(env_id, base):
    spec, plain = gym.spec(env_id), gym.spec(base)
    assert spec.entry_point == plain.entry_point and spec.vector_entry_point == plain.vector_entry_point
    assert spec.max_episode_steps == plain.max_episode_steps and spec.kwargs["kind"] == plain.kwargs["kind"]
    r = gym.make(env_id).unwrapped.config.randomization
    assert r == EVERYTHING_TOGETHER_TERRAIN and type(r) is TerrainDomainRandomization
    # The step variant's physics and latency ranges, as numbers (EVERYTHING_TOGETHER_TERRAIN copies them from
    # EVERYTHING_TOGETHER, so comparing the two constants could not fail).
    assert {name: getattr(r, name) for name in (*SCALES, *OFFSETS, "latency_steps")} == {
        "mass_scale": (0.8, 1.2),
        "inertia_scale": (0.8, 1.2),
        "contact_k_scale": (0.5, 2.0),
        "contact_b_scale": (0.5, 2.0),
        "max_accel_scale": (0.7, 1.3),
        "max_speed_scale": (1.0, 1.0),
        "cg_forward_offset": (-0.01, 0.01),
        "cg_up_offset": (-0.005, 0.005),
        "latency_steps": (0, 3),
    }
    assert r.obs_noise_std == {
        "pitch": 0.02,
        "pitch_rate": 0.1,
        "forward_velocity": 0.05,
        "vertical_velocity": 0.05,
        "belt_command": 0.0,
        "belt_speed": 0.02,
        "cg_height": 0.01,
        "height_scan": 0.01,
    }
    assert not any(r.obs_bias_std.values())


@pytest.mark.parametrize("env_id", RAND_IDS)
def test_gymnasium_and_sb3_check_env_are_clean_for_the_randomized_variants(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(env_id).unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)
    assert not caught, [str(w.message) for w in caught]


def test_randomized_spec_json_round_trip():
    env = gym.make(
        "CrawlerTerrainRandomized-v0",
        randomization={**{"obs_bias_std": {"height_scan": 0.01}}, "latency_steps": (1, 2)},
    )
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.config == env.unwrapped.config
    assert type(again.unwrapped.config.randomization) is TerrainDomainRandomization
    assert env.reset(seed=1)[0].tobytes() == again.reset(seed=1)[0].tobytes()


@pytest.mark.parametrize("env_id", RAND_IDS)
def test_vector_equals_single_per_seed_with_randomization(env_id):
    """make_vec(<randomized>, 4) sub-env i equals gym.make reset with seed s + i: draws (infos), latency, noise
    and physics, through autoresets and the curriculum."""
    n, seed, steps = 4, 30, 90
    actions = np.random.default_rng(4).uniform(0.0, 1.0, (steps, n, 1)).astype(np.float32)
    kw = {"curriculum": True, "max_init_level": 5}
    envs = gym.make_vec(env_id, num_envs=n, max_episode_steps=30, **kw)
    v_obs, v_rew, v_done, v_info = record_vector_episodes(envs, actions, seed)
    assert np.array(v_done).sum() >= n
    for i in range(n):
        env = gym.make(env_id, max_episode_steps=30, **kw)
        obs, info = env.reset(seed=seed + i)
        assert rand_info(info) == {k: v_info[0][k][i] for k in rand_info(info)}
        np.testing.assert_array_equal(obs, v_obs[0][i])
        for t in range(steps):
            obs, reward, terminated, truncated, info = env.step(actions[t, i])
            np.testing.assert_allclose(obs, v_obs[t + 1][i], rtol=0, atol=1e-6)
            assert abs(reward - v_rew[t][i]) <= 1e-9 and (terminated or truncated) == v_done[t][i]
            if terminated or truncated:
                obs, info = env.reset()  # the autoreset's draws: the same generator
                assert rand_info(info) == {k: v_info[t + 1][k][i] for k in rand_info(info)}
                assert info["level"] == v_info[t + 1]["level"][i]


@pytest.mark.parametrize("mode", ["SameStep", "NextStep"])
def test_randomized_vector_infos_match_sync_vector_env(mode):
    """rand_* infos (floats; the latency an int array) with SyncVectorEnv's layout, in both autoreset modes."""
    from gymnasium.vector import AutoresetMode
    from test_terrain_envs import _assert_same, _assert_same_infos

    env_id = "CrawlerStairsRandomized-v0"
    native = gym.make_vec(env_id, num_envs=3, max_episode_steps=12, autoreset_mode=mode)
    sync = gym.make_vec(
        env_id,
        num_envs=3,
        vectorization_mode="sync",
        max_episode_steps=12,
        vector_kwargs={"autoreset_mode": AutoresetMode(mode)},
    )
    a, b = native.reset(seed=3), sync.reset(seed=3)
    _assert_same(a[0], b[0])
    _assert_same_infos(a[1], b[1])
    assert a[1]["rand_latency_steps"].dtype == b[1]["rand_latency_steps"].dtype == np.int64
    for act in np.random.default_rng(1).uniform(-1.0, 1.0, (30, 3, 1)).astype(np.float32):
        x, y = native.step(act), sync.step(act)
        for p, q in zip(x[:4], y[:4], strict=True):
            _assert_same(p, q)
        _assert_same_infos(x[4], y[4])


def test_nominal_crawler_after_a_randomized_episode_is_the_nominal_one_again():
    env = CrawlerTerrainEnv(randomization=ON)
    env.reset(seed=0, options={"mass_scale": 1.5, "cg_forward_offset": 0.01})
    _, info = env.reset(seed=0, options={"mass_scale": 1.0})
    assert info["rand_mass_scale"] == 1.0
    ref = CrawlerTerrainEnv()
    ref.reset(seed=0)
    assert_nominal_crawler_again(env, ref)
    np.testing.assert_array_equal(env.task.terrains[0].vertices, ref.task.terrains[0].vertices)  # the same gap
    np.testing.assert_array_equal(env.task._outline, ref.task._outline)
    for a in np.random.default_rng(0).uniform(0.0, 1.0, (40, 1)).astype(np.float32):
        assert env.step(a)[0].tobytes() == ref.step(a)[0].tobytes()
