"""CrawlerStep-v0 single env: registration, API checkers, determinism, input validation, task semantics."""

from __future__ import annotations

import importlib
import math
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym
from crawler_gym.envs.crawler_step import CRAWLER_STEP_MAX_EPISODE_STEPS, OBS_HIGH, OBS_LOW, CrawlerStepEnv
from crawler_gym.physics import CONCRETE, TILE, simulate
from crawler_gym.policies import ConstantSpeedPolicy

ENV_ID = "crawler_gym:CrawlerStep-v0"
PAPER = {"step_friction": (1.44, 1.2), "ground_friction": (0.6, 0.5), "start_gap": 0.20}


def run_policy(env: gym.Env, policy, options: dict, seed: int = 0, max_steps: int = 10_000):
    obs, info = env.reset(seed=seed, options=options)
    for _ in range(max_steps):
        action, _ = policy.predict(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return terminated, truncated, info


# ------------------------------------------------------------------------------------------------ registration
def test_make_without_importing_crawler_gym_first():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'crawler_gym' not in sys.modules\n"
        "env = gym.make('crawler_gym:CrawlerStep-v0')\n"
        "print(env.spec.max_episode_steps, type(env.unwrapped).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(CRAWLER_STEP_MAX_EPISODE_STEPS), "CrawlerStepEnv"]


def test_registration_is_guarded_against_reimport():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        importlib.reload(crawler_gym)
    assert not [w for w in caught if "CrawlerStep" in str(w.message)]
    spec = gym.spec("CrawlerStep-v0")
    assert spec.max_episode_steps == CRAWLER_STEP_MAX_EPISODE_STEPS == 1500
    assert spec.vector_entry_point == "crawler_gym.envs.crawler_step_vector:CrawlerStepVectorEnv"


# ------------------------------------------------------------------------------------------------------ checkers
def test_gymnasium_check_env_passes_without_warnings():
    from gymnasium.utils.env_checker import check_env

    for render_mode in (None, "rgb_array"):
        env = gym.make(ENV_ID, render_mode=render_mode)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        assert not caught, [str(w.message) for w in caught]
        env.close()


def test_sb3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, warn=True)
    assert not caught, [str(w.message) for w in caught]


def test_spaces_and_metadata():
    env = gym.make(ENV_ID)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    obs_space = env.observation_space
    assert obs_space.shape == (9,) and obs_space.dtype == np.float32
    assert np.all(np.isfinite(obs_space.low)) and np.all(np.isfinite(obs_space.high))
    assert env.metadata["render_fps"] == CrawlerStepEnv.metadata["render_fps"] == 50
    assert env.unwrapped.dt == pytest.approx(0.02)
    fast = gym.make(ENV_ID, frame_skip=10)
    assert fast.metadata["render_fps"] == 100 and fast.unwrapped.dt == pytest.approx(0.01)
    assert CrawlerStepEnv.metadata["render_fps"] == 50  # the class-level value is untouched


def test_pickle_round_trip():
    env = CrawlerStepEnv(frame_skip=10, step_height_range=(0.12, 0.13), obs_noise=0.01)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config


# -------------------------------------------------------------------------------------------------- determinism
def rollout(env: gym.Env, seed: int, actions: np.ndarray):
    obs, _ = env.reset(seed=seed)
    out_obs, out_rew = [obs], []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out_obs.append(obs)
        out_rew.append(reward)
        if terminated or truncated:
            obs, _ = env.reset()
            out_obs.append(obs)
    return np.array(out_obs), np.array(out_rew)


@pytest.mark.parametrize("obs_noise", [0.0, 0.01])
def test_same_seed_same_actions_bitwise_identical(obs_noise):
    actions = np.random.default_rng(1).uniform(-0.3, 1.0, (300, 1)).astype(np.float32)
    a = rollout(gym.make(ENV_ID, obs_noise=obs_noise), 7, actions)
    b = rollout(gym.make(ENV_ID, obs_noise=obs_noise), 7, actions)
    assert a[0].tobytes() == b[0].tobytes()
    assert a[1].tobytes() == b[1].tobytes()


def test_different_seeds_draw_different_scenarios():
    env = gym.make(ENV_ID)
    scenarios = {tuple(env.reset(seed=s)[1].values()) for s in range(5)}
    assert len(scenarios) == 5
    for s in range(20):
        info = env.reset(seed=s)[1]
        assert 0.10 <= info["step_height"] <= 0.20 and 0.10 <= info["start_gap"] <= 0.35
        assert 1.0 <= info["step_mu_d"] <= 1.4 and info["step_mu_s"] == pytest.approx(1.2 * info["step_mu_d"])
        assert 0.4 <= info["ground_mu_d"] <= 0.6 and info["ground_mu_s"] == pytest.approx(1.2 * info["ground_mu_d"])


def test_reset_options_fix_values_and_the_rest_is_drawn():
    env = gym.make(ENV_ID)
    _, free = env.reset(seed=3)
    obs, info = env.reset(seed=3, options={"step_height": 0.123, "step_friction": CONCRETE})
    assert info["step_height"] == 0.123 and (info["step_mu_s"], info["step_mu_d"]) == (1.44, 1.2)
    # The other draws are unchanged: every key is always drawn, the options only override.
    assert info["start_gap"] == free["start_gap"] and info["ground_mu_d"] == free["ground_mu_d"]
    sim = env.unwrapped.sim
    assert sim.scen[0, 1] == 0.123 and tuple(sim.fric[0, 1]) == (1.44, 1.2) and tuple(sim.fric[0, 2]) == (1.44, 1.2)
    assert obs[7] == np.float32(0.123)
    _, info = env.reset(options={"start_gap": 0.3, "ground_friction": (0.7, 0.55)})
    assert info["start_gap"] == 0.3 and (info["ground_mu_s"], info["ground_mu_d"]) == (0.7, 0.55)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"step_hieght": 0.1}, r"unknown reset option 'step_hieght'; allowed options: step_height"),
        ({"step_height": 0.5}, r"options\['step_height'\] must be in \[0, 0.4\]"),
        ({"step_height": float("nan")}, r"options\['step_height'\] must be finite"),
        ({"start_gap": -0.1}, r"options\['start_gap'\] must be in \[0, 1\]"),
        ({"step_friction": (0.5, 0.6)}, r"options\['step_friction'\].*mu_d must be in \[0, mu_s=0.5\]"),
        ({"ground_friction": 0.5}, r"options\['ground_friction'\] must be a \(mu_s, mu_d\) pair"),
        ({"ground_friction": (6.0, 1.0)}, r"options\['ground_friction'\].*mu_s must be in \[0, 5\]"),
        ("step_height=0.1", r"options must be a dict"),
    ],
)
def test_bad_reset_options_raise(options, match):
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"frame_skip": 0}, "frame_skip must be an int in"),
        ({"frame_skip": 2.5}, "frame_skip must be an int in"),
        ({"step_height_range": (0.2, 0.1)}, r"step_height_range\[1\] must be in \[0.2, 0.4\]"),
        ({"step_height_range": (0.1, 0.5)}, r"step_height_range\[1\] must be in"),
        ({"start_gap_range": 0.2}, "start_gap_range must be a"),
        ({"step_mu_d_range": (1.0, 5.0)}, r"step_mu_d_range\[1\]"),
        ({"obs_noise": -1.0}, "obs_noise must be in"),
        ({"render_mode": "ansi"}, "render_mode must be None or one of"),
        ({"params": "paper"}, "params must be a CrawlerParams"),
        ({"frame_skipp": 10}, r"CrawlerStepEnv got an unknown argument 'frame_skipp'; allowed: (\w+, )*frame_skip, "),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CrawlerStepEnv(**kwargs)


def test_an_unknown_argument_is_also_the_type_error_python_raises():
    with pytest.raises(TypeError, match=r"got an unknown argument 'obs_nosie'"):  # callers catching TypeError
        CrawlerStepEnv(obs_nosie=0.1)


# ------------------------------------------------------------------------------------------------------ actions
@pytest.mark.parametrize("bad", [np.array([np.nan], np.float32), np.array([np.inf]), [-np.inf]])
def test_non_finite_action_raises_naming_the_action(bad):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be finite"):
        env.step(bad)


@pytest.mark.parametrize("bad", [np.zeros(2, np.float32), np.zeros((1, 1), np.float32), 0.5, "fast", None])
def test_wrong_shaped_action_raises(bad):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must"):
        env.step(bad)


def test_out_of_range_finite_action_is_clipped():
    a, b = gym.make(ENV_ID), gym.make(ENV_ID)
    a.reset(seed=4)
    b.reset(seed=4)
    for big, one in (([7.5], [1.0]), ([-3.0], [-1.0])):
        oa, ra, *_ = a.unwrapped.step(np.array(big, np.float32))
        ob, rb, *_ = b.unwrapped.step(np.array(one, np.float32))
        assert oa.tobytes() == ob.tobytes() and ra == rb
        assert oa[4] == np.float32(one[0])  # the command channel shows the clipped command
    assert a.unwrapped.sim.belt[0, 2] == -a.unwrapped.sim.params.motor.max_speed


# ------------------------------------------------------------------------------------------ observation, reward
def test_observation_reads_the_state():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0, options={"start_gap": 0.25, "step_height": 0.15})
    sim = env.unwrapped.sim
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert obs[0] == np.float32(sim.state[0, 2]) and obs[8] == np.float32(sim.state[0, 1])
    assert obs[7] == np.float32(0.15)
    # The range reading is the gap from the belt's front-most point (settled pose: pitch ~1 deg).
    assert obs[6] == pytest.approx(sim.scen[0, 0] - sim.outline_world(4096)[0, :, 0].max(), abs=1e-4)
    assert obs[6] == pytest.approx(0.25, abs=5e-3)
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0], np.float32))
    c, s = math.cos(sim.state[0, 2]), math.sin(sim.state[0, 2])
    vx, vz = sim.state[0, 3:5]
    assert obs[2] == pytest.approx(c * vx + s * vz, abs=1e-6) and obs[3] == pytest.approx(-s * vx + c * vz, abs=1e-6)
    assert obs[4] == 1.0 and obs[5] == pytest.approx(sim.belt[0, 1] / 0.6, abs=1e-6)
    assert np.all(obs >= OBS_LOW.astype(np.float32)) and np.all(obs <= OBS_HIGH.astype(np.float32))


def test_obs_noise_perturbs_sensors_but_not_the_command():
    clean, noisy = gym.make(ENV_ID), gym.make(ENV_ID, obs_noise=0.01)
    oc, _ = clean.reset(seed=2)
    on, _ = noisy.reset(seed=2)
    for _ in range(5):
        oc, *_ = clean.step(np.array([0.5], np.float32))
        on, *_ = noisy.step(np.array([0.5], np.float32))
    diff = on - oc
    assert diff[4] == 0.0
    assert np.all(diff[[0, 1, 2, 3, 5, 6, 8]] != 0.0) and np.all(np.abs(diff) < 0.06)
    assert np.array_equal(clean.unwrapped.sim.state, noisy.unwrapped.sim.state)  # noise never reaches physics


def test_reward_terms_add_up_and_forward_progress_pays():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    x0 = env.unwrapped.sim.state[0, 0]
    total = 0.0
    for _ in range(25):
        _, reward, _, _, info = env.step(np.array([1.0], np.float32))
        terms = [info[f"reward_{t}"] for t in ("forward", "height", "ctrl", "success", "failure")]
        assert reward == pytest.approx(sum(terms), abs=1e-12)
        assert info["reward_ctrl"] == pytest.approx(-0.01)
        total += info["reward_forward"]
    assert total == pytest.approx(10.0 * (info["x_position"] - x0), rel=1e-9) and total > 0.5


def test_backing_away_fails_the_episode():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated) and steps < 200:
        _, reward, terminated, truncated, info = env.step(np.array([-1.0], np.float32))
        steps += 1
    assert terminated and not truncated and steps < 100 and reward < -9.0
    assert info["backed_off"] and not info["is_success"] and not info["tipped"]
    assert info["reward_failure"] == -10.0 and info["x_position"] < -0.3


def test_time_limit_truncates_with_is_success_false():
    env = gym.make(ENV_ID, max_episode_steps=5)
    env.reset(seed=0)
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(np.array([0.0], np.float32))
    assert truncated and not terminated and info["is_success"] is False


# ------------------------------------------------------------------------------------------ the paper's baseline
def test_constant_speed_baseline_matches_simulate_and_the_paper():
    """The paper's constant 0.12 m/s crawler, same start gap (0.20 m) and friction as ``simulate``'s default."""
    env = gym.make(ENV_ID)
    policy = ConstantSpeedPolicy()
    results = {}
    for h in (0.160, 0.165):
        terminated, truncated, info = run_policy(env, policy, {"step_height": h, **PAPER})
        traj = simulate(h, step_friction=CONCRETE, ground_friction=TILE)
        assert info["is_success"] == traj.climbed, (h, info, traj.climbed)
        results[h] = info["is_success"]
        if info["is_success"]:
            assert terminated and info["time"] == pytest.approx(traj.climb_time, abs=0.1)
    assert results == {0.160: True, 0.165: False}, "paper: climbs 160 mm, fails 165 mm at 0.12 m/s"


def test_success_is_the_physics_climb_criterion():
    env = gym.make(ENV_ID)
    sim = env.unwrapped.sim
    obs, _ = env.reset(seed=0, options={"step_height": 0.12, **PAPER})
    for _ in range(1000):
        obs, _, terminated, truncated, info = env.step(np.array([0.5], np.float32))
        # reported on the first control step at which the physics' criterion holds, never before
        assert info["is_success"] == bool(sim.climbed()[0])
        if terminated or truncated:
            break
    assert terminated and info["is_success"] and info["reward_success"] == 10.0 and info["reward_failure"] == 0.0


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        CrawlerStepEnv().step(np.zeros(1, np.float32))


def test_a_diverged_physics_state_ends_the_episode_as_a_failure():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    sim.status[0] = 1  # what the kernel sets when a crawler's state turns non-finite (it then freezes it)
    with pytest.warns(UserWarning, match="non-finite physics state"):
        obs, reward, terminated, truncated, info = env.step(np.array([0.5], np.float32))
    assert terminated and info["diverged"] and not info["is_success"] and reward == pytest.approx(-10.0, abs=0.1)
    assert np.all(np.isfinite(obs))
    env.reset()
    assert sim.status[0] == 0
