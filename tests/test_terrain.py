"""Terrain as data: builders, validation, the point query (compiled == NumPy reference) and its continuity."""

import math

import numba as nb
import numpy as np
import pytest

from crawler_gym.physics import terrain as T
from crawler_gym.physics import terrain_batch as B
from crawler_gym.physics import terrain_query as Q
from crawler_gym.physics.parameters import CONCRETE, TILE

RHO = T.DEFAULT_CORNER_RADIUS


def _q(ter: T.Terrain, x, z):
    """The compiled query (through the spatial index) of points of one terrain, as the kernel calls it."""
    tb = B.pack_terrains([ter])
    px, pz = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(z, float))
    return Q.query_batch(tb.segs, tb.nseg, tb.corners, tb.cells, tb.ncell, tb.x0, 0, px, pz)


def _one(ter, x, z):
    r = _q(ter, x, z)[0]
    return r[0], r[1], r[2], int(r[3]), r[4], r[5], r[6]


# ---------------------------------------------------------------------------------------------- hand cases
def test_flat_depth_and_normal():
    ter = T.flat()
    d, nx, nz, s, mus, mud, p = _one(ter, 0.3, -0.012)
    assert (d, nx, nz) == pytest.approx((0.012, 0.0, 1.0))
    assert (mus, mud, p) == pytest.approx((TILE.mu_s, TILE.mu_d, 0.5))
    assert _one(ter, 0.3, 0.001)[0] == 0.0  # above: no contact
    assert _one(ter, 5e3, -0.01)[0] == pytest.approx(0.01)  # the flat extension


def test_step_up_faces_top_and_ground():
    ter = T.step_up(1.0, 0.16)
    # on the top, far from the edge: the top's depth, normal up, concrete, ground-like damping
    d, nx, nz, _, mus, _, p = _one(ter, 1.3, 0.15)
    assert (d, nx, nz, mus, p) == pytest.approx((0.01, 0.0, 1.0, CONCRETE.mu_s, 0.5))
    # in the face: the face's depth, normal backwards, wall-like damping (Table 2: p = 1.5)
    d, nx, nz, _, _, _, p = _one(ter, 1.02, 0.05)
    assert (d, nx, nz, p) == pytest.approx((0.02, -1.0, 0.0, 1.5))
    # on the ground before the step: tile
    d, nx, nz, _, mus, _, _ = _one(ter, 0.9, -0.01)
    assert (d, nx, nz, mus) == pytest.approx((0.01, 0.0, 1.0, TILE.mu_s))
    # above the step or before its face: free
    assert _one(ter, 1.2, 0.161)[0] == 0.0
    assert _one(ter, 0.999, 0.1)[0] == 0.0


def test_step_up_interior_diagonal_is_the_smooth_minimum():
    ter = T.step_up(1.0, 0.16)
    k = B.CORNER_BAND * 4 * RHO * (1 - math.cos(math.pi / 4))
    d, nx, nz, *_ = _one(ter, 1.027, 0.16 - 0.027)  # on the diagonal, 27 mm deep (the audit's case)
    assert d == pytest.approx(0.027 - k / 4)
    assert (nx, nz) == pytest.approx((-math.sqrt(0.5), math.sqrt(0.5)))
    # beyond the band (|a - b| >= k) the plain nearest face
    d, nx, nz, *_ = _one(ter, 1.027 + k, 0.16 - 0.027)
    assert (d, nx, nz) == pytest.approx((0.027, 0.0, 1.0))


def test_step_up_corner_arc_and_points_zero_level():
    ter = T.step_up(1.0, 0.16)
    c = T.step_up(1.0, 0.16).corners[0]
    assert (c[B.K_CX], c[B.K_CZ], c[B.K_R]) == pytest.approx((1.0 + RHO, 0.16 - RHO, RHO))
    # the arc's point on the bisector is rho (1 - 1/sqrt 2) from both faces; the points' zero level CORNER_BAND of it
    a = B.CORNER_BAND * RHO * (1 - math.sqrt(0.5))
    assert _one(ter, 1.0 + a, 0.16 - a)[0] == pytest.approx(0.0, abs=1e-12)
    assert _one(ter, 1.0 + a + 1e-4, 0.16 - a - 1e-4)[0] == pytest.approx(1e-4, rel=1e-6)
    # a low step holds at most half its height as radius
    assert T.step_up(1.0, 0.004).corners[0, B.K_R] == pytest.approx(0.002)


def test_step_down_upper_face_pushes_forward():
    ter = T.step_down(1.0, 0.2)
    d, nx, nz, *_ = _one(ter, 0.98, -0.1)  # inside the upper block, 20 mm behind its face
    assert (d, nx, nz) == pytest.approx((0.02, 1.0, 0.0))
    d, nx, nz, *_ = _one(ter, 1.5, -0.21)  # the lower level
    assert (d, nx, nz) == pytest.approx((0.01, 0.0, 1.0))
    assert _one(ter, 1.01, -0.1)[0] == 0.0  # in the air beyond the drop
    assert len(ter.corners) == 1  # the drop's edge; the foot is concave


def test_stairs_treads_and_rises():
    ter = T.stairs(1.0, 3, 0.15, 0.3)
    assert ter.vertices[-1].tolist() == pytest.approx([1.9, 0.45])
    assert len(ter.corners) == 3  # one edge per step
    d, nx, nz, *_ = _one(ter, 1.45, 0.29)  # second tread (z = 0.30), 15 cm from its edge
    assert (d, nx, nz) == pytest.approx((0.01, 0.0, 1.0))
    d, nx, nz, *_ = _one(ter, 1.62, 0.4)  # third rise (x = 1.6), 20 mm in
    assert (d, nx, nz) == pytest.approx((0.02, -1.0, 0.0))
    assert ter.height(np.array([0.5, 1.1, 1.4, 1.75, 5.0])).tolist() == pytest.approx([0, 0.15, 0.3, 0.45, 0.45])


@pytest.mark.parametrize("deg", [20.0, -15.0])
def test_slope_depth_is_perpendicular_distance(deg):
    a = math.radians(deg)
    ter = T.slope(1.0, a, 2.0)
    # a point 10 mm below the ramp surface, measured perpendicular to it, 1 m along the ramp
    sx, sz = 1.0 + math.cos(a), math.sin(a)
    n = np.array([-math.sin(a), math.cos(a)])
    d, nx, nz, *_ = _one(ter, sx - 0.01 * n[0], sz - 0.01 * n[1])
    assert (d, nx, nz) == pytest.approx((0.01, n[0], n[1]))
    assert ter.height(1.0 + 2.0 * math.cos(a) + 0.5) == pytest.approx(2.0 * math.sin(a))
    assert len(ter.corners) == 1  # rising: the top of the ramp; falling: its start


def test_ditch_walls_bottom_and_concave_corner():
    ter = T.ditch(1.0, 0.3, 0.1)
    d, nx, nz, *_ = _one(ter, 1.15, -0.11)
    assert (d, nx, nz) == pytest.approx((0.01, 0.0, 1.0))
    d, nx, nz, *_ = _one(ter, 0.99, -0.05)  # the near wall, from inside the ground before the ditch
    assert (d, nx, nz) == pytest.approx((0.01, 1.0, 0.0))
    d, nx, nz, *_ = _one(ter, 1.31, -0.05)  # the far wall
    assert (d, nx, nz) == pytest.approx((0.01, -1.0, 0.0))
    # below the concave foot of the far wall: the vertex is nearest, normal towards it
    d, nx, nz, *_ = _one(ter, 1.31, -0.11)
    assert (d, nx, nz) == pytest.approx((math.sqrt(2) * 0.01, -math.sqrt(0.5), math.sqrt(0.5)))
    assert len(ter.corners) == 2


def test_friction_patch_surface():
    slick = (0.3, 0.25)
    ter = T.friction_patch(1.0, 0.5, slick)
    assert _one(ter, 1.2, -0.01)[4:6] == pytest.approx(slick)
    assert _one(ter, 0.8, -0.01)[4:6] == pytest.approx((TILE.mu_s, TILE.mu_d))
    assert len(ter.corners) == 0


def test_procedural_course_is_seeded_and_graded():
    a = T.procedural_course(7, 0.5)
    b = T.procedural_course(7, 0.5)
    c = T.procedural_course(8, 0.5)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert a.vertices.shape != c.vertices.shape or not np.array_equal(a.vertices, c.vertices)
    assert a.vertices[-1, 0] >= 1.0 + 8.0

    def biggest_rise(ter):
        dz = np.diff(ter.vertices, axis=0)
        vert = dz[:, 0] == 0
        return np.abs(dz[vert, 1]).max() if vert.any() else 0.0

    easy = max(biggest_rise(T.procedural_course(s, 0.0)) for s in range(10))
    hard = max(biggest_rise(T.procedural_course(s, 1.0)) for s in range(10))
    assert easy <= max(T.COURSE_RANGES["step_down"][0], T.COURSE_RANGES["ditch_depth"][0]) + 1e-12
    assert hard > 2 * easy


def test_the_extended_scale_lays_out_the_same_features_bigger():
    """CrawlerTerrain-v1's scale: the same draws (a seed's features and flat gaps), magnitudes from the extended
    ranges, slopes on concrete; its top level passes the standard one's in every feature."""
    for seed in range(6):
        std, ext = T.procedural_course(seed, 1.0), T.procedural_course(seed, 1.0, scale="extended")
        assert ext.name == f"course(seed={seed}, difficulty=1, scale=extended)"
        # the first feature starts at the same x (same flat run-up), the course ends no earlier
        assert ext.vertices[1, 0] == std.vertices[1, 0] and ext.vertices[-1, 0] >= 1.0 + 8.0
    rises = []
    for seed in range(40):
        v = T.procedural_course(seed, 1.0, scale="extended").vertices
        dz, dx = np.diff(v[:, 1]), np.diff(v[:, 0])
        rises += list(dz[(dx == 0) & (dz > 0)])
    lo, hi = T.COURSE_RANGES_EXTENDED["step_up"][1] * 0.5, T.COURSE_RANGES_EXTENDED["step_up"][1]
    steps_up = [r for r in rises if r >= lo - 1e-12]  # ditch exits are at most ditch_depth (0.25 m) too
    assert steps_up and max(rises) <= max(hi, T.COURSE_RANGES_EXTENDED["ditch_depth"][1]) + 1e-12
    assert max(rises) > T.COURSE_RANGES["step_up"][1] + 0.03  # steps past the standard scale's 0.16 m
    for scale, surface in (("standard", T.TILE), ("extended", T.CONCRETE)):
        mus = set()
        for seed in range(10):
            course = T.procedural_course(seed, 0.5, scale=scale)
            seg = np.diff(course.vertices, axis=0)
            mus |= {course.surfaces[i].mu_d for i in np.flatnonzero((seg[:, 0] > 0) & (seg[:, 1] != 0))}
        assert mus == {surface.mu_d}  # the slopes' surface
    with pytest.raises(ValueError, match="scale must be one of") as exc:
        T.procedural_course(1, 0.5, scale="steep")
    assert "\n" not in str(exc.value)


# ------------------------------------------------------------------------ compiled == NumPy reference, index
def _all_builders():
    return [
        T.flat(),
        T.step_up(1.0, 0.16),
        T.step_down(1.0, 0.2),
        T.stairs(0.5, 4, 0.15, 0.3),
        T.slope(1.0, 0.4, 2.0),
        T.slope(1.0, -0.3, 2.0),
        T.ditch(1.0, 0.2, 0.1),
        T.friction_patch(1.0, 0.5, (0.3, 0.2)),
        T.procedural_course(3, 0.7),
        T.procedural_course(4, 1.0, length=30.0),
        T.procedural_course(5, 1.0, scale="extended"),
    ]


def test_compiled_query_equals_numpy_reference_for_every_builder():
    ters = _all_builders()
    tb = B.pack_terrains(ters)
    rng = np.random.default_rng(0)
    for b, ter in enumerate(ters):
        px = rng.uniform(-0.5, ter.vertices[-1, 0] + 0.5, 20000)
        pz = ter.height(px) + rng.uniform(-0.08, 0.02, len(px))
        ref = ter.query(px, pz)
        got = Q.query_batch(tb.segs, tb.nseg, tb.corners, tb.cells, tb.ncell, tb.x0, b, px, pz)
        for j in range(7):
            np.testing.assert_allclose(got[:, j], ref[j], rtol=0, atol=1e-12, err_msg=f"{ter.name} column {j}")
        assert (ref[0] > 0).sum() > 1000  # the test sampled real contacts


def test_window_is_local_on_a_long_course():
    ter = T.procedural_course(5, 1.0, length=200.0)
    tb = B.pack_terrains([ter])
    widths = []
    for x in np.linspace(0.0, 200.0, 400):
        lo, hi = Q.segment_window(tb.cells[0], tb.ncell[0], tb.x0[0], tb.nseg[0], tb.segs[0], x - 0.5, x + 0.5)
        s = tb.segs[0]
        assert s[lo, B.S_BX] >= x - 0.5 and (lo == 0 or s[lo - 1, B.S_BX] < x - 0.5)
        assert s[hi - 1, B.S_AX] <= x + 0.5 and (hi == tb.nseg[0] or s[hi, B.S_AX] > x + 0.5)
        widths.append(hi - lo)
    assert tb.nseg[0] > 300 and max(widths) < 15  # a few segments, not the whole course


@nb.njit  # not cached: numba's cache would not see a change in terrain_query.py
def _shortcut_vs_query(segs, cors, lo, hi, ztop, x, px, pz, out):
    """For points (px, pz) near a crawler at ``x``: the kernel's level shortcut next to ``point_query``. Rows of
    ``out``: plain level segment (-1: none), shortcut answer (-1: not applicable), then point_query's 7 values."""
    ax, bx, az = math.inf, -math.inf, 0.0
    lv = Q.plain_level_at(segs, lo, hi, x)
    if lv >= 0:
        ax, bx, az = segs[lv, B.S_AX], segs[lv, B.S_BX], segs[lv, B.S_AZ]
    for i in range(px.size):
        out[i, 0] = lv
        out[i, 1] = Q.level_shortcut(px[i], pz[i], ax, bx, az)
        d, nx, nz, seg, mus, mud, p = Q.point_query(px[i], pz[i], segs, cors, lo, hi, ztop)
        out[i, 2], out[i, 3], out[i, 4], out[i, 5], out[i, 6], out[i, 7], out[i, 8] = d, nx, nz, seg, mus, mud, p


def test_level_shortcut_answers_as_point_query():
    """The kernel answers the shoes over the plain level segment under the CG by ``level_shortcut`` instead of
    ``point_query``: where it applies, the same numbers (depth; normal, segment and surface those of the segment).
    Every builder, and the step with CrawlerStep-v0's rules (``smooth_corners=False``)."""
    rng = np.random.default_rng(7)
    ters = [*_all_builders(), T.step_up(1.0, 0.16, smooth_corners=False), T.flat(smooth_corners=False)]
    tb = B.pack_terrains(ters)
    hits = {"free": 0, "depth": 0, "full": 0, "no level": 0}
    for b, ter in enumerate(ters):
        for x in rng.uniform(-0.3, ter.vertices[-1, 0] + 0.3, 60):
            lo, hi = Q.segment_window(tb.cells[b], tb.ncell[b], tb.x0[b], tb.nseg[b], tb.segs[b], x - 0.43, x + 0.43)
            ztop = Q.window_top(tb.segs[b], lo, hi)
            px = x + rng.uniform(-0.35, 0.35, 200)
            pz = ter.height(px) + rng.uniform(-0.06, 0.02, len(px))
            out = np.empty((len(px), 9))
            _shortcut_vs_query(tb.segs[b], tb.corners[b], lo, hi, ztop, x, px, pz, out)
            lv, short, q = out[:, 0], out[:, 1], out[:, 2:]
            if lv[0] < 0:
                assert (short == -1.0).all()
                hits["no level"] += len(px)
                continue
            seg = tb.segs[b, int(lv[0])]
            over = (seg[B.S_AX] <= px) & (px < seg[B.S_BX])
            assert seg[B.S_BZ] == seg[B.S_AZ] and seg[B.S_NZ] == 1.0  # plain level
            free, depth = short == 0.0, short > 0.0
            assert not (short[~over] >= 0.0).any()  # never off the segment
            assert (q[free, 0] <= 0.0).all()
            assert (q[depth, 0] == short[depth]).all() and (q[depth, 3] == lv[0]).all()
            assert (q[depth, 1] == seg[B.S_NX]).all() and (q[depth, 2] == 1.0).all()
            for j, col in ((4, B.S_MUS), (5, B.S_MUD), (6, B.S_P)):
                assert (q[depth, j] == seg[col]).all()
            hits["free"] += int(free.sum())
            hits["depth"] += int(depth.sum())
            hits["full"] += int((short == -1.0).sum())
    assert min(hits.values()) > 100, hits  # every branch was reached


# ---------------------------------------------------------------------- continuity (``Terrain.smooth_corners``)
def test_normal_turns_continuously_across_the_interior_diagonal():
    ter = T.step_up(1.0, 0.16)
    # a line 27 mm deep below the top, crossing the diagonal at x = 1.027, in 0.01 mm steps
    xs = np.linspace(1.020, 1.034, 1401)
    r = _q(ter, xs, np.full_like(xs, 0.16 - 0.027))
    ang = np.arctan2(r[:, 2], r[:, 1])
    assert ang[0] == pytest.approx(math.pi) and ang[-1] == pytest.approx(math.pi / 2)  # face, then top
    assert np.abs(np.diff(ang)).max() < math.radians(1.0)  # 90 deg turned over the band, never jumped
    assert np.abs(np.diff(r[:, 0])).max() < 1e-4  # depth continuous as well


def test_depth_is_continuous_over_the_corner_region():
    ter = T.step_up(1.0, 0.16)
    h = 0.0001
    xs, zs = np.meshgrid(np.arange(0.9995, 1.012, h), np.arange(0.148, 0.1605, h))
    d = _q(ter, xs.ravel(), zs.ravel())[:, 0].reshape(xs.shape)
    # neighbouring samples differ by at most the sample spacing (a 1-Lipschitz depth; no 0 -> 5 mm jump)
    assert np.abs(np.diff(d, axis=0)).max() <= 1.0001 * h
    assert np.abs(np.diff(d, axis=1)).max() <= 1.0001 * h
    assert d.max() > 0.01


# --------------------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (
            lambda: T.Terrain(np.array([[0, 0], [1, 0], [0.5, 0.1]]), (T.Surface(0.6, 0.5, 0.5),) * 2),
            r"Terrain\.vertices\[2\]: x must never decrease .*backwards",
        ),
        (
            lambda: T.Terrain(
                np.array([[0, 0], [1, 0], [1, 0.2], [1, 0.1], [2, 0.1]]), (T.Surface(0.6, 0.5, 0.5),) * 4
            ),
            r"Terrain\.vertices\[2\]: the profile is self-intersecting",
        ),
        (
            lambda: T.Terrain(np.array([[0, 0], [np.nan, 0]]), (T.Surface(0.6, 0.5, 0.5),)),
            r"Terrain\.vertices\[1\] must be finite",
        ),
        (
            lambda: T.Terrain(np.array([[0, 0], [1, np.inf]]), (T.Surface(0.6, 0.5, 0.5),)),
            r"Terrain\.vertices\[1\] must be finite",
        ),
        (
            lambda: T.Terrain(np.array([[0, 0], [0, 0], [1, 0]]), (T.Surface(0.6, 0.5, 0.5),) * 2),
            r"Terrain\.vertices\[1\]: zero-length segment",
        ),
        (lambda: T.Terrain(np.array([[0, 0], [1, 0]]), ()), r"Terrain\.surfaces must hold one Surface per segment"),
        (
            lambda: T.Terrain(np.array([[0, 0], [1, 0]]), (T.Surface(0.6, 0.5, 0.5),), corner_radius=-0.01),
            r"Terrain\.corner_radius must be in \[0, 0\.05\]",
        ),
        (lambda: T.Surface(0.6, 0.7, 0.5), r"Friction\.mu_d must be in \[0, mu_s=0\.6\]"),
        (lambda: T.Surface(0.6, 0.5, 4.0), r"Surface\.p must be in \[0, 3\]"),
        (lambda: T.stairs(1.0, 3, -0.1, 0.3), r"stairs rise must be in \(0, 0\.5\]"),
        (lambda: T.stairs(1.0, 0, 0.1, 0.3), r"stairs n must be an int in \[1, 100\]"),
        (lambda: T.step_up(1.0, -0.05), r"step_up height \(rise\) must be in \(0, 1\]"),
        (lambda: T.step_down(1.0, float("nan")), r"step_down depth must be finite"),
        (lambda: T.slope(1.0, math.radians(85), 1.0), r"slope angle must be in \[-1\.39626, 1\.39626\]"),
        (lambda: T.ditch(1.0, 0.0, 0.1), r"ditch width must be in \(0, 5\]"),
        (lambda: T.procedural_course(1, 1.5), r"procedural_course difficulty must be in \[0, 1\]"),
        (lambda: T.procedural_course(-1, 0.5), r"procedural_course seed must be an int >= 0"),
    ],
)
def test_bad_terrain_raises_value_error_naming_the_field(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_vectorised_step_packing_equals_the_builders_bitwise():
    from crawler_gym.physics.parameters import ContactLaw

    rng = np.random.default_rng(1)
    k = 300
    sx = rng.uniform(-50, 50, k)
    sh = np.where(rng.random(k) < 0.2, 0.0, rng.uniform(0, 1, k))
    sh[:3] = [1.0, 0.004, 1e-9]  # full height, a step lower than twice the radius, a hair
    g = np.stack([rng.uniform(0.5, 1, k), rng.uniform(0, 0.5, k)], 1)
    st = np.stack([rng.uniform(0.5, 1, k), rng.uniform(0, 0.5, k)], 1)
    law = ContactLaw()
    for smooth in (True, False):
        fast = B.pack_steps(sx, sh, g, st, law, law.corner_radius, smooth)
        ters = [
            T.step_up(x, h, ground=tuple(a), step=tuple(b), law=law, smooth_corners=smooth)
            if h > 0
            else T.flat(tuple(a), law=law, smooth_corners=smooth)
            for x, h, a, b in zip(sx, sh, g, st, strict=True)
        ]
        ref = B.pack_terrains(ters)
        for name in ("segs", "nseg", "corners", "ncor", "cells", "ncell", "x0", "zrange"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


def test_v0_rules_leave_the_rounding_square_to_the_edge_contact():
    """``smooth_corners=False`` (CrawlerStep-v0's calibrated rules): nearest face, no contact inside the square of
    the corner's rounding (the edge contact carries it), and the 90 deg normal jump at the diagonal."""
    ter = T.step_up(1.0, 0.16, smooth_corners=False)
    assert _one(ter, 1.003, 0.157)[0] == 0.0  # 3 mm from both faces: inside the 5 mm square
    assert _one(ter, 1.006, 0.157)[:3] == pytest.approx((0.003, 0.0, 1.0))  # beyond it: the top
    assert _one(ter, 1.027 - 1e-6, 0.133)[1:3] == pytest.approx((-1.0, 0.0))  # face ...
    assert _one(ter, 1.027 + 1e-6, 0.133)[1:3] == pytest.approx((0.0, 1.0))  # ... top across the diagonal
    rng = np.random.default_rng(2)
    px, pz = rng.uniform(0.99, 1.05, 20000), rng.uniform(0.1, 0.17, 20000)
    ref = ter.query(px, pz)
    got = _q(ter, px, pz)
    for j in range(7):
        np.testing.assert_allclose(got[:, j], ref[j], rtol=0, atol=1e-12)
