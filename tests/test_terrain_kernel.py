"""The kernel on general terrain: real slopes, drops, convex corners, batches of mixed terrains, and the
contact state across a change of surface (``Terrain.smooth_corners``)."""

import math

import numba as nb
import numpy as np
import pytest

from crawler_gym.physics import (
    DEFAULT_PARAMS,
    TILE,
    BatchSimulator,
    belt,
    climb_threshold,
    kernel,
    parallel,
    settled_pose,
    simulator,
)
from crawler_gym.physics import terrain as T
from crawler_gym.physics import terrain_batch as B
from crawler_gym.physics.errors import EdgeSlotsExceededError

G = DEFAULT_PARAMS.gravity
SLOPE_FOOT = -3.0


def _on_slope(deg: float, ramp_gravity: bool) -> tuple[BatchSimulator, float]:
    """A crawler with its belt stopped on a real tile slope of ``deg`` (rising forward), 3 m up from its foot.

    ``ramp_gravity``: put it down just touching and let gravity grow from 0 to g (vertical throughout) over 10 s,
    eleven relaxation times b / (n k) of the contact law, so the contacts load quasi-statically as those of a
    crawler parked on a slope are (a 3 s ramp still slips at 29 deg: the dampers carry load while it creeps);
    otherwise drop it there in its flat-ground rest pose, tangential springs unloaded (it slides beyond mu_d)."""
    a = math.radians(deg)
    sim = BatchSimulator(1)
    sim.set_terrain(T.slope(SLOPE_FOOT, a, 8.0))
    z_rest, th_rest = settled_pose()
    lift = -float(sim.orbit.table[:, 1].min()) if ramp_gravity else z_rest  # first touch / rest height
    s = 3.0
    x0 = SLOPE_FOOT + s * math.cos(a) - lift * math.sin(a)
    z0 = s * math.sin(a) + lift * math.cos(a)
    sim.place(None, None, keep_terrain=True, x0=x0, z0=z0, pitch0=(0.0 if ramp_gravity else th_rest) + a)
    if ramp_gravity:
        for i in range(1, 2001):
            sim.cst[:, kernel.C_GZ] = -G * i / 2000
            sim.advance(5)
    return sim, a


def test_real_slope_holds_below_atan_mu_s():
    sim, _ = _on_slope(math.degrees(math.atan(TILE.mu_s)) - 2.0, ramp_gravity=True)
    x0 = sim.state[0, 0]
    sim.advance(3000)
    assert abs(sim.state[0, 0] - x0) < 0.005
    assert np.abs(sim.state[0, 3:5]).max() < 1e-3


def test_real_slope_slides_above_atan_mu_s_at_coulomb_acceleration():
    sim, a = _on_slope(math.degrees(math.atan(TILE.mu_s)) + 1.0, ramp_gravity=False)

    def v_along() -> float:
        return sim.state[0, 3] * math.cos(a) + sim.state[0, 4] * math.sin(a)

    sim.advance(500)
    v1 = v_along()
    sim.advance(1000)
    acc = (v_along() - v1) / 1.0
    assert acc == pytest.approx(-G * (math.sin(a) - TILE.mu_d * math.cos(a)), rel=0.02)
    assert sim.state[0, 0] > SLOPE_FOOT  # still on the slope


def test_drop_off_a_step_with_belt_stopped_never_gains_energy():
    """Let down 2 cm above its rest pose with its CG 25 cm beyond the edge of a 0.15 m drop (belt stopped): it
    tips forward over the edge corner and slides down it; the mechanical energy (the ``mechanical_energy``
    diagnostic, the elastic energy of every contact, edge contacts included) never rises."""
    z_rest, th_rest = settled_pose()
    sim = BatchSimulator(1)
    sim.set_terrain(T.step_down(0.0, 0.15))
    sim.place(None, None, keep_terrain=True, x0=0.25, z0=z_rest + 0.02, pitch0=th_rest)
    energy = [sim.mechanical_energy()[0]]
    edge_load = 0.0
    for _ in range(3000):
        sim.advance(1)
        energy.append(sim.mechanical_energy()[0])
        edge_load = max(edge_load, sim.normal_forces[0, sim.n_shoes :].max())
    d = np.diff(energy)
    assert d.max() <= 1e-6
    assert sim.state[0, 1] < -0.02 and sim.state[0, 2] < -0.2  # nose down the drop
    assert edge_load > 100.0  # it went over the edge corner
    assert energy[-1] < energy[0] - 10.0


def test_every_touching_convex_corner_has_an_edge_contact_and_none_sinks():
    """Driving over a course of many convex corners: at every substep each corner that reaches into the exact belt
    surface holds an edge slot with that depth (none is missed), and no corner sinks deeper into the belt than the
    edge of a 160 mm climb does (~50 mm)."""
    v = [
        (-1, 0),
        (0.8, 0),
        (0.8, 0.10),
        (1.4, 0.10),
        (1.4, 0.02),
        (1.9, 0.02),
        (1.9, -0.06),
        (2.05, -0.06),
        (2.05, 0.02),
        (2.6, 0.02),
        (3.2, 0.02 + 0.6 * math.tan(math.radians(15))),
        (3.8, 0.18),
        (3.8, 0.08),
        (4.5, 0.08),
    ]
    surf = tuple(T.Surface.of(TILE, wall=a[0] == b[0]) for a, b in zip(v[:-1], v[1:], strict=True))
    ter = T.Terrain(np.array(v), surf)
    assert len(ter.corners) == 6  # step edge, drop edge, both ditch edges, slope crest, second drop edge
    sim = BatchSimulator(1)
    sim.set_terrain(ter)
    sim.place(None, None, keep_terrain=True, x0=0.0)
    sim.set_command(0.3)
    cor = ter.corners
    feats = sim.feats
    seen = set()
    worst = 0.0
    for _ in range(14000):
        x, z, th = sim.state[0, :3]
        sim.advance(1)
        c, s = math.cos(th), math.sin(th)
        expect = {}
        for cid, row in enumerate(cor):
            cx, cz = row[B.K_CX] - x, row[B.K_CZ] - z
            dist = belt.belt_closest(c * cx + s * cz, -s * cx + c * cz, feats)[0]
            if row[B.K_R] - dist > 0.0:
                expect[cid] = row[B.K_R] - dist
        slots = enumerate(sim.edge_corner[0])
        held = {int(k): sim.out[0, sim.n_shoes + j, kernel.O_DEPTH] for j, k in slots if k >= 0}
        assert held.keys() == expect.keys()
        for cid, dep in expect.items():
            assert held[cid] == pytest.approx(dep, abs=1e-12)
        seen |= set(expect)
        worst = max([worst, *expect.values()])
        if sim.state[0, 0] > ter.vertices[-1, 0]:
            break
    assert seen == set(range(6))  # the drive met every corner
    assert worst < 0.05


def _mixed_terrains():
    return [
        T.step_up(0.6, 0.15),
        T.stairs(0.55, 3, 0.12, 0.3),
        T.step_down(0.5, 0.12),
        T.slope(0.5, 0.25, 1.5),
        T.ditch(0.55, 0.15, 0.08),
        T.friction_patch(0.3, 0.5, (0.3, 0.25)),
        T.procedural_course(2, 0.8, length=3.0),
        T.flat(),
    ]


def test_mixed_terrain_batch_equals_single_runs_and_serial_equals_parallel():
    ters = _mixed_terrains()
    batch = BatchSimulator(2 * len(ters))  # >= 8: the parallel kernel
    batch.set_terrain(ters + ters)
    batch.place(None, None, keep_terrain=True, x0=0.0)
    batch.set_command(np.linspace(0.2, 0.6, 2 * len(ters)))
    batch.advance(3000)
    cmds = np.linspace(0.2, 0.6, 2 * len(ters))
    for i, t in enumerate(ters + ters):
        one = BatchSimulator(1)  # the serial kernel
        one.set_terrain(t)
        one.place(None, None, keep_terrain=True, x0=0.0)
        one.set_command(cmds[i])
        one.advance(3000)
        np.testing.assert_allclose(one.state[0], batch.state[i], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(one.state[0], batch.state[i])  # in fact bitwise
        np.testing.assert_array_equal(one.out[0], batch.out[i])
    assert np.ptp(batch.state[: len(ters), 1]) > 0.05  # the terrains really differ


@pytest.mark.parametrize("n_threads", [1, 2, 3, 200])
def test_large_mixed_batch_parallel_equals_serial_bytewise(n_threads: int):
    """More crawlers than a thread's share (each thread reuses its scratch arrays from crawler to crawler): the
    parallel kernel gives the serial kernel's arrays byte for byte, through resets of the scratch contents, for any
    number of work-stealing segments (``n_threads``: 1, the machine's 2, uneven thirds, more than ranges): every
    crawler advanced exactly once per call, whichever thread took it."""
    ters = _mixed_terrains() * 17  # 136 crawlers, every terrain in both threads' halves
    n = len(ters)
    batch = BatchSimulator(n)
    batch.set_terrain(ters)
    batch.place(None, None, keep_terrain=True, x0=0.0)
    batch.set_command(np.linspace(-0.3, 0.6, n))
    batch.advance(200)
    start = [a.copy() for a in batch.kernel_arrays()]
    par, ser = [a.copy() for a in start], [a.copy() for a in start]
    for _ in range(30):
        kernel.advance_parallel(20, *par, n_threads)
        kernel.advance_serial(20, *ser)
    for a, b in zip(par, ser, strict=True):
        assert a.tobytes() == b.tobytes()
    assert not np.array_equal(par[0], start[0])  # they moved


@nb.njit  # not cached: numba would not see a change of ``parallel._claim`` (another file) and keep a stale build
def _claims_in_order(lo: int, hi: int, from_back):
    """The ranges ``parallel._claim`` hands out for segment [lo, hi) to the claims in ``from_back``'s order, -1 for
    none left."""
    tickets = np.zeros(2, np.int64)
    got = np.empty(from_back.shape[0], np.int64)
    for q in range(from_back.shape[0]):
        got[q] = parallel._claim(tickets, 1, lo, hi, from_back[q])
    return got


@pytest.mark.parametrize("lo, hi", [(0, 1), (3, 4), (5, 21), (0, 64)])
def test_claims_from_both_ends_hand_out_each_range_once(lo: int, hi: int):
    """Front and back claims in any order hand out every range of the segment exactly once (front ones ascending
    from ``lo``, back ones descending from ``hi - 1``), then only -1."""
    rng = np.random.default_rng(lo + hi)
    for _ in range(20):
        from_back = rng.random(2 * (hi - lo) + 3) < rng.random()
        got = _claims_in_order(lo, hi, from_back)
        taken = got[got >= 0]
        assert sorted(taken.tolist()) == list(range(lo, hi))
        assert (got[len(taken) :] == -1).all()  # none after the last
        front, back = got[(got >= 0) & ~from_back], got[(got >= 0) & from_back]
        assert (np.diff(front) == 1).all() and (front[:1] == lo).all()
        assert (np.diff(back) == -1).all() and (back[:1] == hi - 1).all()


def _resting(normal_before: tuple[float, float], xi0: float = 1e-3, smooth: bool = True) -> tuple[BatchSimulator, int]:
    sim = BatchSimulator(1, smooth_step_corners=smooth)
    sim.place(step_x=5.0, step_height=0.0)
    sim.advance(3000)  # settled: every ground contact sticks
    i = int(np.argmax(sim.normal_forces[0, : sim.n_shoes]))
    sim.xi[0, i] = xi0
    sim.contact_normal[0, i] = normal_before
    return sim, i


@pytest.mark.parametrize(
    ("normal_before", "factor"),
    [((0.0, 1.0), 1.0), ((math.sin(0.5), math.cos(0.5)), math.cos(0.5)), ((-1.0, 0.0), 0.0)],
)
def test_tangential_displacement_is_projected_when_the_surface_turns(normal_before, factor):
    """A sticking point whose contact normal was ``normal_before`` on its previous substep and is the ground's
    (0, 1) now keeps the projection of its tangential displacement on the new tangent: all of it on the same
    surface, cos(turn) after a turn, nothing after 90 deg (a face -> top change)."""
    sim, i = _resting(normal_before)
    sim.advance(1)
    assert sim.contact[0, i] == kernel.STICK
    # xi_new = factor * xi0 + v_t dt, the body at rest: |v_t dt| < 1e-8
    assert sim.out[0, i, kernel.O_XI] == pytest.approx(factor * 1e-3, abs=1e-8)
    # CrawlerStep-v0's rules (smooth_corners off) keep it whatever the turn
    sim, i = _resting(normal_before, smooth=False)
    sim.advance(1)
    assert sim.out[0, i, kernel.O_XI] == pytest.approx(1e-3, abs=1e-8)


def test_point_crossing_the_step_diagonal_keeps_a_continuous_normal_in_the_kernel():
    """A crawler pressed into a step edge (the 160 mm climb): over the whole climb no point contact's normal turns
    by more than 30 deg between consecutive substeps; with the v0 rules (nearest face) some turn by 90 deg at the
    diagonal."""
    worst = {}
    for smooth in (True, False):
        worst[smooth] = _worst_normal_turn_in_a_climb(smooth)
    assert worst[True] < 30.0
    assert worst[False] > 80.0  # the audit's finding, which the smooth rules remove


def _worst_normal_turn_in_a_climb(smooth: bool) -> float:
    sim = BatchSimulator(1, smooth_step_corners=smooth)
    sim.place(step_x=0.6, step_height=0.16)
    sim.set_command(DEFAULT_PARAMS.baseline_speed)
    prev = sim.out[0, : sim.n_shoes, kernel.O_NX : kernel.O_NZ + 1].copy()
    worst = 0.0
    for _ in range(12000):
        sim.advance(1)
        now = sim.out[0, : sim.n_shoes, kernel.O_NX : kernel.O_NZ + 1]
        on = (sim.out[0, : sim.n_shoes, kernel.O_DEPTH] > 0) & (np.abs(prev).sum(axis=1) > 0)
        if on.any():
            cosang = np.clip((prev[on] * now[on]).sum(axis=1), -1.0, 1.0)
            worst = max(worst, float(np.degrees(np.arccos(cosang)).max()))
        prev = now.copy()
    return worst


@pytest.mark.parametrize("smooth", [False, True])
def test_step_task_threshold_is_unchanged_on_the_terrain_kernel(smooth, monkeypatch):
    """The bisected constant-speed threshold of the step task (1 ms) before the terrain kernel: 162.654 mm; the
    same with the smooth corner rules on the step (CORNER_BAND at the widest that keeps it)."""
    monkeypatch.setattr(simulator, "SMOOTH_STEP_CORNERS", smooth)
    assert climb_threshold() == pytest.approx(0.162654, abs=1e-4)


# ---------------------------------------------------------------------------------------------------- API
def test_set_terrain_validates_and_sets_scen():
    sim = BatchSimulator(3)
    with pytest.raises(ValueError, match=r"set_terrain: terrains must be one Terrain or 3 of them, got 2"):
        sim.set_terrain([T.flat(), T.flat()])
    with pytest.raises(ValueError, match=r"set_terrain: terrains must be Terrain objects, got str"):
        sim.set_terrain("stairs")
    sim.set_terrain([T.stairs(1.0, 3, 0.12, 0.3), T.flat(), T.step_down(1.0, 0.1)])
    assert sim.scen[0].tolist() == [1.0, 0.12]
    assert sim.scen[1].tolist() == [T.MAX_COORD, 0.0] and sim.scen[2].tolist() == [T.MAX_COORD, 0.0]
    assert sim.terrain(0).name == "stairs"
    sim.place(step_x=0.7, step_height=0.1, idx=[0])  # back to the step task for crawler 0
    assert sim.terrain(0).name == "step_up" and sim.terrain(1).name == "flat"


def test_more_touching_corners_than_slots_is_an_error_not_a_silent_drop():
    sim = BatchSimulator(1, edge_slots=1)
    sim.set_terrain(T.stairs(0.45, 4, 0.06, 0.12))  # 12 cm treads: two edges under the belt at once
    sim.place(None, None, keep_terrain=True, x0=0.0)
    sim.set_command(0.3)
    with pytest.raises(EdgeSlotsExceededError, match=r"edge slots in batch entries \[0\]"):
        for _ in range(100):
            sim.advance(50)
    with pytest.raises(ValueError, match=r"edge_slots must be an int in \[1, 62\]"):
        BatchSimulator(1, edge_slots=0)
