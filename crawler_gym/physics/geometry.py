"""Belt orbit and the static step limit.

Body frame: origin at the centre of gravity, x forward, z up. The belt is wrapped around the wheels (rear
sprocket, front sprocket, optional front idler): the convex hull of the circles, travelled clockwise (lower run
backwards, upper run forwards) as in the paper's Fig. 1. The track shoes (one reference point each) are equally
spaced along it. The
orbit is tabulated at uniform arc length (the compiled kernel interpolates it without trigonometry) and also
kept as exact features (segments and arcs) for the contact of the step edge against the belt surface.

Static step limit ("centre of gravity over the step edge")
-----------------------------------------------------------
A rigid crawler climbing a step of height ``h`` rests on the ground with its rear sprocket and on the step edge
with its lower belt run, pitched nose-up by ``theta``. Driving on, the edge slides back along the lower run and
``theta`` grows. The crawler tips forward onto the step only if, at some ``theta``, its CG lies ahead of the edge
while the rear still touches the ground. Put the rear tangent point of the lower run at ``P``; let the CG sit
``a_x`` along the run and ``a_z`` above it. With the rear sprocket (radius ``r``) on the ground at pitch
``theta``, the edge, ``s`` along the run from ``P``, is at height ``h = r (1 - cos theta) + s sin theta`` and
the CG is above it when ``s = a_x - a_z tan theta``. So the highest edge the CG can pass at pitch ``theta`` is

    h(theta) = r (1 - cos theta) + a_x sin theta - a_z sin theta tan theta,

and the static limit is ``max_theta h(theta)``. With the rear sprocket r = 97.5 mm and the CG on the axle line
283.5 mm ahead of the rear axle (a_x = 0.2835 m, a_z = r) the maximum is 163.0 mm at theta = 50.1 deg, the paper's
"about 163 mm at about 50 deg"; the default crawler's CG, 236 mm ahead (``CrawlerGeometry.cg_forward``, calibrated
on the dynamic climb), gives 127 mm at 47.7 deg. ``numeric_step_limit`` finds the same value for any wheel layout
by placing the rotated orbit on the ground and reading the lower boundary under the CG.

The paper's own Eqs. 13-17 (``paper_step_limit``) need lengths ``a``, ``t`` and ``r`` of its Fig. 8, which the
text does not define beyond "r = 1, L = 0.25"; they are implemented as printed for reference.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .parameters import DEFAULT_PARAMS, CrawlerGeometry, CrawlerParams

#: Samples of the tabulated orbit; chord sag on a 30 mm sprocket is below 0.5 um at this density.
ORBIT_TABLE_SIZE = 4096
#: Columns of a ``belt_features`` row.
FEATURE_COLS = 10


@dataclass(frozen=True)
class Orbit:
    """A tabulated closed belt orbit in the body frame (origin at the CG)."""

    table: np.ndarray  # (M + 1, 4): x, z, tx, tz at arc lengths i * length / M; last row repeats the first
    length: float  # orbit length [m]
    features: np.ndarray  # (F, FEATURE_COLS) exact segments and arcs, see ``belt_features``
    rear_axle: np.ndarray  # (2,) body-frame centre of the rear sprocket
    front_axle: np.ndarray  # (2,) body-frame centre of the front sprocket

    def sample(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Positions and unit tangents (belt direction) at arc lengths ``s`` (any shape, wrapped)."""
        m = self.table.shape[0] - 1
        u = (np.asarray(s, dtype=float) % self.length) / self.length * m
        i = np.minimum(u.astype(int), m - 1)
        f = (u - i)[..., None]
        row = self.table[i] * (1.0 - f) + self.table[i + 1] * f
        return row[..., :2], row[..., 2:]


def _axles(g: CrawlerGeometry) -> tuple[np.ndarray, np.ndarray]:
    rear = np.array([-g.cg_forward, -g.cg_up])
    front = rear + np.array([g.wheelbase, g.front_raise])
    return rear, front


def wheels(g: CrawlerGeometry) -> list[tuple[float, float, float]]:
    """Body-frame (x, z, radius) of the rear sprocket, the front sprocket and, if any, the front idler."""
    rear, _ = _axles(g)
    return [(float(rear[0] + x), float(rear[1] + z), r) for x, z, r in g.wheel_circles()]


def _hull(points: np.ndarray) -> np.ndarray:
    """Indices of the convex hull (Andrew's monotone chain), counter-clockwise, no repeated end point."""
    order = np.lexsort((points[:, 1], points[:, 0]))

    def half(seq: np.ndarray) -> list[int]:
        h: list[int] = []
        for k in seq:
            p = points[k]
            while len(h) >= 2:
                a, b = points[h[-2]], points[h[-1]]
                if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 0:
                    break
                h.pop()
            h.append(int(k))
        return h

    lower, upper = half(order), half(order[::-1])
    return np.array(lower[:-1] + upper[:-1])


def belt_features(g: CrawlerGeometry) -> np.ndarray:
    """The belt as the convex hull of the wheels, travelled clockwise: rows of ``FEATURE_COLS`` floats.

    Segment rows: ``0, ax, az, bx, bz, nx, nz, tx, tz, length`` (outward normal n, travel direction t).
    Arc rows: ``1, cx, cz, r, phi_start, sweep, 0, 0, 0, length`` (clockwise from angle phi_start by sweep).
    The first row is the lower run that ends at the rear sprocket."""
    ws = wheels(g)
    # 2048 points per wheel: they only decide which wheels the hull visits, in which order (the rows are exact).
    phi = np.linspace(0.0, 2.0 * np.pi, 2048, endpoint=False)
    pts = np.concatenate([np.stack([x + r * np.cos(phi), z + r * np.sin(phi)], axis=1) for x, z, r in ws])
    tags = np.repeat(np.arange(len(ws)), len(phi))
    seq = tags[_hull(pts)][::-1]  # clockwise order of the wheels on the hull
    cyc: list[int] = []
    for t in seq:
        if not cyc or cyc[-1] != t:
            cyc.append(int(t))
    while len(cyc) > 1 and cyc[0] == cyc[-1]:
        cyc.pop()
    if len(cyc) < 2 or len(set(cyc)) != len(cyc):
        raise ValueError("CrawlerGeometry: the wheels must not lie inside one another")
    if 0 not in cyc:  # the orbit starts on the rear sprocket (the lower run's end), so it must carry the belt
        raise ValueError(
            "CrawlerGeometry: the rear sprocket must be on the belt, not inside the hull of the other wheels (got "
            f"rear_radius={g.rear_radius:g}, idler_radius={g.idler_radius:g}, idler_forward={g.idler_forward:g}, "
            f"front_radius={g.front_radius:g}, front_raise={g.front_raise:g})"
        )
    segs = []
    for a, b in zip(cyc, cyc[1:] + cyc[:1], strict=True):
        (xa, za, ra), (xb, zb, rb) = ws[a], ws[b]
        d = np.array([xb - xa, zb - za])
        dist = float(np.hypot(*d))
        e = d / dist
        sa = (ra - rb) / dist
        n = sa * e + math.sqrt(max(0.0, 1.0 - sa * sa)) * np.array([-e[1], e[0]])  # left of travel = outward
        pa, pb = np.array([xa, za]) + ra * n, np.array([xb, zb]) + rb * n
        t = (pb - pa) / np.hypot(*(pb - pa))
        segs.append((b, pa, pb, n, t))
    rows = []
    for k, (b, pa, pb, n, t) in enumerate(segs):
        rows.append([0.0, *pa, *pb, *n, *t, float(np.hypot(*(pb - pa)))])
        n_out = segs[(k + 1) % len(segs)][3]
        xb, zb, rb = ws[b]
        ph_a, ph_b = math.atan2(n[1], n[0]), math.atan2(n_out[1], n_out[0])
        sweep = (ph_a - ph_b) % (2.0 * math.pi)
        rows.append([1.0, xb, zb, rb, ph_a, sweep, 0.0, 0.0, 0.0, rb * sweep])
    k0 = next(2 * k for k, sg in enumerate(segs) if sg[0] == 0)
    return np.array(rows[k0:] + rows[:k0])


def _tabulate(feats: np.ndarray, m: int) -> tuple[np.ndarray, float]:
    lengths = feats[:, 9]
    total = float(lengths.sum())
    starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    out = np.empty((m + 1, 4))
    for j in range(m):
        sj = j * total / m
        k = int(np.searchsorted(starts, sj, side="right") - 1)
        f, ds = feats[k], sj - starts[k]
        if f[0] == 0.0:
            out[j] = [f[1] + f[7] * ds, f[2] + f[8] * ds, f[7], f[8]]
        else:
            ph = f[4] - ds / f[3]
            out[j] = [f[1] + f[3] * math.cos(ph), f[2] + f[3] * math.sin(ph), math.sin(ph), -math.cos(ph)]
    out[-1] = out[0]
    return out, total


_ORBIT_CACHE: dict[CrawlerGeometry, Orbit] = {}


def build_orbit(geometry: CrawlerGeometry | None = None, m: int = ORBIT_TABLE_SIZE) -> Orbit:
    """Tabulate the belt orbit of ``geometry`` (cached per geometry)."""
    g = geometry or DEFAULT_PARAMS.geometry
    if m == ORBIT_TABLE_SIZE and g in _ORBIT_CACHE:
        return _ORBIT_CACHE[g]
    feats = belt_features(g)
    table, total = _tabulate(feats, m)
    rear, front = _axles(g)
    orbit = Orbit(table, total, feats, rear, front)
    if m == ORBIT_TABLE_SIZE:
        _ORBIT_CACHE[g] = orbit
    return orbit


# ---------------------------------------------------------------------------------------------------------------
# Static step limit
# ---------------------------------------------------------------------------------------------------------------


def paper_step_limit(theta: float, a: float, t: float, r: float) -> float:
    """Paper Eqs. 13-17 as printed: ``x = a/sin(theta)``, ``L = t + x``, ``H = L sin(theta)``, ``b = a/cos(theta)``,
    ``h = L sin(theta) + r - a/cos(theta)`` (Fig. 8 lengths; the figure is not available)."""
    x = a / math.sin(theta)  # Eq. 13
    length = t + x  # Eq. 14
    height = length * math.sin(theta)  # Eq. 15
    _b = a / math.cos(theta)  # Eq. 16
    return height + r - _b  # Eq. 17


@functools.lru_cache(maxsize=256)
def _lower_run_frame(g: CrawlerGeometry) -> tuple[float, float, float]:
    """(a_x, a_z, r): CG position along / above the lower run from its rear tangent point, and the rear radius."""
    run = belt_features(g)[0]  # the lower run, ending at the rear sprocket
    p = run[3:5]  # its rear end
    n = run[5:7]  # outward (down)
    u = -run[7:9]  # forward along the run
    rel = -p  # the CG (body origin) relative to P
    return float(rel @ u), float(-(rel @ n)), g.rear_radius


def static_limit_curve(theta: np.ndarray | float, params: CrawlerParams | None = None) -> np.ndarray:
    """``h(theta)`` of the module docstring [m]."""
    a_x, a_z, r = _lower_run_frame((params or DEFAULT_PARAMS).geometry)
    th = np.asarray(theta, dtype=float)
    return r * (1.0 - np.cos(th)) + a_x * np.sin(th) - a_z * np.sin(th) * np.tan(th)


def _maximise(f, lo: float = 1e-4, hi: float = math.radians(89.0)) -> tuple[float, float]:
    grid = np.linspace(lo, hi, 361)  # 0.25 deg cells: fine enough to bracket the smooth h's global maximum
    vals = np.array([f(x) for x in grid])
    j = int(np.argmax(vals))
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(60):  # golden section on the bracketing cell: 60 steps shrink it below 1e-14 rad
        c, d = b - gr * (b - a), a + gr * (b - a)
        if f(c) > f(d):
            b = d
        else:
            a = c
    x = 0.5 * (a + b)
    return float(f(x)), x


def numeric_step_limit(params: CrawlerParams | None = None) -> tuple[float, float]:
    """(limit [m], pitch [rad]) for any wheel layout: the orbit rests on the ground pitched by ``theta``; the
    highest edge under the CG is the lower boundary of the orbit at the CG's x."""
    orbit = build_orbit((params or DEFAULT_PARAMS).geometry)
    pts = orbit.table[:-1, :2]

    def h_of(theta: float) -> float:
        c, s = math.cos(theta), math.sin(theta)
        x = pts[:, 0] * c - pts[:, 1] * s
        z = pts[:, 0] * s + pts[:, 1] * c
        x1, z1 = np.roll(x, -1), np.roll(z, -1)
        cross = x * x1 <= 0.0  # edges straddling the CG's vertical x = 0
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(np.abs(x1 - x) > 0, -x / (x1 - x), 0.0)
        zc = z + f * (z1 - z)
        return float(zc[cross].min() - z.min()) if cross.any() else 0.0

    return _maximise(h_of)


def geometric_step_limit(params: CrawlerParams | None = None) -> float:
    """The static "CG over the step edge" step limit of the rigid crawler [m] (127 mm for the default crawler, 163 mm
    with the CG 283.5 mm ahead of the rear axle: the module docstring)."""
    p = params or DEFAULT_PARAMS
    return _maximise(lambda th: float(static_limit_curve(np.array(th), p)))[0]


def geometric_limit_pitch(params: CrawlerParams | None = None) -> float:
    """Pitch at which the static limit is reached [rad]."""
    p = params or DEFAULT_PARAMS
    return _maximise(lambda th: float(static_limit_curve(np.array(th), p)))[1]
