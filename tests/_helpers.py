"""Test helpers shared by the step env's and the terrain envs' tests (the same checks on either env kind).

The terrain envs reuse the step env's task code (``RandomizedTaskMixin``, ``BatchedVectorEnv``), so several of their
tests are the step env's tests on another env; the logic lives here once, each test module keeps its own test
functions (and with them its own names, parameters and failure messages). Imported as a top-level module (pytest
puts ``tests/`` on ``sys.path``, as does ``python tests/<script>.py``).
"""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

ZERO = np.zeros(1, np.float32)


def rand_info(info: dict) -> dict:
    """The ``rand_<name>`` (domain randomization draw) entries of ``info``."""
    return {k: v for k, v in info.items() if k.startswith("rand_")}


# -------------------------------------------------------------------------------------- reference trajectories
def record_single_run(env: Any, actions: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """Observations (resets included), rewards, episode ends and CG states of a single env reset with ``seed``
    and driven by ``actions``, resetting (without a seed) whenever an episode ends."""
    obs, _ = env.reset(seed=seed)
    sim = env.unwrapped.sim
    o, r, d, s = [obs], [], [], [sim.state[0].copy()]
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        o.append(obs)
        r.append(reward)
        d.append(terminated or truncated)
        s.append(sim.state[0].copy())
        if terminated or truncated:
            obs, _ = env.reset()
            o.append(obs)
    return {"obs": np.array(o), "reward": np.array(r), "done": np.array(d), "state": np.array(s)}


def record_vector_run(envs: Any, actions: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """Observations, rewards, episode ends and CG states of a vector env reset with ``seed`` and driven by
    ``actions`` ((steps, num_envs, 1)) through its autoresets."""
    obs, _ = envs.reset(seed=seed)
    sim = envs.unwrapped.sim
    o, r, d, s = [obs], [], [], [sim.state.copy()]
    for a in actions:
        obs, reward, terminated, truncated, _ = envs.step(a)
        o.append(obs)
        r.append(reward)
        d.append(terminated | truncated)
        s.append(sim.state.copy())
    return {"obs": np.array(o), "reward": np.array(r), "done": np.array(d), "state": np.array(s)}


def assert_matches_reference(reference: Path, got: dict[str, np.ndarray]) -> None:
    """``got`` (a reference module's ``record()``) is bit for bit the recorded ``reference`` npz."""
    expected = np.load(reference)
    assert sorted(got) == sorted(expected.files)
    for key in expected.files:
        assert got[key].dtype == expected[key].dtype and got[key].shape == expected[key].shape, key
        assert got[key].tobytes() == expected[key].tobytes(), (key, np.max(np.abs(got[key] - expected[key])))


# -------------------------------------------------------------------------------------------------- state copies
def run_bytes(env: Any, actions: np.ndarray, reset_on_end: bool = True) -> bytes:
    """Bytes of everything a run shows: observations, rewards, flags, infos, the physics state and the contact
    state (point and edge contacts, tangential displacements); resets (without a seed) on an episode end."""
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        sim = env.unwrapped.sim
        out += [
            obs.tobytes(),
            np.float64(reward).tobytes(),
            bytes([terminated, truncated]),
            repr(info).encode(),
            sim.state.tobytes(),
            sim.contact.tobytes(),
            sim.edge_corner.tobytes(),
            sim.xi.tobytes(),
        ]
        if (terminated or truncated) and reset_on_end:
            obs, info = env.reset()  # the reset draws from the (copied) generator
            out += [obs.tobytes(), repr(info).encode()]
    return b"".join(out)


def assert_vector_copies_continue_bitwise(envs: Any, warmup: int = 20, steps: int = 100) -> None:
    """A deepcopy and a pickle copy of ``envs`` (reset by the caller) taken after ``warmup`` steps continue
    exactly as ``envs`` does, autoresets included."""
    acts = np.random.default_rng(1).uniform(-0.2, 1.0, (steps, envs.num_envs, 1)).astype(np.float32)
    for a in acts[:warmup]:
        envs.step(a)
    for copier in (copy.deepcopy, lambda e: pickle.loads(pickle.dumps(e))):
        clone = copier(envs)
        for a in acts:
            x, y = clone.step(a), envs.step(a)
            assert all(np.asarray(p).tobytes() == np.asarray(q).tobytes() for p, q in zip(x[:4], y[:4], strict=True))


# ------------------------------------------------------------------------- randomization reaches the physics
#: ``settle(opts, steps=5, randomization=None)``: an env reset with the draw options ``opts`` (nominal mass unless
#: given) on flat ground, after ``steps`` steps at rest (each test module supplies its env kind's).
Settle = Callable[..., Any]


def check_heavier_draw_gives_a_larger_static_normal_force_sum(settle: Settle) -> None:
    forces = {}
    for scale in (0.8, 1.0, 1.2):
        env = settle({"mass_scale": scale})
        forces[scale] = env.sim.normal_forces[0].sum()
        assert forces[scale] == pytest.approx(scale * 25.0 * 9.81, rel=1e-3)  # at rest: the weight
    assert forces[0.8] < forces[1.0] < forces[1.2]


def check_stiffer_contact_sinks_less_and_more_damping_settles_slower(settle: Settle) -> None:
    z = {k: settle({"contact_k_scale": k}).sim.state[0, 1] for k in (0.5, 1.0, 2.0)}
    assert z[0.5] < z[1.0] < z[2.0]  # CG height at rest: sinkage (m g / k)^(1/n) per point
    sunk = {}
    for b in (0.5, 1.0, 2.0):
        env = settle({"contact_b_scale": b}, steps=0)
        env.sim.state[0, 1] += 0.01  # lifted 1 cm: the belt sinks back at a rate the damper sets
        for _ in range(25):
            env.step(ZERO)
        sunk[b] = env.sim.state[0, 1]
    assert sunk[0.5] < sunk[1.0] < sunk[2.0]
    env = settle({"contact_k_scale": 2.0, "contact_b_scale": 0.5}, steps=0)
    assert env.sim.crawler_values("k")[0] == 2.0 * 11_000.0 and env.sim.crawler_values("b")[0] == 0.5 * 15_000.0


def check_larger_inertia_pitches_slower(settle: Settle, nominal_inertia: float) -> None:
    peak = {}
    for scale in (0.5, 1.0, 2.0):
        env = settle({"inertia_scale": scale}, steps=0)
        rates = []
        for _ in range(15):  # full speed from rest: the belt's traction pitches the body
            env.step(np.ones(1, np.float32))
            rates.append(abs(env.sim.state[0, 5]))
        peak[scale] = max(rates)
        assert env.sim.crawler_values("inertia")[0] == pytest.approx(scale * nominal_inertia)
    assert peak[0.5] > peak[1.0] > peak[2.0]


def check_motor_draws_set_the_belt_ramp_and_top_speed(settle: Settle, top_speed_opts: dict | None = None) -> None:
    """``top_speed_opts``: extra reset options for the 40-step full-speed drive (room to drive on flat ground)."""
    for scale in (0.7, 1.0, 1.3):
        env = settle({"max_accel_scale": scale}, steps=0)
        _, *_, info = env.step(np.ones(1, np.float32))
        assert info["belt_speed"] == pytest.approx(1.5 * scale * 0.02, rel=1e-9)  # one 20 ms step of ramp
    for scale in (0.8, 1.2):
        env = settle({"max_speed_scale": scale, **(top_speed_opts or {})}, steps=0)
        for _ in range(40):
            obs, *_, info = env.step(np.ones(1, np.float32))
        assert info["belt_speed"] == pytest.approx(0.6 * scale, rel=1e-9)  # full command = its own top speed
        assert obs[4] == 1.0 and obs[5] == np.float32(min(scale, 1.0))  # sent command; speed / nominal 0.6


def check_a_latency_of_k_steps_applies_the_action_k_steps_late(settle: Settle, k: int) -> None:
    env = settle({"latency_steps": k}, steps=0)
    actions = np.random.default_rng(k).uniform(0.2, 1.0, (12, 1)).astype(np.float32)
    applied, observed = [], []
    for a in actions:
        obs, *_ = env.step(a)
        applied.append(env.sim.belt[0, 2])
        observed.append(obs[4])
    expected = [0.0] * k + [float(a[0]) * 0.6 for a in actions[: len(actions) - k]]
    assert applied == pytest.approx(expected, abs=1e-12)  # until the first action arrives: command 0, at rest
    assert observed == [np.float32(a[0]) for a in actions]  # the observation shows the command sent
    if k:
        env = settle({"latency_steps": k}, steps=0)
        for _ in range(k):
            _, *_, info = env.step(np.ones(1, np.float32))
        assert info["belt_speed"] == 0.0  # the crawler waits at rest for the first k steps


def check_draws_reproducible_and_in_range(
    env_id: str, ranges: Any, draw_order: tuple[str, ...], n_seeds: int
) -> tuple[Any, list[dict], list[dict]]:
    """Two envs ``env_id`` draw the same per seed, different seeds draw differently, every ``draw_order`` name is
    reported, and the draws of resets with seeds ``0 .. n_seeds - 1`` lie in ``ranges`` (the "everything together"
    ranges: no speed draw, latency 0-3 steps). Returns (the first env, the draws of seeds 0-5, the draws of the
    range check)."""
    a, b = gym.make(env_id), gym.make(env_id)
    infos = [rand_info(a.reset(seed=s)[1]) for s in range(6)]
    assert infos == [rand_info(b.reset(seed=s)[1]) for s in range(6)]
    assert len({tuple(i.values()) for i in infos}) == 6
    assert sorted(infos[0]) == sorted(f"rand_{n}" for n in draw_order)
    drawn = [rand_info(a.reset(seed=s)[1]) for s in range(n_seeds)]
    for info in drawn:
        for name in (
            "mass_scale",
            "inertia_scale",
            "contact_k_scale",
            "contact_b_scale",
            "max_accel_scale",
            "cg_forward_offset",
            "cg_up_offset",
        ):
            lo, hi = getattr(ranges, name)
            assert lo <= info[f"rand_{name}"] <= hi
        assert info["rand_max_speed_scale"] == 1.0 and isinstance(info["rand_latency_steps"], int)
        assert 0 <= info["rand_latency_steps"] <= 3
    return a, infos, drawn


def check_reset_options_fix_each_draw(env: Any, fixed: dict[str, float]) -> tuple[dict, dict]:
    """Reset options ``fixed`` (with ``mass_scale`` 1.1 and ``cg_forward_offset`` 4 mm) fix those draws of a reset
    with seed 9 and leave the others as drawn without options; returns (info with, info without) the options."""
    from crawler_gym.physics import DEFAULT_PARAMS

    _, free = env.reset(seed=9)
    _, info = env.reset(seed=9, options=fixed)
    for name, value in fixed.items():
        assert info[f"rand_{name}"] == value
    for name in ("inertia_scale", "contact_k_scale", "max_accel_scale"):  # the others drawn as without options
        assert info[f"rand_{name}"] == free[f"rand_{name}"]
    sim = env.unwrapped.sim
    assert sim.crawler_values("mass")[0] == pytest.approx(27.5)
    assert sim.crawler_values("cg_forward")[0] == pytest.approx(DEFAULT_PARAMS.geometry.cg_forward + 0.004)
    return info, free


def noise_diffs_at_rest(clean: Any, noisy: Any, steps: int = 1200) -> np.ndarray:
    """(steps, obs) noisy minus clean observations of two envs at rest (no clip bound is near), asserting that the
    noise never reaches the physics."""
    diffs = []
    for _ in range(steps):
        oc, *_ = clean.step(ZERO)
        on, *_ = noisy.step(ZERO)
        diffs.append(on.astype(float) - oc.astype(float))
    assert np.array_equal(clean.sim.state, noisy.sim.state)  # noise never reaches the physics
    return np.array(diffs)


def assert_obs_offset_by(noisy: Any, clean: Any, bias: np.ndarray, steps: int = 30) -> None:
    """Driven alike (belt command 0.3) for ``steps`` steps, ``noisy``'s observations are ``clean``'s plus the
    constant ``bias`` (to float32 rounding)."""
    for _ in range(steps):
        on, *_ = noisy.step(np.full(1, 0.3, np.float32))
        oc, *_ = clean.step(np.full(1, 0.3, np.float32))
        np.testing.assert_allclose(on.astype(float) - oc.astype(float), bias, atol=2e-7)  # float32 rounding


def record_vector_episodes(envs: Any, actions: np.ndarray, seed: int) -> tuple[list, list, list, list]:
    """Per step of a vector env reset with ``seed`` and driven by ``actions`` through its autoresets: the
    observations (an ended sub-env's ``final_obs``: the last observation of its episode), rewards, episode ends
    and infos (the reset's first), to compare against single envs step by step."""
    obs, info = envs.reset(seed=seed)
    n = envs.num_envs
    v_obs, v_rew, v_done, v_info = [obs], [], [], [info]
    for a in actions:
        o, r, te, tr, infos = envs.step(a)
        v_obs.append(np.array([infos["final_obs"][i] if (te | tr)[i] else o[i] for i in range(n)]))
        v_rew.append(r)
        v_done.append(te | tr)
        v_info.append(infos)
    return v_obs, v_rew, v_done, v_info


def assert_nominal_crawler_again(env: Any, ref: Any) -> None:
    """``env``'s crawler (after a randomized episode, reset to the nominal draw) is ``ref``'s nominal one: every
    ``set_crawler`` value, the body offset and the rest pitch."""
    for name in ("mass", "inertia", "cg_forward", "cg_up", "k", "b", "max_speed", "max_accel"):
        assert env.sim.crawler_values(name)[0] == ref.sim.crawler_values(name)[0], name
    assert np.array_equal(env.sim.body_offset, ref.sim.body_offset) and env.sim.state[0, 2] == ref.sim.state[0, 2]
