"""The paper's results as regression tests (Sec. 4: 160 mm climbed, 165 mm not, at constant speed)."""

import numpy as np
import pytest

from crawler_gym import climb_threshold, simulate
from crawler_gym.physics import DEFAULT_PARAMS, climbs
from crawler_gym.physics.parameters import PAPER_CLIMBED_HEIGHT, PAPER_FAILED_HEIGHT


def test_constant_speed_climbs_160_and_fails_165():
    up = simulate(PAPER_CLIMBED_HEIGHT)
    down = simulate(PAPER_FAILED_HEIGHT)
    assert up.climbed and not down.climbed
    # Fig. 13: the front sprocket moves onto the step side and the rear lifts; Fig. 14: neither.
    assert up.front_sprocket[-1, 0] > up.step_x and up.rear_sprocket[-1, 1] > PAPER_CLIMBED_HEIGHT
    assert down.rear_sprocket[:, 1].max() < PAPER_FAILED_HEIGHT
    assert up.t[1] - up.t[0] == pytest.approx(0.01)
    assert up.cog.shape == up.front_sprocket.shape == up.rear_sprocket.shape == (len(up.t), 2)


@pytest.mark.parametrize("dt", [0.001, pytest.param(0.0005, marks=pytest.mark.slow)])  # the paper's 1 ms is fast
def test_bisected_threshold_between_160_and_165(dt):
    thr = climb_threshold(lo=0.12, hi=0.22, dt=dt)
    assert 0.160 <= thr < 0.165


@pytest.mark.slow  # two fine bisections
def test_threshold_converges_in_dt():
    a = climb_threshold(lo=0.15, hi=0.175, dt=0.001, tol=0.0002)
    b = climb_threshold(lo=0.15, hi=0.175, dt=0.0005, tol=0.0002)
    assert abs(a - b) < 0.001


def test_start_gap_does_not_move_the_threshold_out_of_the_paper_bracket():
    for gap in (0.1, 0.3):
        ok = climbs(np.array([0.160, 0.165]), start_gap=gap)
        assert ok.tolist() == [True, False]


def test_baseline_speed_is_documented_default():
    assert simulate(0.1, duration=0.5).speed == DEFAULT_PARAMS.baseline_speed


def test_a_0m_step_and_lo_0_are_refused_with_their_meaning():
    with pytest.raises(ValueError, match=r"step_height must be in \(0, 1\].*a 0 m step is flat ground"):
        simulate(0.0)
    with pytest.raises(ValueError, match=r"step_heights must be in \(0, 1\].*nothing to climb"):
        climbs(np.array([0.0, 0.1]))
    with pytest.raises(ValueError, match=r"lo must be in \(0, 1\]"):
        climb_threshold(lo=0.0)


def test_an_unbracketed_threshold_says_so_instead_of_returning_an_end():
    with pytest.raises(ValueError, match=r"not bracketed: lo = 0\.17 m is not climbed"):
        climb_threshold(lo=0.17, hi=0.2)
    with pytest.raises(ValueError, match=r"not bracketed: hi = 0\.15 m is climbed"):
        climb_threshold(lo=0.12, hi=0.15)
