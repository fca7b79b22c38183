"""``simulate`` records inside the compiled loop; it must equal the plain step-and-read loop bitwise."""

import math

import numpy as np
import pytest

from crawler_gym.physics import DEFAULT_PARAMS, simulate
from crawler_gym.physics.simulate import DEFAULT_START_GAP, TIPPED_PITCH, _start_run, default_duration


def _reference(h, speed=None, duration=None, record_dt=0.01, stop_on_climb=True):
    """The step-and-read loop: advance, read the public properties, test ``climbed()`` on the live state."""
    p = DEFAULT_PARAMS
    speed = speed or p.baseline_speed
    duration = duration or default_duration(speed, p, DEFAULT_START_GAP)
    every = int(round(record_dt / p.dt))
    sim = _start_run(np.array([h]), speed, p, DEFAULT_START_GAP, None, None)
    rows, climb_time = [], None

    def read():
        rows.append(
            [
                sim.time[0],
                *sim.state[0, :2],
                *sim.front_sprocket[0],
                *sim.rear_sprocket[0],
                sim.state[0, 2],
                sim.belt[0, 1],
            ]
        )

    read()
    for _ in range(int(math.ceil(duration / (every * p.dt)))):
        sim.advance(every)
        read()
        if climb_time is None and sim.climbed()[0]:
            climb_time = float(sim.time[0])
        if stop_on_climb and climb_time is not None and sim.time[0] >= climb_time + 1.0:
            break
        if abs(sim.state[0, 2]) > TIPPED_PITCH:
            break
    climbed = bool(sim.climbed()[0]) or (climb_time is not None and stop_on_climb)
    return np.array(rows), climb_time, climbed


@pytest.mark.parametrize(
    "kw",
    [
        dict(h=0.16),
        dict(h=0.165),
        dict(h=0.25, speed=0.6),
        dict(h=0.15, record_dt=0.05, stop_on_climb=False, duration=12.0),
    ],
)
def test_simulate_equals_the_step_and_read_loop_bitwise(kw):
    ref, climb_time, climbed = _reference(**kw)
    args = {k: v for k, v in kw.items() if k != "h"}
    tr = simulate(kw["h"], **args)
    got = np.column_stack([tr.t, tr.cog, tr.front_sprocket, tr.rear_sprocket, tr.pitch, tr.belt_speed])
    np.testing.assert_array_equal(got, ref)
    assert tr.climb_time == climb_time and tr.climbed == climbed


def test_climbed_of_selected_rows_equals_the_whole_batch():
    """``climbed(idx=...)`` (the vector env's candidate rows) is ``climbed()`` of those rows, in their order."""
    p = DEFAULT_PARAMS
    sim = _start_run(np.array([0.10, 0.25, 0.12]), p.baseline_speed, p, DEFAULT_START_GAP, None, None)
    sim.advance(int(round(default_duration(p.baseline_speed, p, DEFAULT_START_GAP) / p.dt)))
    whole = sim.climbed()
    assert whole.tolist() == [True, False, True]  # 0.25 m is beyond the constant-speed limit
    for ids in ([0], [1], [2, 0], [1, 2, 0]):
        np.testing.assert_array_equal(sim.climbed(idx=np.array(ids)), whole[ids])
