"""State copies of the CrawlerStep envs: deepcopy / pickle mid-episode, get_state / set_state, spec JSON."""

from __future__ import annotations

import copy
import json
import pickle
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from _helpers import assert_vector_copies_continue_bitwise
from _helpers import run_bytes as run
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)
from crawler_gym.envs import CrawlerStepEnv, CrawlerStepVectorEnv
from crawler_gym.physics import DEFAULT_PARAMS, CrawlerParams
from crawler_gym.physics.simulator import SLIP, STICK

ENV_ID = "crawler_gym:CrawlerStep-v0"


ACTIONS = np.random.default_rng(0).uniform(-0.2, 1.0, (160, 1)).astype(np.float32)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_single_env_copies_continue_mid_episode_bitwise(how):
    env = gym.make(ENV_ID, obs_noise=0.02, max_episode_steps=60)  # noise and resets exercise the generator
    env.reset(seed=3)
    run(env, ACTIONS[:25])
    sim = env.unwrapped.sim
    assert np.isin(sim.contact, (STICK, SLIP)).any() and sim.belt[0, 1] != 0.0  # mid-episode, in contact
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.sim is not sim
    assert run(clone, ACTIONS) == run(env, ACTIONS)  # through the 60-step time limit and two resets


def test_vector_env_copies_continue_bitwise():
    envs = gym.make_vec(ENV_ID, num_envs=3, obs_noise=0.02, max_episode_steps=40)
    envs.reset(seed=1)
    assert_vector_copies_continue_bitwise(envs)


def test_get_state_set_state_plans_from_a_state():
    env = gym.make(ENV_ID, obs_noise=0.01).unwrapped
    env.reset(seed=5, options={"step_height": 0.15})
    run(env, ACTIONS[:40], reset_on_end=False)
    state = env.get_state()
    first = run(env, ACTIONS[40:100], reset_on_end=False)
    env.set_state(state)
    assert run(env, ACTIONS[40:100], reset_on_end=False) == first  # the same branch again, noise included
    env.set_state(state)
    other = run(env, -ACTIONS[40:100], reset_on_end=False)  # another candidate from the same state
    assert other != first
    fresh = CrawlerStepEnv(obs_noise=0.01)  # another env of the same config, never reset
    fresh.set_state(state)
    assert run(fresh, ACTIONS[40:100], reset_on_end=False) == first
    assert state["task"]["sim.state"].shape == (1, 6) and set(state) == {"config", "task", "rng", "info"}
    state["task"]["sim.state"][0, 0] += 1.0  # a copy: editing it leaves the env alone
    assert env.sim.state[0, 0] != state["task"]["sim.state"][0, 0]


def test_set_state_mid_climb_restores_the_corner_contact_state():
    """On the step edge with the continuous corner rules, the contact normals and edge slots are state too."""
    env = CrawlerStepEnv(smooth_step_corners=True)
    env.reset(seed=1, options={"step_height": 0.16, "start_gap": 0.1})
    full = np.ones((1,), dtype=np.float32)
    for _ in range(60):  # 1.2 s at full speed: the belt is on the edge
        env.step(full)
    assert (env.sim.edge_corner >= 0).any() and np.abs(env.sim.contact_normal).sum() > 0
    state = env.get_state()
    first = run(env, ACTIONS[:80], reset_on_end=False)
    fresh = CrawlerStepEnv(smooth_step_corners=True)
    fresh.set_state(state)
    assert run(fresh, ACTIONS[:80], reset_on_end=False) == first
    v0 = CrawlerStepEnv()  # the v0 rules give another trajectory from the same start
    v0.reset(seed=1, options={"step_height": 0.16, "start_gap": 0.1})
    for _ in range(60):
        v0.step(full)
    assert v0.sim.state.tobytes() != state["task"]["sim.state"].tobytes()


def test_set_state_rejects_foreign_or_malformed_states():
    env = CrawlerStepEnv()
    env.reset(seed=0)
    state = env.get_state()
    with pytest.raises(ValueError, match=r"state\['config'\] differs from this env's config"):
        CrawlerStepEnv(frame_skip=10).set_state(state)
    with pytest.raises(ValueError, match=r"state must be a get_state\(\) result with the keys"):
        env.set_state({"task": state["task"]})
    bad = {**state, "task": {**state["task"], "sim.belt": np.zeros((1, 2))}}
    with pytest.raises(ValueError, match=r"state\['task'\]\['sim.belt'\] must have shape \(1 or 1, 3\), got \(1, 2\)"):
        env.set_state(bad)


def test_vector_get_state_set_state_per_sub_env_and_broadcast():
    envs = CrawlerStepVectorEnv(num_envs=4, obs_noise=0.01, autoreset_mode=AutoresetMode.NEXT_STEP)
    envs.reset(seed=2)
    acts = np.random.default_rng(2).uniform(0.0, 1.0, (60, 4, 1)).astype(np.float32)
    for a in acts[:30]:
        envs.step(a)
    one = envs.get_state(indices=[2])
    assert one["task"]["sim.state"].shape == (1, 6) and one["steps"].tolist() == [30]
    envs.set_state(one)  # every sub-env now continues from sub-env 2's state
    same = np.full((4, 1), acts[30, 2, 0], np.float32)
    obs, *_ = envs.step(same)
    assert all(obs[i].tobytes() == obs[2].tobytes() for i in range(4))
    before = envs.get_state()
    ref = [envs.step(a)[0] for a in acts[30:]]
    envs.set_state(before)
    again = [envs.step(a)[0] for a in acts[30:]]
    assert np.array(ref).tobytes() == np.array(again).tobytes()
    with pytest.raises(ValueError, match=r"indices must be distinct sub-env indices in \[0, 3\]"):
        envs.get_state(indices=[4])


# ------------------------------------------------------------------------------------------------ spec round trip
def test_spec_json_round_trip_with_params():
    params = replace(DEFAULT_PARAMS, gravity=9.5, geometry=replace(DEFAULT_PARAMS.geometry, mass=22.0, inertia=1.1))
    env = gym.make(ENV_ID, params=params, step_height_range=(0.12, 0.14))
    text = env.spec.to_json()
    again = gym.make(EnvSpec.from_json(text))
    assert again.unwrapped.config == env.unwrapped.config
    assert isinstance(again.unwrapped.config.params, CrawlerParams) and again.unwrapped.config.params == params
    a, b = env.reset(seed=0), again.reset(seed=0)
    assert a[0].tobytes() == b[0].tobytes()
    assert json.loads(text)["kwargs"]["params"]["geometry"]["mass"] == 22.0


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"geometry": {"mas": 20.0}}, r"^params.geometry: unknown field 'mas'; allowed: length, width, "),
        ({"geometry": {"mass": -1.0}}, r"^params.geometry.mass must be in \(0, 100000\], got -1.0$"),
        ({"motor": {"max_speed": 0.0}}, r"^params.motor.max_speed must be in \(0, 20\]"),
        ({"step_friction": {"mu_s": 0.5, "mu_d": 0.9}}, r"^params.step_friction.mu_d must be in \[0, mu_s=0.5\]"),
        ({"step_friction": [0.5]}, r"^params.step_friction must be a \(mu_s, mu_d\) pair"),
        ({"gravty": 9.0}, r"^params: unknown field 'gravty'; allowed: geometry, contact, motor, "),
        ({"geometry": 3}, r"^params.geometry must be a CrawlerGeometry or a dict of its fields, got int$"),
    ],
)
def test_nested_params_dict_errors_name_the_nested_field(params, match):
    with pytest.raises(ValueError, match=match):
        CrawlerStepEnv(params=params)
    with pytest.raises(ValueError, match=match):
        gym.make_vec(ENV_ID, num_envs=2, params=params)


def test_nested_params_dict_equals_the_dataclass():
    env = CrawlerStepEnv(params={"geometry": {"mass": 22.0}, "ground_friction": [0.7, 0.6], "contact": {}})
    p = env.config.params
    assert p == replace(
        DEFAULT_PARAMS,
        geometry=replace(DEFAULT_PARAMS.geometry, mass=22.0),
        ground_friction=replace(DEFAULT_PARAMS.ground_friction, mu_s=0.7, mu_d=0.6),
    )
