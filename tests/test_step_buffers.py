"""The per-step fast paths keep gymnasium's semantics: what a step returns is fresh (later steps and autoresets
never overwrite it, no two returned arrays share memory), and step terrains written directly are packed again."""

from __future__ import annotations

import copy
import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import crawler_gym  # noqa: F401  (registers the envs)
from crawler_gym.physics import BatchSimulator


def _arrays(tree, path=""):
    """(path, array) of every numpy array in a step result (tuples, dicts, object arrays of final_obs)."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _arrays(value, f"{path}/{key}")
    elif isinstance(tree, (tuple, list)):
        for j, value in enumerate(tree):
            yield from _arrays(value, f"{path}[{j}]")
    elif isinstance(tree, np.ndarray) and tree.dtype == object:
        yield path, tree
        for j, value in enumerate(tree):
            yield from _arrays(value, f"{path}[{j}]")
    elif isinstance(tree, np.ndarray):
        yield path, tree


def _assert_equal(a, b):
    pa, pb = dict(_arrays(a)), dict(_arrays(b))
    assert sorted(pa) == sorted(pb)
    for key, x in pa.items():
        y = pb[key]
        assert x.dtype == y.dtype and x.shape == y.shape, key
        if x.dtype != object:
            assert x.tobytes() == y.tobytes(), key


@pytest.mark.parametrize(
    "env_id", ["crawler_gym:CrawlerStep-v0", "crawler_gym:CrawlerStepRandomized-v0", "crawler_gym:CrawlerStairs-v0"]
)
@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_returned_arrays_stay_as_returned_and_share_no_memory(env_id, mode):
    n = 6
    envs = gym.make_vec(env_id, num_envs=n, max_episode_steps=4, autoreset_mode=mode)
    envs.reset(seed=3)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (11, n, 1)).astype(np.float32)
    actions[:, 0] = -1.0  # backs off: a termination besides the truncations every 4 steps
    kept = []
    for a in actions:
        out = envs.step(a)
        kept.append((out, copy.deepcopy(out)))
    assert any("final_info" in out[4] for out, _ in kept) or mode == AutoresetMode.NEXT_STEP
    for out, snapshot in kept:  # nothing returned earlier was overwritten by the later steps and resets
        _assert_equal(out, snapshot)
    for out, _ in kept:
        arrays = [(k, x) for k, x in _arrays(out) if x.dtype != object]
        for (ka, a), (kb, b) in itertools.combinations(arrays, 2):
            assert not np.shares_memory(a, b), (ka, kb)
        obs = out[0]
        obs += 1.0  # a caller may change what it got: the env's next partial reset must not see it
    state_obs = envs.unwrapped.get_state()["obs"]
    assert not np.shares_memory(state_obs, kept[-1][0][0])
    np.testing.assert_array_equal(state_obs, kept[-1][1][0])


def test_step_terrain_written_directly_is_packed_again():
    """``scen`` / ``fric`` written directly (as ``set_state`` does) take effect at the next ``advance``."""
    sim = BatchSimulator(2)
    sim.place(step_x=[0.6, 0.6], step_height=[0.10, 0.10])
    ref = BatchSimulator(2)
    ref.set_friction((0.6, 0.5), (1.8, 1.5), idx=[1])
    ref.place(step_x=[0.6, 0.5], step_height=[0.10, 0.15])
    sim.scen[1] = (0.5, 0.15)
    sim.fric[1, 1:] = (1.8, 1.5)
    sim.advance(1)
    ref.advance(1)
    for name in ("segs", "nseg", "corners", "cells", "ncell", "x0", "zrange"):
        np.testing.assert_array_equal(getattr(sim.tb, name), getattr(ref.tb, name), err_msg=name)
    np.testing.assert_array_equal(sim.state, ref.state)
