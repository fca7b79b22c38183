"""Physically impossible states are divergence: flagged in ``status`` (2), raised by ``simulate`` and ``advance``,
and the envs end the episode with ``info["diverged"]``; combinations beyond the integrator's measured range warn."""

import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from crawler_gym.physics import (
    DEFAULT_PARAMS,
    BatchSimulator,
    DivergenceError,
    ImplausibleStateError,
    NonFiniteStateError,
    StabilityWarning,
    climbs,
    kernel,
    simulate,
)
from crawler_gym.physics.errors import STATUS_IMPLAUSIBLE, STATUS_NON_FINITE
from crawler_gym.physics.parameters import STABILITY_LIMIT

P = DEFAULT_PARAMS


def _stiff(k: float, dt: float):
    return replace(P, dt=dt, contact=replace(P.contact, k=k))


def _into_step(params, gaps=(0.1, 0.2, 0.3), seconds=30.0) -> BatchSimulator:
    """0.6 m/s into a 0.16 m step from several start gaps, no stop on tipping (the audit's case)."""
    sim = BatchSimulator(len(gaps), params)
    front = float(sim.orbit.table[:, 0].max())
    sim.place(step_x=front + np.array(gaps), step_height=0.16)
    sim.set_command(0.6)
    sim.advance(int(round(seconds / params.dt)), check=False)
    return sim


@pytest.mark.parametrize("k", [1e8, 1e9])
def test_stiff_contacts_at_10ms_warn_and_are_flagged(k):
    p = _stiff(k, 0.01)
    assert p.stability_number > STABILITY_LIMIT
    with pytest.warns(StabilityWarning, match=r"stability number dt \* sqrt\(n g / d_1\) = .* > STABILITY_LIMIT"):
        sim = _into_step(p)
    assert np.all(sim.status == STATUS_IMPLAUSIBLE)
    assert np.all(np.isfinite(sim.state))  # frozen at the last healthy state, never propagated
    with pytest.raises(ImplausibleStateError, match=r"physically impossible .* batch entries \[0, 1, 2\]"):
        sim.advance(1)
    # The stiffness is not the problem, the step is: the same runs at a step within the bound stay healthy.
    dt_ok = 0.001 if k == 1e8 else 0.0005
    assert _stiff(k, dt_ok).stability_number <= STABILITY_LIMIT
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        ok = _into_step(_stiff(k, dt_ok), seconds=6.0)
    assert np.all(ok.status == 0)


def test_simulate_and_climbs_raise_on_an_implausible_state():
    p = _stiff(1e9, 0.01)
    with pytest.warns(StabilityWarning), pytest.raises(ImplausibleStateError):
        simulate(0.16, speed=0.6, dt=0.01, params=p, start_gap=0.3)
    with pytest.warns(StabilityWarning), pytest.raises(ImplausibleStateError, match=r"step heights"):
        climbs(np.array([0.16]), speed=0.6, params=p, dt=0.01, start_gap=0.3)


def test_impossible_speed_is_flagged_and_distinct_from_non_finite():
    sim = BatchSimulator(3)
    sim.place(step_x=1.0, step_height=0.1)
    sim.state[1, 3] = 50.0  # 50 m/s: no 0.6 m/s drive and no fall from 0.1 m produces it
    sim.state[2, 5] = np.inf
    with pytest.raises(NonFiniteStateError, match=r"non-finite in batch entries \[2\]; physically impossible .*\[1\]"):
        sim.advance(5)
    assert sim.status.tolist() == [0, STATUS_IMPLAUSIBLE, STATUS_NON_FINITE]
    assert issubclass(ImplausibleStateError, DivergenceError) and issubclass(NonFiniteStateError, DivergenceError)


def test_energy_cap_allows_real_falls_and_the_drive():
    """A 1 m drop (placed there) and full-speed driving into a 0.2 m step are not flagged."""
    sim = BatchSimulator(2)
    sim.place(step_x=0.7, step_height=np.array([0.0, 0.2]), z0=np.array([1.0, 0.0834]), pitch0=0.0)
    sim.set_command(0.6)
    sim.advance(8000)
    assert sim.status.tolist() == [0, 0]
    m, cap = P.geometry.mass, kernel.energy_cap(P.geometry.mass, 0.6, P.gravity, 0.0, 1.0, sim.cst[0, kernel.C_RMAX])
    assert 0.5 * m * 2 * P.gravity * 0.9 < cap  # the 1 m fall's kinetic energy at touch-down is within the cap


def test_default_crawler_is_far_inside_the_stability_bound():
    assert P.stability_number < 0.05 * STABILITY_LIMIT
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        BatchSimulator(1)
        sim = BatchSimulator(2)
        sim.set_crawler(mass=15.0, k=30000.0)
    with pytest.warns(StabilityWarning, match=r"k = 1e\+09"):
        sim.set_crawler(idx=[1], k=1e9)  # at the paper's 1 ms: 0.61 > 0.5


def test_env_ends_the_episode_on_an_implausible_state():
    env = gym.make("crawler_gym:CrawlerStep-v0")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    sim.state[0, 3] = 50.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the env's own warning text is the env's business
        obs, reward, terminated, truncated, info = env.step(np.array([0.5], np.float32))
    assert sim.status[0] == STATUS_IMPLAUSIBLE
    assert terminated and info["diverged"] and not info["is_success"]
    assert np.all(np.isfinite(obs))


@pytest.mark.parametrize("column", [0, 1, 2])
def test_non_finite_belt_state_written_from_outside_is_flagged_not_read(column):
    """A belt phase, speed or command written as NaN / inf (``set_state`` does not check values) is flagged
    NON_FINITE with the state frozen, instead of indexing the orbit table with it; the other crawlers go on."""
    sim = BatchSimulator(8)
    sim.place(step_x=5.0, step_height=0.0)
    sim.set_command(0.3)
    before = sim.state.copy()
    sim.belt[3, column] = np.nan
    sim.belt[5, column] = np.inf
    sim.advance(20, check=False)
    assert sim.status.tolist() == [0, 0, 0, STATUS_NON_FINITE, 0, STATUS_NON_FINITE, 0, 0]
    assert sim.state[3].tobytes() == before[3].tobytes() and sim.state[5].tobytes() == before[5].tobytes()
    assert np.isfinite(sim.state[[0, 1, 2, 4, 6, 7]]).all()


def test_belt_phase_out_of_range_is_wrapped_into_the_orbit():
    """A phase written outside [0, 2 L) (L the orbit length; ``set_state`` does not check values) runs as that phase
    wrapped into [0, L] (``kernel.check_belts`` before the call), never reading past the orbit table."""
    n = 8
    sims = [BatchSimulator(n), BatchSimulator(n)]
    for sim in sims:
        sim.place(step_x=5.0, step_height=0.0)
        sim.set_command(0.4)
        sim.advance(200)
    length = sims[0].orbit.length
    raw = sims[0].belt[:, 0] + np.array([-7.0, -1.0, -0.01, 2.0, 3.5, 50.0, -1e3, 1e3]) * length
    sims[0].belt[:, 0] = raw
    sims[1].belt[:, 0] = raw - length * np.floor(raw / length)  # wrapped before
    assert sims[0].contact_depths().tobytes() == sims[1].contact_depths().tobytes()
    for sim in sims:
        sim.advance(20)
    assert sims[0].state.tobytes() == sims[1].state.tobytes()
    assert ((sims[0].belt[:, 0] >= 0.0) & (sims[0].belt[:, 0] <= length)).all()
