"""Bad input gets a clear ValueError naming the field and its allowed range."""

import math

import numpy as np
import pytest

from crawler_gym.physics import (
    BatchSimulator,
    ContactLaw,
    CrawlerGeometry,
    CrawlerParams,
    Friction,
    MotorLimits,
    simulate,
)
from crawler_gym.physics.parameters import CONCRETE, TILE, check_range


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: CrawlerGeometry(mass=-1.0), r"CrawlerGeometry\.mass must be in \(0"),
        (lambda: CrawlerGeometry(mass=float("nan")), r"CrawlerGeometry\.mass must be finite"),
        (lambda: CrawlerGeometry(length=float("inf")), r"CrawlerGeometry\.length must be finite"),
        (lambda: CrawlerGeometry(rear_radius=0.0), r"CrawlerGeometry\.rear_radius must be in \(0"),
        (lambda: CrawlerGeometry(n_shoes=2), r"CrawlerGeometry\.n_shoes must be an int in \[4, 4096\]"),
        (lambda: CrawlerGeometry(n_shoes=10.5), r"CrawlerGeometry\.n_shoes"),
        (
            lambda: CrawlerGeometry(n_shoes=512),
            r"CrawlerGeometry\.n_shoes must give a track shoe pitch in \[10, 60\] mm on this 1\.505 m belt, "
            r"i.e. n_shoes in \[26, 150\]; got 512 \(2\.9 mm\)",
        ),
        (lambda: CrawlerGeometry(n_shoes=20), r"n_shoes in \[26, 150\]; got 20 \(75\.2 mm\)"),
        (lambda: CrawlerGeometry(cg_forward=5.0), r"CrawlerGeometry\.cg_forward must be in \[0"),
        (lambda: CrawlerGeometry(inertia=-2.0), r"CrawlerGeometry\.inertia"),
        (lambda: Friction(0.5, 0.6), r"Friction\.mu_d must be in \[0, mu_s=0\.5\]"),
        (lambda: Friction(-0.1, 0.0), r"Friction\.mu_s must be in \[0, 5\]"),
        (lambda: Friction(float("nan"), 0.1), r"Friction\.mu_s must be finite"),
        (lambda: ContactLaw(k=0.0), r"ContactLaw\.k must be in \(0"),
        (lambda: ContactLaw(b=-1.0), r"ContactLaw\.b must be in \[0"),
        (lambda: ContactLaw(n=0.5), r"ContactLaw\.n must be in \[1, 3\]"),
        (lambda: MotorLimits(max_speed=0.0), r"MotorLimits\.max_speed must be in \(0"),
        (lambda: MotorLimits(max_accel=float("inf")), r"MotorLimits\.max_accel must be finite"),
        (lambda: CrawlerParams(dt=0.0), r"CrawlerParams\.dt must be in \[1e-06, 0\.01\]"),
        (lambda: CrawlerParams(gravity=-9.81), r"CrawlerParams\.gravity must be in \[0, 100\]"),
        (lambda: CrawlerParams(baseline_speed=5.0), r"CrawlerParams\.baseline_speed must be in \(0, 0\.6\]"),
        (lambda: CrawlerParams(geometry="big"), r"CrawlerParams\.geometry must be a CrawlerGeometry"),
    ],
)
def test_invalid_parameters_raise(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_friction_coerce_names_the_parameter():
    assert Friction.coerce((1.44, 1.2)) == CONCRETE
    with pytest.raises(ValueError, match=r"step_friction: Friction\.mu_d"):
        Friction.coerce((0.5, 0.9), "step_friction")
    with pytest.raises(ValueError, match="ground_friction must be a \\(mu_s, mu_d\\) pair"):
        Friction.coerce("tile", "ground_friction")


def test_paper_values_have_one_home():
    p = CrawlerParams()
    c = p.contact
    assert (c.k, c.b, c.n, c.p_ground, c.p_wall) == (11000, 15000, 1.5, 0.5, 1.5)
    assert (p.geometry.length, p.geometry.width, p.geometry.height, p.geometry.mass) == (0.660, 0.265, 0.195, 25.0)
    assert (TILE.mu_s, TILE.mu_d, CONCRETE.mu_s, CONCRETE.mu_d) == (0.6, 0.5, 1.44, 1.2)
    assert p.dt == 0.001


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_speed_command_raises(bad):
    sim = BatchSimulator(2)
    with pytest.raises(ValueError, match="speed command must be finite"):
        sim.set_command(bad)
    with pytest.raises(ValueError, match="speed"):
        simulate(0.16, speed=bad, duration=0.1)


def test_speed_command_out_of_range_raises():
    sim = BatchSimulator(1)
    with pytest.raises(ValueError, match=r"speed command must be in \[-0\.6, 0\.6\] m/s"):
        sim.set_command(0.7)
    with pytest.raises(ValueError, match=r"speed must be in \(0, 0\.6\]"):
        simulate(0.16, speed=0.0)


def test_bad_step_and_shapes_raise():
    sim = BatchSimulator(3)
    with pytest.raises(ValueError, match=r"step_height must be in \[0, 1\]"):
        sim.place(1.0, -0.01)
    with pytest.raises(ValueError, match=r"step_height must be a scalar or have shape \(3,\)"):
        sim.place(1.0, np.zeros(2))
    with pytest.raises(ValueError, match="n_substeps must be an int >= 1"):
        sim.advance(0)
    with pytest.raises(ValueError, match="batch_size must be an int >= 1"):
        BatchSimulator(0)
    with pytest.raises(ValueError, match=r"step_height must be in \(0, 1\]"):  # simulate: 0 m is no step
        simulate(-0.1)


def test_check_range_message():
    with pytest.raises(ValueError, match=r"x must be in \(0, 1\), got 1\.0"):
        check_range("x", 1.0, 0.0, 1.0, low_open=True, high_open=True)
    assert check_range("x", 0.5, 0.0, 1.0) == 0.5
    assert math.isclose(check_range("x", np.float32(0.25), 0, 1), 0.25)
