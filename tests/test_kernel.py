"""Integrator, batching and failure detection of the compiled kernel."""

import numpy as np
import pytest

from crawler_gym.physics import BatchSimulator, NonFiniteStateError, simulate


def test_batch_entries_are_independent_and_equal_single_runs():
    heights = np.array([0.12, 0.15, 0.18])
    batch = BatchSimulator(len(heights) * 4)  # >= 8: the parallel kernel
    batch.place(step_x=0.6, step_height=np.tile(heights, 4))
    batch.set_command(0.3)
    batch.advance(3000)
    for i, h in enumerate(heights):
        one = BatchSimulator(1)  # the serial kernel
        one.place(step_x=0.6, step_height=h)
        one.set_command(0.3)
        one.advance(3000)
        np.testing.assert_array_equal(one.state[0], batch.state[i])
        np.testing.assert_array_equal(one.state[0], batch.state[i + 3])


def test_non_finite_state_is_detected_and_frozen():
    sim = BatchSimulator(2)
    sim.place(step_x=1.0, step_height=0.1)
    sim.state[1, 3] = np.nan
    with pytest.raises(NonFiniteStateError, match=r"batch entries \[1\]"):
        sim.advance(10)
    good = sim.state[0].copy()
    sim.advance(1, check=False)
    assert np.all(np.isfinite(sim.state[0])) and not np.array_equal(good, sim.state[0])


def test_time_step_convergence():
    """Trajectory error against dt = 0.125 ms falls as dt shrinks (first order)."""
    ref = simulate(0.15, speed=0.3, duration=4.0, dt=0.000125, stop_on_climb=False)
    errs = []
    for dt in (0.001, 0.0005, 0.00025):
        tr = simulate(0.15, speed=0.3, duration=4.0, dt=dt, stop_on_climb=False)
        n = min(len(tr.t), len(ref.t))
        errs.append(np.abs(tr.cog[:n] - ref.cog[:n]).max())
    assert errs[0] < 0.01  # 1 ms (the paper's step) is within 1 cm of the converged path over a climb
    assert errs[2] < errs[1] < errs[0]
