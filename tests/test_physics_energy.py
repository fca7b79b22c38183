"""Energy accounting with the belt stopped: ``mechanical_energy`` takes depths, springs and velocities all after
the substep; it only rises on a substep in which a contact closes, by less than that contact's spring energy
(which it reached force-free within the step, so the rise shrinks faster than dt), and falls on every other one."""

from dataclasses import replace

import numpy as np
import pytest

from crawler_gym.physics import DEFAULT_PARAMS, BatchSimulator, kernel, settled_pose

P = DEFAULT_PARAMS


def _drops(dt: float, seconds: float = 1.5):
    """16 flat (pitch 0: many points touch at once, the worst case) drops of 0.15-0.25 m with the belt stopped.
    Returns per substep the energy change, whether a contact closed, and the new contacts' spring energy."""
    p = replace(P, dt=dt)
    z_rest, _ = settled_pose(p)
    sim = BatchSimulator(16, p)
    sim.place(step_x=5.0, step_height=0.0, z0=z_rest + np.linspace(0.15, 0.25, 16), pitch0=0.0)
    energy = sim.mechanical_energy()
    active = sim.contact_depths() > 0
    rows = []
    for _ in range(int(round(seconds / dt))):
        sim.advance(1)
        e = sim.mechanical_energy()
        depth = sim.contact_depths()
        new = (depth > 0) & ~active
        spring = np.where(new, p.contact.k / (p.contact.n + 1) * np.clip(depth, 0, None) ** (p.contact.n + 1), 0.0)
        rows.append((e - energy, new.any(axis=1), spring.sum(axis=1)))
        energy, active = e, depth > 0
    d, closed, spring = (np.array(x) for x in zip(*rows, strict=True))
    return d, closed, spring, energy


def test_energy_is_measured_after_the_step():
    """Normal springs at the depths of the current state, not those the last substep started from."""
    sim = BatchSimulator(1)
    sim.place(step_x=5.0, step_height=0.0, z0=settled_pose()[0] + 0.001, pitch0=0.0)
    sim.state[0, 4] = -0.5
    sim.advance(3)
    depth = sim.contact_depths()[0]
    np.testing.assert_array_less(0.0, depth[sim.out[0, :, kernel.O_DEPTH] > 0])
    assert not np.allclose(depth[:-1], sim.out[0, :-1, kernel.O_DEPTH])  # pre-step depths differ: it moved
    m, v = P.geometry.mass, sim.state[0, 3:6]
    kin = 0.5 * m * (v[0] ** 2 + v[1] ** 2) + 0.5 * P.geometry.pitch_inertia * v[2] ** 2
    el = P.contact.k / 2.5 * (np.clip(depth, 0, None) ** 2.5).sum()
    el += P.contact.k / 2.5 * (np.abs(sim.xi[0]) ** 2.5 * ((depth > 0) & (sim.contact[0] != 0))).sum()
    assert sim.mechanical_energy()[0] == pytest.approx(kin + m * P.gravity * sim.state[0, 1] + el, rel=1e-12)


def test_energy_rise_only_where_a_contact_closes_bounded_and_shrinking_with_dt():
    rise = {}
    for dt in (0.001, 0.0005, 0.00025):
        d, closed, spring, _ = _drops(dt)
        assert d[~closed].max() < 0.0  # every other substep dissipates (belt stopped)
        assert np.all(d[closed] <= spring[closed])  # at most the new contacts' force-free spring energy
        rise[dt] = max(d[closed].max(), 0.0)
    # Measured: 7.9e-3, 1.4e-3, 1.9e-4 J (of ~50 J dropped): the force-free penetration is ~ (v dt)^(n+1).
    assert rise[0.001] < 0.02
    assert rise[0.0005] < rise[0.001] / 2 and rise[0.00025] < rise[0.0005] / 2


def test_contact_depths_are_the_kernels_next_substep_depths():
    """The diagnostic's geometry is the kernel's: the depths of the current state are those the next substep starts
    from (shoes and step edge; also with a moved CG)."""
    sim = BatchSimulator(2)
    sim.set_crawler(idx=[1], cg_forward=0.25, cg_up=0.01)
    sim.place(step_x=0.45, step_height=0.15)
    sim.set_command(0.3)
    seen_edge = False
    for _ in range(40):
        sim.advance(50)
        depth = sim.contact_depths()
        sim.advance(1)
        pre = sim.out[..., kernel.O_DEPTH]
        touching = depth > 1e-12  # (the kernel is built with fast-math reciprocals: agreement to rounding)
        np.testing.assert_allclose(pre[touching], depth[touching], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(pre[depth < -1e-12], 0.0)
        seen_edge |= bool(touching[:, sim.n_shoes :].any())  # the edge slots (the step edge takes the first)
    assert seen_edge  # the step edge contact was exercised
