"""Per-crawler physics values (``BatchSimulator.set_crawler``): each reaches the physics, the nominal crawler is
unchanged, and the per-crawler rest pose of ``place`` agrees with the 10 s settle."""

from dataclasses import replace

import numpy as np
import pytest

from crawler_gym.physics import DEFAULT_PARAMS, BatchSimulator, settled_pose

P = DEFAULT_PARAMS
G = P.gravity


def _at_rest(sim: BatchSimulator, n: int = 1000) -> BatchSimulator:
    sim.place(step_x=50.0, step_height=0.0)
    sim.advance(n)
    return sim


def _params_with(**kw):
    """The dataclass crawler with the same values (inertia given explicitly so that mass does not change it)."""
    geo = {k: kw[k] for k in ("mass", "inertia", "cg_forward", "cg_up") if k in kw}
    con = {k: kw[k] for k in ("k", "b") if k in kw}
    mot = {k: kw[k] for k in ("max_speed", "max_accel") if k in kw}
    geo.setdefault("inertia", P.geometry.pitch_inertia)
    return replace(
        P, geometry=replace(P.geometry, **geo), contact=replace(P.contact, **con), motor=replace(P.motor, **mot)
    )


def test_heavier_crawler_rests_on_a_normal_force_sum_of_its_weight():
    for mass in (15.0, 35.0):
        sim = BatchSimulator(1)
        sim.set_crawler(mass=mass)
        _at_rest(sim)
        assert sim.normal_forces.sum() == pytest.approx(mass * G, rel=1e-3)
        assert np.abs(sim.state[0, 3:]).max() < 1e-4  # the rest pose of place() is an equilibrium


def test_softer_contact_sinks_deeper_and_the_rest_pose_is_still():
    z = {}
    for k in (6000.0, P.contact.k, 30000.0):
        sim = BatchSimulator(1)
        sim.set_crawler(k=k)
        sim.place(step_x=50.0, step_height=0.0)
        z0 = sim.state[0, :3].copy()
        sim.advance(1000)
        assert np.abs(sim.state[0, :3] - z0).max() < 1e-5
        z[k] = z0[1]
    assert z[6000.0] < z[P.contact.k] < z[30000.0]


def test_max_accel_limits_the_belt_ramp_and_max_speed_bounds_it():
    sim = BatchSimulator(2)
    sim.set_crawler(idx=[1], max_accel=0.5, max_speed=0.3)
    sim.place(step_x=50.0, step_height=0.0)
    with pytest.raises(ValueError, match=r"max_speed"):
        sim.set_command(0.5)
    sim.set_command(np.array([0.5, 0.3]))
    sim.advance(100)
    assert sim.belt[0, 1] == pytest.approx(P.motor.max_accel * 0.1, rel=1e-9)
    assert sim.belt[1, 1] == pytest.approx(0.5 * 0.1, rel=1e-9)
    sim.advance(1000)
    assert sim.belt[1, 1] == 0.3


def test_cg_forward_moves_the_resting_pitch():
    pitch = []
    for cg in (0.20, P.geometry.cg_forward, 0.26):
        sim = BatchSimulator(1)
        sim.set_crawler(cg_forward=cg)
        pitch.append(sim.rest_pose([0])[0, 1])
    assert pitch[0] > pitch[1] > pitch[2]  # a CG further forward presses the nose down


@pytest.mark.parametrize(
    "values",
    [dict(mass=30.0), dict(inertia=2.0), dict(k=20000.0), dict(b=5000.0), dict(max_speed=0.3), dict(max_accel=3.0)],
)
def test_each_value_equals_the_dataclass_crawler_bitwise(values):
    """Everything but the CG location enters as a constant: the override is exactly the dataclass crawler."""
    ref = BatchSimulator(1, _params_with(**values))
    sim = BatchSimulator(1)
    sim.set_crawler(**values)
    z0, th0 = settled_pose()
    for s in (ref, sim):
        s.place(step_x=0.5, step_height=0.15, z0=z0 + 0.01, pitch0=th0)
        s.belt[:, 2] = 0.4  # unchecked command: the kernel bounds the belt speed by max_speed
        s.advance(2500)
    np.testing.assert_array_equal(sim.state, ref.state)
    np.testing.assert_array_equal(sim.out, ref.out)
    assert not np.array_equal(sim.state, _run_nominal(z0 + 0.01, th0).state)  # the value mattered


def _run_nominal(z0, th0):
    s = BatchSimulator(1)
    s.place(step_x=0.5, step_height=0.15, z0=z0, pitch0=th0)
    s.belt[:, 2] = 0.4
    s.advance(2500)
    return s


@pytest.mark.parametrize("values", [dict(cg_forward=0.25), dict(cg_up=0.015), dict(cg_forward=0.22, cg_up=-0.01)])
def test_cg_offset_equals_the_moved_cg_geometry(values):
    """A CG moved by set_crawler is the belt shifted in the body frame: the same crawler as the dataclass one
    whose CG is there (equal to rounding of the shifted orbit table)."""
    ref = BatchSimulator(1, _params_with(**values))
    sim = BatchSimulator(1)
    sim.set_crawler(**values)
    off = np.array(
        [
            P.geometry.cg_forward - values.get("cg_forward", P.geometry.cg_forward),
            P.geometry.cg_up - values.get("cg_up", P.geometry.cg_up),
        ]
    )
    np.testing.assert_array_equal(sim.body_offset[0], off)
    pose = sim.rest_pose([0])[0]
    for s in (ref, sim):
        s.place(step_x=0.5, step_height=0.15, z0=pose[0], pitch0=pose[1])
        s.set_command(0.4)
    for _ in range(5):
        ref.advance(500)
        sim.advance(500)
        np.testing.assert_allclose(sim.state, ref.state, atol=1e-6)
        np.testing.assert_allclose(sim.rear_sprocket, ref.rear_sprocket, atol=1e-6)
        np.testing.assert_allclose(sim.points_world(), ref.points_world(), atol=1e-6)
        np.testing.assert_allclose(sim.outline_world(), ref.outline_world(), atol=1e-6)


@pytest.mark.parametrize(
    "values",
    [
        dict(mass=15.0),
        dict(mass=35.0),
        dict(k=8000.0),
        dict(k=30000.0),
        dict(cg_forward=0.20),
        dict(cg_forward=0.26),
        dict(cg_up=0.02),
        dict(mass=30.0, k=9000.0, cg_forward=0.25),
    ],
)
def test_fast_rest_pose_agrees_with_the_10s_settle(values):
    """The static solve of ``place`` against ``settled_pose`` (10 s dynamic settle) of the dataclass crawler:
    within 0.05 mm and 0.1 mrad (the settle's own residual: its relaxation time b / (n k) is 0.9-1.3 s here)."""
    sim = BatchSimulator(1)
    sim.set_crawler(**values)
    fast = sim.rest_pose([0])[0]
    slow = settled_pose(_params_with(**values))
    assert abs(fast[0] - slow[0]) < 5e-5
    assert abs(fast[1] - slow[1]) < 1e-4


def test_nominal_values_are_the_nominal_crawler_bitwise():
    g, c, m = P.geometry, P.contact, P.motor
    sim = BatchSimulator(3)
    body = {"mass": g.mass, "inertia": g.pitch_inertia, "cg_forward": g.cg_forward, "cg_up": g.cg_up}
    sim.set_crawler(**body, k=c.k, b=c.b, max_speed=m.max_speed, max_accel=m.max_accel)
    ref = BatchSimulator(3)
    for s in (sim, ref):
        s.place(step_x=0.6, step_height=np.array([0.12, 0.16, 0.17]))
        s.set_command(0.3)
        s.advance(3000)
    np.testing.assert_array_equal(sim.cst, ref.cst)
    np.testing.assert_array_equal(sim.state, ref.state)
    np.testing.assert_array_equal(sim.body_offset, 0.0)
    assert tuple(ref.rest_pose([0])[0]) == settled_pose()


def test_serial_equals_parallel_with_per_crawler_values():
    rng = np.random.default_rng(3)
    n = 10  # >= PARALLEL_MIN_BATCH: the parallel kernel
    vals = dict(
        mass=rng.uniform(20, 30, n),
        k=rng.uniform(8e3, 15e3, n),
        b=rng.uniform(1e4, 2e4, n),
        cg_forward=rng.uniform(0.22, 0.25, n),
        cg_up=rng.uniform(-0.01, 0.01, n),
        inertia=rng.uniform(0.8, 1.2, n),
        max_accel=rng.uniform(1.0, 2.0, n),
    )
    heights = rng.uniform(0.12, 0.18, n)
    batch = BatchSimulator(n)
    batch.set_crawler(**vals)
    batch.place(step_x=0.6, step_height=heights)
    batch.set_command(0.3)
    batch.advance(2000)
    for i in range(n):
        one = BatchSimulator(1)
        one.set_crawler(**{k: v[i] for k, v in vals.items()})
        one.place(step_x=0.6, step_height=heights[i])
        one.set_command(0.3)
        one.advance(2000)
        np.testing.assert_array_equal(one.state[0], batch.state[i])


def test_values_persist_read_back_and_are_validated():
    sim = BatchSimulator(4)
    sim.set_crawler(idx=[1, 3], mass=[20.0, 30.0], k=12000.0)
    np.testing.assert_array_equal(sim.crawler_values("mass"), [25.0, 20.0, 25.0, 30.0])
    np.testing.assert_array_equal(sim.crawler_values("k"), [11000.0, 12000.0, 11000.0, 12000.0])
    sim.place(step_x=1.0, step_height=0.1)  # placing keeps the values
    sim.set_crawler(idx=[1], cg_forward=0.25)
    assert sim.crawler_values("mass")[1] == 20.0 and sim.crawler_values("cg_forward")[1] == 0.25
    with pytest.raises(ValueError, match=r"mass must be in \(0, 100000\]"):
        sim.set_crawler(mass=-1.0)
    with pytest.raises(ValueError, match=r"cg_forward must be in \[0, 0\.5325\]"):
        sim.set_crawler(cg_forward=0.9)
    with pytest.raises(ValueError, match=r"k must be finite"):
        sim.set_crawler(idx=[0], k=float("nan"))
    with pytest.raises(ValueError, match=r"unknown value 'masss'; allowed: mass, inertia"):
        sim.set_crawler(masss=3.0)
    with pytest.raises(ValueError, match=r"mass must be a scalar or have shape \(2,\)"):
        sim.set_crawler(idx=[0, 1], mass=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"unknown value"):
        sim.crawler_values("mu")
    assert sim.crawler_values("mass")[0] == 25.0  # a refused call changed nothing
