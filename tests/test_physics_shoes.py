"""The belt's reference points are its track shoes (the paper's crawler track elements, Sec. 2, Fig. 1): their
count is a physical property of the crawler, validated as a shoe pitch, and the calibration is stated for it."""

import re
from pathlib import Path

import pytest

from crawler_gym.physics import DEFAULT_PARAMS, BatchSimulator, CrawlerGeometry, CrawlerParams, build_orbit
from crawler_gym.physics.simulator import EDGE_SLOTS

DOCS = Path(__file__).resolve().parents[1] / "docs" / "physics.md"


def test_default_belt_has_48_shoes_of_31_mm_pitch():
    g = DEFAULT_PARAMS.geometry
    assert g.n_shoes == 48
    assert g.belt_length == pytest.approx(build_orbit(g).length, abs=1e-6)
    assert g.shoe_pitch == pytest.approx(0.03135, abs=1e-5)
    assert BatchSimulator(1).n_shoes == 48 and BatchSimulator(1).xi.shape == (1, 48 + EDGE_SLOTS)  # + edge slots


@pytest.mark.parametrize("kw", [{}, {"idler_radius": 0.0}, {"front_raise": -0.05, "rear_radius": 0.06}])
def test_belt_length_matches_the_orbit(kw):
    g = CrawlerGeometry(**kw)
    assert g.belt_length == pytest.approx(build_orbit(g).length, abs=1e-6)


def test_shoe_pitch_range_is_enforced_with_the_allowed_counts():
    g = DEFAULT_PARAMS.geometry
    lo, hi = g.shoe_pitch_range
    assert (lo, hi) == (0.010, 2 * g.front_radius)  # the 30 mm front sprocket is the smallest wheel
    CrawlerGeometry(n_shoes=26)
    CrawlerGeometry(n_shoes=150)
    for n in (25, 151):
        with pytest.raises(ValueError, match=r"CrawlerGeometry\.n_shoes must give a track shoe pitch"):
            CrawlerGeometry(n_shoes=n)


def test_more_shoes_are_a_stiffer_belt_not_a_finer_one():
    """The law acts per shoe: doubling the shoes halves the load per shoe and the crawler sinks less."""
    rest = {}
    for n in (48, 96):
        sim = BatchSimulator(1, CrawlerParams(geometry=CrawlerGeometry(n_shoes=n)))
        sim.place(step_x=5.0, step_height=0.0)
        rest[n] = sim.state[0, 1]
    rigid = DEFAULT_PARAMS.geometry.rear_radius  # CG height of the rigid belt (CG on the rear axle line)
    assert rigid - rest[96] < 0.7 * (rigid - rest[48])


def test_docs_state_the_shoe_count_the_calibration_holds_for():
    text = DOCS.read_text()
    m = re.search(r"calibration\s.{0,80}?holds for (\d+) track shoes", text, re.S)
    assert m and int(m.group(1)) == DEFAULT_PARAMS.geometry.n_shoes
