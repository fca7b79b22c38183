"""Every part of the contact model against an analytic case."""

import math

import numpy as np
import pytest

from crawler_gym.physics import CONCRETE, DEFAULT_PARAMS, TILE, BatchSimulator, contact_laws, kernel, settled_pose

G = DEFAULT_PARAMS.gravity
M = DEFAULT_PARAMS.geometry.mass


def _tilt(sim: BatchSimulator, angle: float) -> None:
    sim.cst[:, kernel.C_GX] = -G * math.sin(angle)
    sim.cst[:, kernel.C_GZ] = -G * math.cos(angle)


def test_static_load_balances_weight_and_body_stays_still():
    sim = BatchSimulator(1)
    sim.place(step_x=5.0, step_height=0.0)
    x0 = sim.state[0, :3].copy()
    sim.advance(2000)
    assert sim.normal_forces.sum() == pytest.approx(M * G, rel=0.005)
    assert np.abs(sim.state[0, 3:]).max() < 1e-3
    assert np.abs(sim.state[0, :3] - x0).max() < 1e-3


def _tilted_sim(angle_deg: float) -> BatchSimulator:
    """Belt stopped on tile, ground tilted quasi-statically (4 deg/s) to ``angle_deg`` (ground rising forward)."""
    sim = BatchSimulator(1)
    sim.place(step_x=50.0, step_height=0.0)
    sim.advance(200)
    a = 0.0
    while a < angle_deg:
        a = min(angle_deg, a + 0.02)
        _tilt(sim, math.radians(a))
        sim.advance(5)
    return sim


def test_incline_holds_below_atan_mu_s():
    hold = math.degrees(math.atan(TILE.mu_s)) - 2.0
    sim = _tilted_sim(hold)
    x0 = sim.state[0, 0]
    sim.advance(3000)
    assert abs(sim.state[0, 0] - x0) < 0.005
    assert abs(sim.state[0, 3]) < 1e-3


def test_incline_slides_above_atan_mu_s_at_coulomb_acceleration():
    alpha = math.atan(TILE.mu_s) + math.radians(1.0)
    sim = _tilted_sim(math.degrees(alpha))
    sim.advance(500)
    v1 = sim.state[0, 3]
    sim.advance(1000)
    acc = (sim.state[0, 3] - v1) / 1.0
    expected = -G * (math.sin(alpha) - TILE.mu_d * math.cos(alpha))
    assert acc == pytest.approx(expected, rel=0.02)


def test_sliding_deceleration_is_mu_d_g():
    sim = BatchSimulator(1)
    sim.place(step_x=50.0, step_height=0.0)
    sim.advance(200)
    sim.state[0, 3] = 1.0  # shove the crawler forward with its belt stopped
    v = []
    for _ in range(180):
        sim.advance(1)
        v.append(sim.state[0, 3])
    v = np.array(v)
    t = np.arange(1, len(v) + 1) * sim.dt
    m = (t > 0.02) & (v > 0.15)
    decel = -np.polyfit(t[m], v[m], 1)[0]
    assert decel == pytest.approx(TILE.mu_d * G, rel=0.02)


@pytest.mark.parametrize("friction", [CONCRETE, TILE])
def test_driving_on_flat_ground_body_speed_settles_at_belt_speed(friction):
    sim = BatchSimulator(1)
    sim.set_friction(friction, friction)
    sim.place(step_x=50.0, step_height=0.0)
    sim.set_command(0.3)
    sim.advance(3000)
    assert sim.state[0, 3] == pytest.approx(0.3, rel=0.02)
    assert sim.belt[0, 1] == pytest.approx(0.3, abs=1e-12)


def test_belt_acceleration_limit():
    sim = BatchSimulator(1)
    sim.place(step_x=50.0, step_height=0.0)
    sim.set_command(0.6)
    sim.advance(100)
    assert sim.belt[0, 1] == pytest.approx(DEFAULT_PARAMS.motor.max_accel * 0.1, rel=1e-9)


def test_energy_never_rises_with_belt_stopped_after_a_drop():
    z_rest, _ = settled_pose()
    sim = BatchSimulator(1)
    sim.place(step_x=5.0, step_height=0.0, z0=z_rest + 0.05, pitch0=0.1)
    energy = [sim.mechanical_energy()[0]]
    for _ in range(3000):
        sim.advance(1)
        energy.append(sim.mechanical_energy()[0])
    d = np.diff(energy)
    assert d.max() <= 1e-6
    assert energy[-1] < energy[0] - 1.0  # the impact dissipated energy


def test_normal_force_never_negative_during_a_climb():
    sim = BatchSimulator(2)
    sim.place(step_x=0.6, step_height=np.array([0.14, 0.17]))
    sim.set_command(0.6)
    fmin = np.inf
    for _ in range(600):
        sim.advance(10)
        fmin = min(fmin, sim.out[..., kernel.O_FN].min())
    assert fmin >= 0.0


def _contact(xi, state, vt, fn_depth=0.012):
    acc = np.zeros(contact_laws.N_ACC)
    p = DEFAULT_PARAMS.contact
    return contact_laws.contact_force(
        fn_depth, 0.0, 1.0, 0.0, -0.1, vt, 0.0, xi, state, p.p_ground, 0.6, 0.5, p.k, p.b, p.n, 1.0, 0.001, acc
    )


def test_slip_resets_spring_to_mu_d_fn_and_a_reversal_sticks_at_once():
    # Sliding forward (+x) far beyond the stick range: the contact slips at mu_d f_n ...
    fn, ft, xi, st = _contact(xi=0.05, state=kernel.SLIP, vt=0.2)
    assert st == kernel.SLIP
    assert ft == pytest.approx(-0.5 * fn)
    spring = DEFAULT_PARAMS.contact.k * abs(xi - 0.2 * 0.001) ** 1.5
    assert spring == pytest.approx(0.5 * fn, rel=1e-9)  # the anchor moved: spring equals mu_d f_n
    # ... and when the motion reverses, the contact sticks immediately (a never-reset spring would keep slipping).
    fn2, ft2, _, st2 = _contact(xi=xi, state=st, vt=-0.001)
    assert st2 == kernel.STICK
    assert abs(ft2) <= 0.6 * fn2


def test_new_contact_starts_unloaded_tangentially():
    fn, ft, xi, st = _contact(xi=0.3, state=kernel.FREE, vt=0.0)
    assert ft == 0.0 and xi == 0.0 and st == kernel.STICK and fn > 0
