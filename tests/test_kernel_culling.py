"""Shoe culling is exact: the kernel that skips the shoes which cannot touch (above the window's highest vertex, or
over the plain level segment under the CG and above it, each by more than the belt's travel bound) gives the same
arrays, byte for byte, as the same kernel with culling switched off, on crawlers that drive into steps, climb, roll
off drops and reverse at the motor's limits. Likewise the terrain corners skipped by ``belt_distance_bound``
(clear of the belt by more than their radius): the reference kernel computes every corner's exact distance."""

from __future__ import annotations

import dataclasses
import importlib
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import crawler_gym.physics as physics
from crawler_gym.physics import BatchSimulator, belt, kernel
from crawler_gym.physics import geometry as G
from crawler_gym.physics import terrain as T
from crawler_gym.physics.parameters import CrawlerGeometry

#: The line of ``substep.py`` that sets the culling bound, and what switches culling off (every shoe then takes the
#: full path).
REACH = "reach = _belt_travel_bound(u, umax, dumax, dt) + CULL_MARGIN if 0.0 <= phase < length else math.inf"
NO_CULLING = "reach = math.inf"
#: The test that skips a corner clear of the belt, and what switches it off.
CORNER_SKIP = "if belt_distance_bound(qx, qz, feats, bxmin, bxmax, bzmin, bzmax) > rho + CORNER_CLEAR_MARGIN:"
NO_CORNER_SKIP = "if False:"


@pytest.fixture(scope="module")
def unculled(tmp_path_factory):
    """The kernel module with culling and the corner skip off in its substep, imported from a copy of the physics
    package."""
    root = tmp_path_factory.mktemp("unculled")
    dest = root / "unculled_physics"
    shutil.copytree(Path(physics.__file__).parent, dest, ignore=shutil.ignore_patterns("__pycache__"))
    src = (dest / "substep.py").read_text()
    assert src.count(REACH) == 1, "the culling bound's line changed: update REACH"
    assert src.count(CORNER_SKIP) == 1, "the corner skip's line changed: update CORNER_SKIP"
    (dest / "substep.py").write_text(src.replace(REACH, NO_CULLING).replace(CORNER_SKIP, NO_CORNER_SKIP))
    sys.path.insert(0, str(root))
    try:
        yield importlib.import_module("unculled_physics.kernel")
    finally:
        sys.path.remove(str(root))


def _batch() -> BatchSimulator:
    """Step-task crawlers (steps 0.05-0.20 m at gaps 0.02-0.35 m, some already at the face) and general terrains
    (stairs, a drop, a slope, a ditch, a course), 40 crawlers. (Both tests run the serial build: serial == parallel
    is tests/test_terrain_kernel.py's, and the copy compiles quicker.)"""
    n_step = 28
    sim = BatchSimulator(40)
    rng = np.random.default_rng(3)
    # Every third crawler with its CG moved (the belt then sits at a body offset: the culling positions and the
    # corner skip's belt frame must follow it).
    moved = np.arange(0, 40, 3)
    g = sim.params.geometry
    sim.set_crawler(
        moved,
        cg_forward=g.cg_forward + rng.uniform(-0.05, 0.05, len(moved)),
        cg_up=g.cg_up + rng.uniform(-0.02, 0.03, len(moved)),
    )
    front = float(sim.orbit.table[:, 0].max())
    sim.place(
        step_x=front + rng.uniform(0.02, 0.35, n_step),
        step_height=rng.uniform(0.05, 0.20, n_step),
        idx=np.arange(n_step),
    )
    ters = [
        T.stairs(0.45, 3, 0.12, 0.3),
        T.step_down(0.4, 0.12),
        T.slope(0.45, 0.3, 1.5),
        T.ditch(0.5, 0.15, 0.08),
        T.procedural_course(5, 0.9, length=3.0),
        T.step_up(0.42, 0.16),
        T.flat(),
    ]
    ids = np.arange(n_step, 40)
    sim.set_terrain([ters[i % len(ters)] for i in range(len(ids))], ids)
    sim.place(None, None, idx=ids, keep_terrain=True, x0=0.0)
    return sim


@pytest.mark.slow  # the unculled copy of the kernel compiles anew in every run (~1 min)
def test_culled_kernel_equals_the_unculled_one_bytewise(unculled):
    sim = _batch()
    umax = sim.params.motor.max_speed
    rng = np.random.default_rng(11)
    a = [x.copy() for x in sim.kernel_arrays()]
    b = [x.copy() for x in a]
    x_start = a[0][:, 0].copy()
    for call in range(150):
        # Mostly full speed ahead (into the faces), now and then reversing at the limit: the belt accelerates and
        # brakes at max_accel through the culling refreshes.
        cmd = np.where(rng.random(40) < 0.8, umax, rng.choice([-umax, 0.3 * umax], 40)) if call % 10 else -umax
        for arrs in (a, b):
            arrs[1][:, 2] = cmd  # belt command column
        kernel.advance_serial(20, *a)
        unculled.advance_serial(20, *b)
        for x, y in zip(a, b, strict=True):
            assert x.tobytes() == y.tobytes(), f"culled and unculled kernels differ after call {call}"
    assert not a[-1].any(), "a crawler diverged"  # status
    moved = a[0][:, 0] - x_start
    assert (moved > 0.3).sum() >= 20  # they drove: into and over the steps, not parked


@pytest.mark.slow  # the unculled copy of the kernel compiles anew in every run (~1 min)
def test_culling_holds_for_belts_accelerating_from_rest_at_every_phase(unculled):
    """Belts at rest, commanded to +-max_speed: the travel bound must cover the acceleration (max_accel) within each
    refresh, not just the speed at the refresh. The phases sweep one shoe spacing, so that some shoe of some crawler
    sits just above the culling threshold at every refresh (a bound of 20 |u| dt fails this)."""
    n = 512
    sim = BatchSimulator(n)
    front = float(sim.orbit.table[:, 0].max())
    half = n // 2
    sim.place(
        step_x=np.r_[np.full(half, 50.0), front + np.linspace(0.05, 0.3, half)],
        step_height=np.r_[np.zeros(half), np.full(half, 0.15)],
    )
    spacing = sim.orbit.length / sim.n_shoes
    a = [x.copy() for x in sim.kernel_arrays()]
    a[1][:, 0] = np.tile(np.linspace(0.0, spacing, 128, endpoint=False), n // 128)  # belt phase
    a[1][:, 1] = 0.0  # at rest
    umax = sim.params.motor.max_speed
    a[1][:, 2] = np.where(np.arange(n) % 2 == 0, umax, -umax)  # belt command
    b = [x.copy() for x in a]
    for call in range(12):
        kernel.advance_serial(20, *a)
        unculled.advance_serial(20, *b)
        for x, y in zip(a, b, strict=True):
            assert x.tobytes() == y.tobytes(), f"culled and unculled kernels differ after call {call}"
    assert not a[-1].any()


@pytest.mark.parametrize("geometry", [{}, {"idler_radius": 0.0}, {"idler_radius": 0.075}, {"front_raise": -0.0675}])
def test_corner_distance_bound_is_below_the_exact_distance(geometry):
    """Around the belt (points from inside it to 0.3 m beyond, all directions): wherever the bound is positive the
    point is outside and its exact distance (``belt_closest``) is at least the bound; and the bound is tight enough
    to matter (it skips most points more than 5 cm out). The nominal belt, one without the idler, one with a large
    idler, and one whose front sprocket bottom is level with the rear one's (the idler then on their common tangent)."""
    feats = np.ascontiguousarray(G.belt_features(dataclasses.replace(CrawlerGeometry(), **geometry)))
    box = belt.belt_box(feats)
    rng = np.random.default_rng(11)
    cx, cz = 0.5 * (box[0] + box[1]), 0.5 * (box[2] + box[3])
    half = 0.5 * max(box[1] - box[0], box[3] - box[2]) + 0.3
    checked = skipped_far = far = 0
    for qx, qz in zip(rng.uniform(cx - half, cx + half, 4000), rng.uniform(cz - half, cz + half, 4000), strict=True):
        bound = belt.belt_distance_bound(qx, qz, feats, *box)
        dist = belt.belt_closest(qx, qz, feats)[0]
        if bound > 0.0:
            assert dist >= bound - 1e-12, (qx, qz, bound, dist)
            checked += 1
        if dist > 0.05:
            far += 1
            skipped_far += bound > 0.01
    assert checked > 1000
    assert skipped_far > 0.8 * far
