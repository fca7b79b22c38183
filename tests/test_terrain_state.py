"""State copies of the terrain envs (CrawlerStairs-v0 / CrawlerTerrain-v0): deepcopy / pickle of the single env
mid-episode, get_state / set_state of the single and the vector env (terrain, curriculum level, generator,
latency queue, edge contacts), continuing bitwise."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from _helpers import assert_vector_copies_continue_bitwise
from _helpers import run_bytes as run
from gymnasium.vector import AutoresetMode

import crawler_gym  # noqa: F401  (registers the envs)
from crawler_gym.envs.crawler_terrain import CrawlerTerrainEnv, CrawlerTerrainVectorEnv
from crawler_gym.physics.simulator import SLIP, STICK

RAND_IDS = ("CrawlerStairsRandomized-v0", "CrawlerTerrainRandomized-v0")
#: Curriculum on (levels move on every reset), extra scalar noise: every generator draw and level is exercised.
KW = {"curriculum": True, "max_init_level": 5, "scan_noise": 0.01}
ACTIONS = np.random.default_rng(0).uniform(-0.1, 1.0, (160, 1)).astype(np.float32)


def on_the_edge(env) -> CrawlerTerrainEnv:
    """Drive a stairs env onto its first stair edge (an edge contact slot holds a corner)."""
    for _ in range(200):
        env.step(np.ones(1, np.float32))
        if (env.unwrapped.sim.edge_corner >= 0).any():
            return env
    raise AssertionError("never reached a stair edge")


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize("env_id", RAND_IDS)
def test_single_env_copies_continue_mid_episode_bitwise(env_id, how):
    env = gym.make(env_id, max_episode_steps=60, **KW)
    env.reset(seed=3, options={"latency_steps": 3})
    run(env, ACTIONS[:25])
    sim = env.unwrapped.sim
    assert np.isin(sim.contact, (STICK, SLIP)).any() and sim.belt[0, 1] != 0.0  # mid-episode, in contact
    assert env.unwrapped.task._queue[0, :3].any()  # actions in flight
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.sim is not sim
    assert run(clone, ACTIONS) == run(env, ACTIONS)  # through the 60-step time limit, two resets, level moves


def test_get_state_set_state_plans_from_a_state_on_a_stair_edge():
    env = CrawlerTerrainEnv(
        kind="stairs",
        randomization={"latency_steps": (2, 2), "mass_scale": (0.9, 1.1), "obs_noise_std": {"height_scan": 0.01}},
        **KW,
    )
    env.reset(seed=5, options={"rise": 0.15, "start_gap": 0.1})
    on_the_edge(env)
    sim = env.sim
    assert (sim.edge_corner >= 0).any() and np.isin(sim.contact[0, sim.n_shoes :], (STICK, SLIP)).any()
    state = env.get_state()
    first = run(env, ACTIONS[:80], reset_on_end=False)
    env.set_state(state)
    assert run(env, ACTIONS[:80], reset_on_end=False) == first  # the same branch again, noise included
    env.set_state(state)
    assert run(env, -ACTIONS[:80], reset_on_end=False) != first  # another candidate from the same state
    fresh = CrawlerTerrainEnv(kind="stairs", randomization=env.config.randomization, **KW)  # never reset: no terrain
    fresh.set_state(state)
    assert fresh.task.terrains[0] is state["task"]["terrains"][0] and fresh.sim.terrains[0] is fresh.task.terrains[0]
    assert run(fresh, ACTIONS[:80], reset_on_end=False) == first
    assert fresh.sim.crawler_values("mass")[0] == env.sim.crawler_values("mass")[0] != 25.0
    assert set(state) == {"config", "task", "rng", "curriculum", "info"} and state["task"]["sim.state"].shape == (1, 6)
    state["task"]["sim.state"][0, 0] += 1.0  # a copy: editing it leaves the env alone
    assert env.sim.state[0, 0] != state["task"]["sim.state"][0, 0]


def test_set_state_carries_the_curriculum_into_the_next_reset():
    """The level and the last outcome are state: the next reset of a restored env moves the level and draws the
    next terrain exactly as the original's does."""
    env = CrawlerTerrainEnv(kind="course", **KW)
    env.reset(seed=8)
    run(env, ACTIONS[:30], reset_on_end=False)
    state = env.get_state()
    assert state["curriculum"]["stepped"] and state["curriculum"]["level"] == state["task"]["levels"][0]
    other = CrawlerTerrainEnv(kind="course", **KW)
    other.reset(seed=99)  # not stepped: its next reset would keep its level (and draw nothing for it)
    other.set_state(state)
    a, b = env.reset(), other.reset()
    assert a[0].tobytes() == b[0].tobytes() and a[1] == b[1]
    np.testing.assert_array_equal(env.task.terrains[0].vertices, other.task.terrains[0].vertices)


def test_set_state_rejects_foreign_or_malformed_states():
    env = CrawlerTerrainEnv()
    env.reset(seed=0)
    state = env.get_state()
    with pytest.raises(ValueError, match=r"state\['config'\] differs from this env's config"):
        CrawlerTerrainEnv(kind="course").set_state(state)
    with pytest.raises(ValueError, match=r"state must be a get_state\(\) result with the keys"):
        env.set_state({"task": state["task"]})
    with pytest.raises(ValueError, match=r"state\['task'\]\['terrains'\] must be a list of 1 \(or 1\) Terrain"):
        env.set_state({**state, "task": {**state["task"], "terrains": ["stairs"]}})
    bad = {**state, "task": {**state["task"], "sim.belt": np.zeros((1, 2))}}
    with pytest.raises(ValueError, match=r"state\['task'\]\['sim.belt'\] must have shape \(1 or 1, 3\), got \(1, 2\)"):
        env.set_state(bad)
    with pytest.raises(ValueError, match=r"state\['curriculum'\] must be a dict with the keys level, stepped, success"):
        env.set_state({**state, "curriculum": {}})
    again = CrawlerTerrainEnv()
    again.set_state(state)  # the rejected attempts left nothing half-written in env
    assert run(again, ACTIONS[:20], reset_on_end=False) == run(env, ACTIONS[:20], reset_on_end=False)


@pytest.mark.parametrize("env_id", RAND_IDS)
def test_vector_get_state_set_state_per_sub_env_and_broadcast(env_id):
    envs = gym.make_vec(env_id, num_envs=4, autoreset_mode=AutoresetMode.NEXT_STEP, max_episode_steps=45, **KW)
    envs.reset(seed=2)
    acts = np.random.default_rng(2).uniform(0.0, 1.0, (90, 4, 1)).astype(np.float32)
    for a in acts[:30]:
        envs.step(a)
    u = envs.unwrapped
    one = u.get_state(indices=[2])
    assert one["task"]["sim.state"].shape == (1, 6) and one["steps"].tolist() == [30]
    assert len(one["task"]["terrains"]) == 1 and set(one["curriculum"]) == {"fresh", "stepped", "success"}
    u.set_state(one)  # every sub-env now continues from sub-env 2's state (its terrain, crawler, queue)
    assert all(t is one["task"]["terrains"][0] for t in u.task.terrains)
    same = np.full((4, 1), acts[30, 2, 0], np.float32)
    obs, *_ = envs.step(same)
    assert all(obs[i].tobytes() == obs[2].tobytes() for i in range(4))
    before = u.get_state()
    ref = [np.concatenate([np.ravel(x) for x in envs.step(a)[:4]]).tobytes() for a in acts[30:]]  # autoresets
    u.set_state(before)
    again = [np.concatenate([np.ravel(x) for x in envs.step(a)[:4]]).tobytes() for a in acts[30:]]
    assert ref == again
    fresh = CrawlerTerrainVectorEnv(
        4, max_episode_steps=45, autoreset_mode=AutoresetMode.NEXT_STEP, **gym.spec(env_id).kwargs, **KW
    )
    fresh.set_state(before)  # never reset: every sub-env's terrain comes from the state
    assert [np.concatenate([np.ravel(x) for x in fresh.step(a)[:4]]).tobytes() for a in acts[30:]] == ref
    with pytest.raises(ValueError, match=r"indices must be distinct sub-env indices in \[0, 3\]"):
        u.get_state(indices=[4])
    with pytest.raises(ValueError, match="before the first reset"):
        CrawlerTerrainVectorEnv(4, **gym.spec(env_id).kwargs, **KW).set_state(one, indices=[0])


def test_vector_env_copies_continue_bitwise():
    envs = gym.make_vec("CrawlerStairsRandomized-v0", num_envs=3, max_episode_steps=40, **KW)
    envs.reset(seed=1)
    assert_vector_copies_continue_bitwise(envs)
