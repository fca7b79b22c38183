"""Belt orbit and the static step limit."""

import math
from dataclasses import replace

import numpy as np
import pytest

from crawler_gym import geometric_step_limit
from crawler_gym.physics import DEFAULT_PARAMS, CrawlerGeometry, CrawlerParams, build_orbit
from crawler_gym.physics.geometry import (
    geometric_limit_pitch,
    numeric_step_limit,
    paper_step_limit,
    static_limit_curve,
)


def test_orbit_is_closed_convex_clockwise_and_fits_the_box():
    o = build_orbit()
    pts = o.table[:-1, :2]
    seg = np.hypot(*np.diff(o.table[:, :2], axis=0).T)
    assert np.allclose(seg, o.length / (len(o.table) - 1), rtol=1e-3)  # uniform arc length
    assert np.allclose(np.hypot(*o.table[:, 2:].T), 1.0, atol=1e-6)  # unit tangents
    # Clockwise: the lower run (first rows) travels backwards.
    assert o.table[0, 2] < -0.99 and abs(o.table[0, 3]) < 1e-2
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    assert area < 0
    g = DEFAULT_PARAMS.geometry
    assert pts[:, 0].max() - pts[:, 0].min() == pytest.approx(g.length, abs=1e-4)  # Table 1: 660 mm
    assert pts[:, 1].max() - pts[:, 1].min() == pytest.approx(g.height, abs=1e-4)  # Table 1: 195 mm


def test_two_sprocket_orbit_length_is_analytic():
    g = CrawlerGeometry(front_radius=0.0975, front_raise=0.0, idler_radius=0.0, cg_forward=0.2)
    o = build_orbit(g)
    assert o.length == pytest.approx(2 * 0.465 + 2 * math.pi * 0.0975, rel=1e-9)


@pytest.mark.parametrize(
    "kw, message",
    [
        # the rear sprocket under a large idler just ahead of it: inside the hull of the idler and the front sprocket
        (
            dict(
                rear_radius=0.0947, front_radius=0.1333, front_raise=-0.1792, idler_radius=0.2259, idler_forward=0.011
            ),
            "rear sprocket must be on the belt",
        ),
        (dict(idler_radius=0.12, idler_forward=0.05), "must not lie inside one another"),  # the rear inside the idler
    ],
)
def test_a_belt_that_cannot_wrap_the_wheels_is_a_value_error(kw: dict, message: str):
    """Geometries that pass the field ranges but give no belt starting on the rear sprocket: a ValueError naming the
    wheel fields, not an exception from inside the hull construction."""
    g = CrawlerGeometry(**kw)
    with pytest.raises(ValueError, match=message):
        build_orbit(g)


def test_static_limit_matches_numeric_placement_of_the_orbit():
    for cg in (0.2, 0.236, 0.2835):
        p = CrawlerParams(geometry=replace(DEFAULT_PARAMS.geometry, cg_forward=cg))
        assert geometric_step_limit(p) == pytest.approx(numeric_step_limit(p)[0], abs=2e-4)


def test_paper_geometry_gives_163_mm_at_50_degrees():
    """The paper's analysis: ~163 mm at a tilt of ~50 deg (Sec. 3). With the CG on the axle line 283.5 mm ahead of
    the rear axle, our derivation gives exactly that; the default (calibrated) crawler's rigid limit is lower."""
    p = CrawlerParams(geometry=replace(DEFAULT_PARAMS.geometry, cg_forward=0.2835))
    assert geometric_step_limit(p) == pytest.approx(0.163, abs=0.001)
    assert math.degrees(geometric_limit_pitch(p)) == pytest.approx(50.0, abs=1.0)
    assert geometric_step_limit() == pytest.approx(0.1272, abs=0.001)


def test_limit_curve_closed_form():
    # h(theta) = r (1 - cos) + a_x sin - a_z sin tan with a_x = cg_forward, a_z = r for the default layout.
    th = np.radians([10.0, 30.0, 50.0])
    r, ax = 0.0975, DEFAULT_PARAMS.geometry.cg_forward
    expected = r * (1 - np.cos(th)) + ax * np.sin(th) - r * np.sin(th) * np.tan(th)
    assert np.allclose(static_limit_curve(th), expected, atol=1e-12)


def test_paper_equations_13_to_17_as_printed():
    th, a, t, r = math.radians(50.0), 0.1, 0.2, 0.05
    x = a / math.sin(th)
    length = t + x
    assert paper_step_limit(th, a, t, r) == pytest.approx(length * math.sin(th) + r - a / math.cos(th))
