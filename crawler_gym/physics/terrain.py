"""Terrain as data: a 2-D profile of straight segments, solid below, each segment with its own surface.

Profile
-------
A ``Terrain`` is a polyline of vertices ``(x, z)`` whose ``x`` never decreases (vertical faces allowed), with the
solid below it. Beyond its first and last vertex it continues flat at the end heights, with the end segments'
surfaces. Each segment carries a ``Surface``: its friction pair and its damping exponent ``p`` (Table 2: 0.5 for
horizontal, ground-like surfaces, 1.5 for the wall; by default a segment steeper than 45 deg is wall-like).

Convex corners (where the profile turns clockwise, e.g. a step's edge) are rounded with ``corner_radius`` (what
``ContactLaw.corner_radius`` stands for at the step edge): an arc of that radius tangent to both segments, smaller
where a segment is too short to hold it (at most half of each adjacent segment is used, as the step edge of height
``h`` has ``min(radius, h / 2)``).

Two queries meet the belt
-------------------------
* **Points** (the belt's reference points): signed depth, outward normal and surface. Depth is the distance to the
  nearest segment, positive inside the solid. At a convex corner the two faces' depths ``a <= b`` are joined by the
  polynomial smooth minimum ``D = a - k h^2 / 4``, ``h = max(0, k - (b - a)) / k``, whose gradient gives the normal
  ``(1 - h/2) n_a + (h/2) n_b`` (normalised) and whose surface weights are the same ``h/2``: the normal turns
  continuously across the solid's interior diagonal (no 90 deg jump), and the depth is continuous everywhere (no
  jump from 0 to the face depth at the corner). The band ``k = CORNER_BAND * 4 rho (1 - cos(phi / 2))`` (turn angle
  ``phi``) is a fraction of the width whose zero level would pass through the rounding arc's bisector point; the
  arc itself meets the belt as the corner's edge contact (below), so the points need only the continuity. Concave
  corners need nothing: there the nearest feature is the vertex, whose normal turns continuously by itself.
  ``Terrain.smooth_corners=False`` keeps instead the rules ``CrawlerStep-v0`` was calibrated and recorded with
  (plain nearest face; no point contact inside a corner's rounding square; tangential displacement kept), which
  the step task's terrain uses until a versioned env change (both give the 162.65 mm threshold).
* **Corners** against the exact belt surface (the kernel's edge contacts): every convex corner is a circle of its
  radius; its depth into the belt is ``radius - distance(centre, belt surface)``. Its surface is the blend of its two
  segments' surfaces with weight ``sin^2(pi/2 * angle / phi)`` for the second, ``angle`` the contact normal's
  clockwise angle from the first segment's normal: at a 90 deg step edge exactly the ``n_z^2`` weighting of top and
  face the calibrated crawler was built with (not clamped to the arc: at the step edge clamping moves the climb
  threshold by +0.8 mm, measured).

Batch layout and spatial index
------------------------------
``pack_terrains`` turns one terrain per crawler into padded arrays: ``segs`` (B, S, SEG_COLS) (the two flat
extensions included), ``corners`` (B, C, COR_COLS) and a uniform-x cell table ``cells`` (B, M): ``cells[b, i]`` is
the first segment that reaches cell ``i`` (``x >= x0[b] + i * CELL_WIDTH``). Since ``x`` is monotone, the segments
near a crawler are one contiguous index range found with one table lookup, so the cost per substep does not grow
with the course length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .parameters import CONCRETE, TILE, ContactLaw, Friction, check_range

# ---------------------------------------------------------------------------------------------------------------
# Constants
# ---------------------------------------------------------------------------------------------------------------

#: Default corner radius [m]: the contact law's (one home: ``ContactLaw.corner_radius``).
DEFAULT_CORNER_RADIUS = ContactLaw().corner_radius
#: Open: the flat extensions beyond the first and last vertex reach this far [m] (10 km: no crawler gets there).
EXTENSION = 1.0e4
#: Open: width of a spatial-index cell [m]; a crawler's window (+/- 0.5 m) spans ~20 cells, a table row costs
#: 8 bytes per 5 cm of course.
CELL_WIDTH = 0.05
#: Open: a segment steeper than this is wall-like (Table 2's p_wall), flatter ones ground-like (p_ground) [rad].
WALL_SLOPE = math.radians(45.0)
#: Open: how far beyond the belt's reach the point query looks for the nearest face [m]: depths beyond it are far
#: outside the contact law's meaningful range (the deepest contact of a 160 mm climb is ~50 mm).
DEPTH_WINDOW = 0.10
#: Open, measured: the points' smooth-minimum band at convex corners as a fraction of the width that would round
#: them like the arc (see the module docstring). Constant-speed climb threshold (bisected, 1 ms): 1.0 -> 163.89 mm,
#: 0.5 -> 162.86 mm, 0.3 and 0.1 -> 162.65 mm (the sharp nearest-face normal's value): 0.3 is the widest that keeps
#: the calibration; at the 5 mm step edge the normal turns over |a - b| < 1.8 mm.
CORNER_BAND = 0.3
#: The turn angle of a right-angle corner as ``_corner_rows`` computes it (``atan2(1, 0)``).
RIGHT_ANGLE = math.atan2(1.0, 0.0)
#: Largest allowed coordinate of a vertex [m] (inside the flat extensions).
MAX_COORD = 1.0e3

# Columns of a packed segment row.
# S_XIP: 1 where a point contact's tangential displacement is projected when its normal turns, 0 where it is kept
# (``Terrain.smooth_corners``).
(S_AX, S_AZ, S_BX, S_BZ, S_TX, S_TZ, S_NX, S_NZ, S_LEN, S_MUS, S_MUD, S_P, S_CA, S_CB, S_XIP) = range(15)
SEG_COLS = 15
# Columns of a packed corner row: arc centre and radius, vertex, normals before / after, turn angle, smooth-min
# width of the point query, segment ids before / after.
(K_CX, K_CZ, K_R, K_VX, K_VZ, K_NAX, K_NAZ, K_NBX, K_NBZ, K_PHI, K_SMK, K_SA, K_SB) = range(13)
COR_COLS = 13


# ---------------------------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Surface:
    """The surface of one segment: Coulomb pair ``mu_s >= mu_d`` and the Hunt-Crossley damping exponent ``p``."""

    mu_s: float
    mu_d: float
    p: float

    def __post_init__(self) -> None:
        Friction(self.mu_s, self.mu_d)  # same ranges and message as every friction pair
        check_range("Surface.p", self.p, 0.0, 3.0)

    @classmethod
    def of(cls, friction: Friction | tuple[float, float], wall: bool, law: ContactLaw | None = None) -> Surface:
        """A surface of ``friction`` with the law's wall or ground damping exponent (Table 2)."""
        f = Friction.coerce(friction)
        c = law or ContactLaw()
        return cls(f.mu_s, f.mu_d, c.p_wall if wall else c.p_ground)


def _is_wall(ax: float, az: float, bx: float, bz: float) -> bool:
    return abs(bz - az) > math.tan(WALL_SLOPE) * abs(bx - ax)


@dataclass(frozen=True, eq=False)
class Terrain:
    """A 2-D terrain profile (see the module docstring).

    Args:
        vertices: (K + 1, 2) profile vertices ``(x, z)`` [m], ``x`` non-decreasing, K >= 1 segments.
        surfaces: K ``Surface`` rows, one per segment (``surface_of`` builds them from friction pairs).
        corner_radius: rounding radius of convex corners [m], in [0, 0.05].
        name: a label for plots and logs.
        smooth_corners: the point query's smooth minimum at convex corners and the projection of a point contact's
            tangential displacement when its normal turns (issue 10 item 4: no normal jump across a solid's
            diagonal, no depth jump at a corner, no displacement kept across a 90 deg turn). False: the rules
            ``CrawlerStep-v0`` was calibrated and recorded with (nearest face; a point inside a corner's rounding
            square has no contact, the edge contact carries the corner; the displacement kept) -- bitwise that
            env's v0 physics. Both give the 162.65 mm constant-speed threshold (tests/test_terrain_kernel.py).
    """

    vertices: np.ndarray
    surfaces: tuple[Surface, ...]
    corner_radius: float = DEFAULT_CORNER_RADIUS
    name: str = ""
    smooth_corners: bool = True
    _corners: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        try:
            v = np.array(self.vertices, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"Terrain.vertices must be an array of (x, z) pairs, got {self.vertices!r}") from None
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2:
            raise ValueError(f"Terrain.vertices must have shape (K + 1, 2) with K >= 1, got shape {v.shape}")
        bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
        if len(bad):
            raise ValueError(f"Terrain.vertices[{bad[0]}] must be finite, got {v[bad[0]].tolist()}")
        big = np.flatnonzero(np.abs(v).max(axis=1) > MAX_COORD)
        if len(big):
            raise ValueError(
                f"Terrain.vertices[{big[0]}] must lie in [-{MAX_COORD:g}, {MAX_COORD:g}] m, got {v[big[0]].tolist()}"
            )
        dx = np.diff(v[:, 0])
        back = np.flatnonzero(dx < 0.0)
        if len(back):
            i = back[0] + 1
            raise ValueError(
                f"Terrain.vertices[{i}]: x must never decrease along the profile (backwards profile), got "
                f"x={v[i, 0]:g} after x={v[i - 1, 0]:g}"
            )
        seg = np.diff(v, axis=0)
        zero = np.flatnonzero(np.hypot(seg[:, 0], seg[:, 1]) < 1e-9)
        if len(zero):
            raise ValueError(f"Terrain.vertices[{zero[0] + 1}]: zero-length segment (repeated vertex)")
        for i in range(len(seg) - 1):
            if seg[i, 0] == 0.0 and seg[i + 1, 0] == 0.0 and seg[i, 1] * seg[i + 1, 1] < 0.0:
                raise ValueError(
                    f"Terrain.vertices[{i + 1}]: the profile is self-intersecting (it folds back on itself along "
                    f"the vertical x={v[i, 0]:g})"
                )
        if not isinstance(self.surfaces, (tuple, list)) or len(self.surfaces) != len(seg):
            n = len(self.surfaces) if isinstance(self.surfaces, (tuple, list)) else type(self.surfaces).__name__
            raise ValueError(f"Terrain.surfaces must hold one Surface per segment ({len(seg)}), got {n}")
        for i, s in enumerate(self.surfaces):
            if not isinstance(s, Surface):
                raise ValueError(f"Terrain.surfaces[{i}] must be a Surface, got {s!r}")
        check_range("Terrain.corner_radius", self.corner_radius, 0.0, 0.05)
        if not isinstance(self.smooth_corners, (bool, np.bool_)):
            raise ValueError(f"Terrain.smooth_corners must be True or False, got {self.smooth_corners!r}")
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "surfaces", tuple(self.surfaces))
        object.__setattr__(self, "_corners", _corner_rows(_extended(v), self.corner_radius, bool(self.smooth_corners)))

    # ------------------------------------------------------------------------------------------ geometry
    @property
    def n_segments(self) -> int:
        return len(self.surfaces)

    @property
    def corners(self) -> np.ndarray:
        """(C, COR_COLS) the convex corners (rounding arcs), in profile order; segment ids count the extension
        before the first vertex as segment 0."""
        return self._corners

    def height(self, x: np.ndarray | float) -> np.ndarray:
        """Terrain height at ``x`` (at a vertical face: the height just beyond it), flat beyond the ends."""
        v = self.vertices
        xs = np.asarray(x, dtype=float)
        i = np.clip(np.searchsorted(v[:, 0], xs, side="right") - 1, 0, len(v) - 2)
        a, b = v[i], v[i + 1]
        span = b[..., 0] - a[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(span > 0.0, (xs - a[..., 0]) / span, 1.0)
        z = a[..., 1] + np.clip(f, 0.0, 1.0) * (b[..., 1] - a[..., 1])
        return np.where(xs < v[0, 0], v[0, 1], np.where(xs >= v[-1, 0], v[-1, 1], z))

    def segment_rows(self) -> np.ndarray:
        """(K + 2, SEG_COLS) packed segments, flat extensions included (see ``pack_terrains``)."""
        return _segment_rows(self)

    def query(self, px: np.ndarray | float, pz: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """NumPy reference of the point query (every segment, no spatial index): depth [m] (positive inside,
        0 where there is no contact), outward normal (nx, nz), segment id (-1: no contact), mu_s, mu_d, p."""
        return query_reference(self.segment_rows(), self.corners, px, pz)


def _extended(v: np.ndarray) -> np.ndarray:
    """Vertices with the flat extensions before the first and after the last vertex."""
    return np.concatenate([[[v[0, 0] - EXTENSION, v[0, 1]]], v, [[v[-1, 0] + EXTENSION, v[-1, 1]]]])


def _corner_rows(ve: np.ndarray, radius: float, smooth: bool = True) -> np.ndarray:
    """Rounding arcs of the convex corners of the extended profile ``ve`` (``K_SMK`` -1: the v0 rules)."""
    rows = []
    d = np.diff(ve, axis=0)
    lengths = np.hypot(d[:, 0], d[:, 1])
    t = d / lengths[:, None]
    for i in range(1, len(ve) - 1):
        ta, tb = t[i - 1], t[i]
        cross = ta[0] * tb[1] - ta[1] * tb[0]
        if cross >= -1e-12:  # straight or concave (counter-clockwise turn): nothing to round
            continue
        phi = math.atan2(-cross, float(ta @ tb))
        na, nb = np.array([-ta[1], ta[0]]), np.array([-tb[1], tb[0]])
        half = math.tan(0.5 * phi)
        rho = min(radius, 0.5 * min(lengths[i - 1], lengths[i]) / half) if half > 0 else 0.0
        bis = na + nb
        bis /= np.hypot(*bis)
        centre = ve[i] - bis * (rho / math.cos(0.5 * phi))
        k = CORNER_BAND * 4.0 * rho * (1.0 - math.cos(0.5 * phi)) if smooth else -1.0
        rows.append([*centre, rho, *ve[i], *na, *nb, phi, k, i - 1, i])
    return np.array(rows, dtype=float).reshape(-1, COR_COLS)


def _segment_rows(terrain: Terrain) -> np.ndarray:
    ve = _extended(terrain.vertices)
    surf = (terrain.surfaces[0], *terrain.surfaces, terrain.surfaces[-1])
    rows = np.zeros((len(ve) - 1, SEG_COLS))
    for s in range(len(ve) - 1):
        (ax, az), (bx, bz) = ve[s], ve[s + 1]
        ln = math.hypot(bx - ax, bz - az)
        tx, tz = (bx - ax) / ln, (bz - az) / ln
        xip = 1.0 if terrain.smooth_corners else 0.0
        rows[s] = [ax, az, bx, bz, tx, tz, -tz, tx, ln, surf[s].mu_s, surf[s].mu_d, surf[s].p, -1.0, -1.0, xip]
    for c, row in enumerate(terrain.corners):
        rows[int(row[K_SA]), S_CB] = c
        rows[int(row[K_SB]), S_CA] = c
    return rows


# ---------------------------------------------------------------------------------------------------------------
# Builders
# ---------------------------------------------------------------------------------------------------------------


class _Profile:
    """Incremental profile: ``to(x, z, friction)`` appends a segment ending at ``(x, z)``."""

    def __init__(self, x: float, z: float, law: ContactLaw | None) -> None:
        self.v = [(float(x), float(z))]
        self.s: list[Surface] = []
        self.law = law

    def to(self, x: float, z: float, friction: Friction | tuple[float, float]) -> _Profile:
        ax, az = self.v[-1]
        if (x, z) != (ax, az):
            self.v.append((float(x), float(z)))
            self.s.append(Surface.of(friction, _is_wall(ax, az, x, z), self.law))
        return self

    def build(self, name: str, corner_radius: float, smooth_corners: bool = True) -> Terrain:
        return Terrain(np.array(self.v), tuple(self.s), corner_radius=corner_radius, name=name,
                       smooth_corners=smooth_corners)  # fmt: skip


def _start(x: float, law: ContactLaw | None) -> _Profile:
    """A profile on the ground z = 0 from ``x`` - 1 m (the extension continues it backwards)."""
    return _Profile(x - 1.0, 0.0, law)


def flat(friction: Friction | tuple[float, float] = TILE, *, corner_radius: float = DEFAULT_CORNER_RADIUS,
         law: ContactLaw | None = None, smooth_corners: bool = True) -> Terrain:  # fmt: skip
    """Flat ground z = 0 everywhere."""
    return _Profile(-1.0, 0.0, law).to(1.0, 0.0, friction).build("flat", corner_radius, smooth_corners)


def step_up(x: float, height: float, *, ground: Friction | tuple[float, float] = TILE,
            step: Friction | tuple[float, float] = CONCRETE, corner_radius: float = DEFAULT_CORNER_RADIUS,
            law: ContactLaw | None = None, smooth_corners: bool = True) -> Terrain:  # fmt: skip
    """Ground z = 0, then a step of ``height`` [m] (in (0, 1]) whose vertical face is at ``x`` [m]: the paper's
    scenario (tile ground, concrete step)."""
    x = check_range("step_up x", x, -MAX_COORD + 2, MAX_COORD - 2)
    h = check_range("step_up height (rise)", height, 0.0, 1.0, low_open=True)
    p = _start(x, law).to(x, 0.0, ground).to(x, h, step).to(x + 1.0, h, step)
    return p.build("step_up", corner_radius, smooth_corners)


def step_down(x: float, depth: float, *, upper: Friction | tuple[float, float] = TILE,
              lower: Friction | tuple[float, float] = TILE, corner_radius: float = DEFAULT_CORNER_RADIUS,
              law: ContactLaw | None = None) -> Terrain:  # fmt: skip
    """Ground z = 0, then a drop of ``depth`` [m] (in (0, 1]) at ``x``: the lower level is z = -depth."""
    x = check_range("step_down x", x, -MAX_COORD + 2, MAX_COORD - 2)
    d = check_range("step_down depth", depth, 0.0, 1.0, low_open=True)
    p = _start(x, law).to(x, 0.0, upper).to(x, -d, upper).to(x + 1.0, -d, lower)
    return p.build("step_down", corner_radius)


def stairs(x: float, n: int, rise: float, run: float, *, ground: Friction | tuple[float, float] = TILE,
           step: Friction | tuple[float, float] = CONCRETE, corner_radius: float = DEFAULT_CORNER_RADIUS,
           law: ContactLaw | None = None) -> Terrain:  # fmt: skip
    """A flight of ``n`` steps up (first face at ``x``), each ``rise`` high (in (0, 0.5] m) with treads ``run``
    deep (in (0, 5] m); the top landing continues flat."""
    x = check_range("stairs x", x, -MAX_COORD + 2, MAX_COORD - 200)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 100:
        raise ValueError(f"stairs n must be an int in [1, 100], got {n!r}")
    rise = check_range("stairs rise", rise, 0.0, 0.5, low_open=True)
    run = check_range("stairs run", run, 0.0, 5.0, low_open=True)
    p = _start(x, law).to(x, 0.0, ground)
    for i in range(n):
        p.to(x + i * run, (i + 1) * rise, step).to(x + (i + 1) * run, (i + 1) * rise, step)
    return p.build("stairs", corner_radius)


def slope(x: float, angle: float, length: float, *, ground: Friction | tuple[float, float] = TILE,
          surface: Friction | tuple[float, float] = TILE, corner_radius: float = DEFAULT_CORNER_RADIUS,
          law: ContactLaw | None = None) -> Terrain:  # fmt: skip
    """Ground z = 0, then from ``x`` a ramp of ``angle`` [rad] (in [-80, 80] deg; positive rises) and ``length``
    [m] along the slope (in (0, 100]), then flat again at the ramp's end height."""
    x = check_range("slope x", x, -MAX_COORD + 2, MAX_COORD - 110)
    a = check_range("slope angle", angle, -math.radians(80.0), math.radians(80.0))
    ln = check_range("slope length", length, 0.0, 100.0, low_open=True)
    xe, ze = x + ln * math.cos(a), ln * math.sin(a)
    return _start(x, law).to(x, 0.0, ground).to(xe, ze, surface).to(xe + 1.0, ze, ground).build("slope", corner_radius)


def ditch(x: float, width: float, depth: float, *, ground: Friction | tuple[float, float] = TILE,
          corner_radius: float = DEFAULT_CORNER_RADIUS, law: ContactLaw | None = None) -> Terrain:  # fmt: skip
    """Ground z = 0 with a ditch ``width`` wide (in (0, 5] m) and ``depth`` deep (in (0, 1] m) starting at ``x``."""
    x = check_range("ditch x", x, -MAX_COORD + 2, MAX_COORD - 10)
    w = check_range("ditch width", width, 0.0, 5.0, low_open=True)
    d = check_range("ditch depth", depth, 0.0, 1.0, low_open=True)
    p = _start(x, law).to(x, 0.0, ground).to(x, -d, ground).to(x + w, -d, ground).to(x + w, 0.0, ground)
    return p.to(x + w + 1.0, 0.0, ground).build("ditch", corner_radius)


def friction_patch(x: float, length: float, friction: Friction | tuple[float, float], *,
                   ground: Friction | tuple[float, float] = TILE, corner_radius: float = DEFAULT_CORNER_RADIUS,
                   law: ContactLaw | None = None) -> Terrain:  # fmt: skip
    """Flat ground with a patch of ``friction`` from ``x`` over ``length`` [m] (in (0, 100])."""
    x = check_range("friction_patch x", x, -MAX_COORD + 2, MAX_COORD - 110)
    ln = check_range("friction_patch length", length, 0.0, 100.0, low_open=True)
    p = _start(x, law).to(x, 0.0, ground).to(x + ln, 0.0, friction).to(x + ln + 1.0, 0.0, ground)
    return p.build("friction_patch", corner_radius)


#: Procedural course: feature magnitudes at difficulty 0 and 1 (open: 0 is an easy course for the 160 mm
#: crawler, 1 its limits: the 163 mm static step limit, 30 deg slopes (tile holds up to atan 0.6 = 31 deg)).
COURSE_RANGES = {
    "step_up": (0.02, 0.16),  # rise [m]
    "step_down": (0.02, 0.20),  # drop [m]
    "slope": (math.radians(5.0), math.radians(30.0)),  # angle [rad]
    "ditch_width": (0.05, 0.30),  # [m]
    "ditch_depth": (0.02, 0.15),  # [m]
    "patch_mu_d": (0.5, 0.25),  # dynamic friction of a slippery patch (mu_s = 1.2 mu_d)
}
COURSE_FEATURES = ("step_up", "step_down", "slope_up", "slope_down", "ditch", "patch")


def procedural_course(seed: int, difficulty: float, length: float = 8.0, *, start: float = 1.0,
                      corner_radius: float = DEFAULT_CORNER_RADIUS,
                      law: ContactLaw | None = None) -> Terrain:  # fmt: skip
    """A seeded random course: flat from x = ``-1`` to ``start`` [m], then features drawn uniformly from
    ``COURSE_FEATURES`` with flat gaps of 0.4-1.2 m, until ``length`` [m] of course; magnitudes scale linearly with
    ``difficulty`` in [0, 1] between the ``COURSE_RANGES`` bounds (each drawn in [0.5, 1] of the level's value).
    The same ``seed`` and ``difficulty`` give the same course."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"procedural_course seed must be an int >= 0, got {seed!r}")
    d = check_range("procedural_course difficulty", difficulty, 0.0, 1.0)
    total = check_range("procedural_course length", length, 1.0, 500.0)
    start = check_range("procedural_course start", start, -1.0, 100.0, low_open=True)
    rng = np.random.default_rng(int(seed))

    def level(key: str) -> float:
        lo, hi = COURSE_RANGES[key]
        return (lo + d * (hi - lo)) * rng.uniform(0.5, 1.0)

    p = _Profile(-1.0, 0.0, law).to(start, 0.0, TILE)
    x, z = start, 0.0
    while x < start + total:
        kind = COURSE_FEATURES[int(rng.integers(len(COURSE_FEATURES)))]
        if kind == "step_up":
            z += level("step_up")
            p.to(x, z, CONCRETE)
        elif kind == "step_down":
            z -= level("step_down")
            p.to(x, z, CONCRETE)
        elif kind in ("slope_up", "slope_down"):
            a = level("slope") * (1.0 if kind == "slope_up" else -1.0)
            run = rng.uniform(0.5, 1.5)
            x, z = x + run * math.cos(a), z + run * math.sin(a)
            p.to(x, z, TILE)
        elif kind == "ditch":
            w, dd = level("ditch_width"), level("ditch_depth")
            p.to(x, z - dd, TILE).to(x + w, z - dd, TILE).to(x + w, z, TILE)
            x += w
        else:
            mu = level("patch_mu_d")
            run = rng.uniform(0.5, 1.5)
            x += run
            p.to(x, z, (1.2 * mu, mu))
        x += rng.uniform(0.4, 1.2)
        p.to(x, z, TILE)
    return p.build(f"course(seed={int(seed)}, difficulty={d:g})", corner_radius)


# ---------------------------------------------------------------------------------------------------------------
# Batch packing
# ---------------------------------------------------------------------------------------------------------------


@dataclass
class TerrainBatch:
    """Padded arrays of one terrain per crawler (see the module docstring)."""

    segs: np.ndarray  # (B, S, SEG_COLS)
    nseg: np.ndarray  # (B,) int64
    corners: np.ndarray  # (B, C, COR_COLS)
    ncor: np.ndarray  # (B,) int64
    cells: np.ndarray  # (B, M) int64: first segment reaching each cell
    ncell: np.ndarray  # (B,) int64
    x0: np.ndarray  # (B,) x of cell 0 [m]
    zrange: np.ndarray  # (B, 2) lowest and highest vertex height [m] (the fall a crawler can make)


def _cell_row(rows: np.ndarray, x0: float, m: int) -> np.ndarray:
    starts = x0 + CELL_WIDTH * np.arange(m)
    # first segment with bx >= cell start (x monotone: bx is sorted)
    return np.searchsorted(rows[:, S_BX], starts, side="left").clip(0, len(rows) - 1)


def pack_terrains(terrains: Sequence[Terrain], min_segments: int = 0, min_corners: int = 0,
                  min_cells: int = 0) -> TerrainBatch:  # fmt: skip
    """Pack one terrain per crawler into padded arrays (capacities at least the ``min_*`` values)."""
    rows = [t.segment_rows() for t in terrains]
    cors = [t.corners for t in terrains]
    x0 = np.array([t.vertices[0, 0] for t in terrains])
    ncell = np.array([int(math.ceil((t.vertices[-1, 0] - t.vertices[0, 0]) / CELL_WIDTH)) + 1 for t in terrains])
    b = len(terrains)
    s_max = max(min_segments, max(len(r) for r in rows))
    c_max = max(min_corners, 1, max(len(c) for c in cors))
    m_max = max(min_cells, int(ncell.max()))
    out = TerrainBatch(
        segs=np.zeros((b, s_max, SEG_COLS)),
        nseg=np.array([len(r) for r in rows], dtype=np.int64),
        corners=np.zeros((b, c_max, COR_COLS)),
        ncor=np.array([len(c) for c in cors], dtype=np.int64),
        cells=np.zeros((b, m_max), dtype=np.int64),
        ncell=ncell.astype(np.int64),
        x0=x0,
        zrange=np.array([[t.vertices[:, 1].min(), t.vertices[:, 1].max()] for t in terrains]).reshape(b, 2),
    )
    for i in range(b):
        out.segs[i, : len(rows[i])] = rows[i]
        out.corners[i, : len(cors[i])] = cors[i]
        out.cells[i, : ncell[i]] = _cell_row(rows[i], x0[i], int(ncell[i]))
    return out


def pack_steps(step_x: np.ndarray, step_height: np.ndarray, ground: np.ndarray, step: np.ndarray, law: ContactLaw,
               corner_radius: float, smooth_corners: bool = True) -> TerrainBatch:  # fmt: skip
    """``pack_terrains`` of ``step_up(x, h, ground=..., step=...)`` per entry (``flat(ground)`` where h = 0), built
    compiled for the resets of the step task (bitwise the same arrays; ~1000x faster than the builders).

    ``ground``, ``step``: (K, 2) friction pairs (mu_s, mu_d), already validated."""
    sx = np.ascontiguousarray(step_x, dtype=float).reshape(-1)
    sh = np.ascontiguousarray(step_height, dtype=float).reshape(-1)
    segs, corners, ncell, x0, cells, zrange = _pack_steps(
        sx, sh, np.ascontiguousarray(ground, dtype=float), np.ascontiguousarray(step, dtype=float),
        float(law.p_ground), float(law.p_wall), float(corner_radius), bool(smooth_corners), _BISECTOR[0], _BISECTOR[1],
    )  # fmt: skip
    up = sh > 0.0
    return TerrainBatch(segs=segs, nseg=np.where(up, 5, 3).astype(np.int64), corners=corners, ncor=up.astype(np.int64),
                        cells=cells, ncell=ncell, x0=x0, zrange=zrange)  # fmt: skip


# The bisector of the step edge's 90 deg corner (face normal (-1, 0), top normal (0, 1)), normalized as
# ``_corner_rows`` does it (NumPy's hypot).
_BISECTOR = np.array([-1.0, 1.0])
_BISECTOR /= np.hypot(*_BISECTOR)


@nb.njit(cache=True, error_model="numpy")
def _pack_steps(sx, sh, ground, step, p_ground, p_wall, corner_radius, smooth, bis_x, bis_z):
    """The arrays of ``pack_steps``: per entry the extended profile's vertices, step (x - 1 - EXT, 0), (x - 1, 0),
    (x, 0), (x, h), (x + 1, h), (x + 1 + EXT, h); flat (-1 - EXT, 0), (-1, 0), (1, 0), (1 + EXT, 0), exactly as the
    builders write them, and each value computed by the same operations as the builders (bitwise the same)."""
    k = sx.shape[0]
    segs = np.zeros((k, 5, SEG_COLS))
    corners = np.zeros((k, 1, COR_COLS))
    ncell = np.empty(k, np.int64)
    x0 = np.empty(k)
    zrange = np.zeros((k, 2))
    vx = np.empty(6)
    vz = np.empty(6)
    phi = RIGHT_ANGLE
    half = math.tan(0.5 * phi)
    cphi = math.cos(0.5 * phi)
    for e in range(k):
        x, h = sx[e], sh[e]
        up = h > 0.0
        xa, xe = x - 1.0, x + 1.0
        if up:
            vx[0], vx[1], vx[2], vx[3], vx[4], vx[5] = xa - EXTENSION, xa, x, x, xe, xe + EXTENSION
            vz[0], vz[1], vz[2], vz[3], vz[4], vz[5] = 0 * h, 0 * h, 0 * h, h, h, h
        nseg = 5 if up else 3
        if not up:
            vx[0], vx[1], vx[2], vx[3] = -1.0 - EXTENSION, -1.0, 1.0, 1.0 + EXTENSION
            vz[:] = 0.0
        sr = segs[e]
        for j in range(nseg):
            ax, az, bx, bz = vx[j], vz[j], vx[j + 1], vz[j + 1]
            ln = np.hypot(bx - ax, bz - az)
            tx, tz = (bx - ax) / ln, (bz - az) / ln
            sr[j, S_AX], sr[j, S_AZ], sr[j, S_BX], sr[j, S_BZ] = ax, az, bx, bz
            sr[j, S_TX], sr[j, S_TZ], sr[j, S_NX], sr[j, S_NZ], sr[j, S_LEN] = tx, tz, -tz, tx, ln
            # Surfaces: ground, ground, face (wall), top, top for a step; ground thrice for flat ground.
            fr = ground[e] if j < 2 or not up else step[e]
            sr[j, S_MUS], sr[j, S_MUD] = fr[0], fr[1]
            sr[j, S_P] = p_wall if (up and j == 2) else p_ground
            sr[j, S_CA] = sr[j, S_CB] = -1.0
            sr[j, S_XIP] = 1.0 if smooth else 0.0
        if up:
            # The step edge: the 90 deg convex corner between face (segment 2) and top (segment 3), as
            # ``_corner_rows``.
            rho = min(corner_radius, 0.5 * min(sr[2, S_LEN], sr[3, S_LEN]) / half)
            t = rho / cphi
            c = corners[e, 0]
            c[K_CX], c[K_CZ], c[K_R] = x - bis_x * t, h - bis_z * t, rho
            c[K_VX], c[K_VZ] = x, h
            c[K_NAX], c[K_NAZ], c[K_NBX], c[K_NBZ] = -1.0, 0.0, -0.0, 1.0
            c[K_PHI] = phi
            c[K_SMK] = CORNER_BAND * 4.0 * rho * (1.0 - cphi) if smooth else -1.0
            c[K_SA], c[K_SB] = 2.0, 3.0
            sr[2, S_CB] = 0.0
            sr[3, S_CA] = 0.0
        x0[e] = xa if up else -1.0
        last = xe if up else 1.0
        ncell[e] = int(np.ceil((last - x0[e]) / CELL_WIDTH)) + 1
        zrange[e, 1] = max(h, 0.0)
    m = 0
    for e in range(k):
        m = max(m, ncell[e])
    # cells[e, c]: the first segment whose end is not before the cell's start (searchsorted(bx, start, "left")).
    cells = np.zeros((k, m), np.int64)
    for e in range(k):
        nseg = 5 if sh[e] > 0.0 else 3
        for c in range(ncell[e]):
            start = x0[e] + CELL_WIDTH * c
            n = 0
            for j in range(nseg):
                if segs[e, j, S_BX] < start:
                    n += 1
            cells[e, c] = min(n, nseg - 1)
    return segs, corners, ncell, x0, cells, zrange


# ---------------------------------------------------------------------------------------------------------------
# Compiled query (used by the kernel) and its NumPy reference
# ---------------------------------------------------------------------------------------------------------------


@nb.njit(cache=True, inline="always")
def segment_window(cells, ncell: int, x0: float, nseg: int, segs, xa: float, xb: float):
    """[lo, hi): the contiguous range of segments that overlap [xa, xb] (one cell-table lookup)."""
    c = int(math.floor((xa - x0) / CELL_WIDTH))
    if c < 0:
        lo = 0
    elif c >= ncell:
        lo = cells[ncell - 1]
    else:
        lo = cells[c]
    while lo < nseg - 1 and segs[lo, S_BX] < xa:
        lo += 1
    hi = lo + 1
    while hi < nseg and segs[hi, S_AX] <= xb:
        hi += 1
    return lo, hi


@nb.njit(cache=True, inline="always")
def window_top(segs, lo: int, hi: int) -> float:
    """The highest vertex of segments [lo, hi)."""
    top = -1e300
    for s in range(lo, hi):
        su = nb.uint64(s)  # unsigned: no negative-index wrap-around code (lo >= 0)
        top = max(top, segs[su, S_AZ], segs[su, S_BZ])
    return top


@nb.njit(cache=True, inline="always")
def level_interior(d: float, px: float, ax: float, bx: float) -> bool:
    """A point at depth ``d`` below a plain level segment [ax, bx) (``plain_level_at``) at ``px`` is strictly
    nearer to its interior than to any other feature (they all lie beyond x = ax or x = bx; the margin is far above
    the rounding of the squared distances ``point_query`` compares)."""
    return d * (1.0 + 1e-9) + 1e-9 < min(px - ax, bx - px)


@nb.njit(cache=True, inline="always")
def level_shortcut(px: float, pz: float, ax: float, bx: float, az: float) -> float:
    """``point_query``'s answer for a point over a plain level segment [ax, bx) at height ``az``
    (``plain_level_at``), without its search: 0.0 if the point is free (on or above it), its depth ``az - pz`` if
    ``level_interior`` holds (normal, segment and surface then are that segment's), -1.0 where the full query is
    needed (not over it, or near enough to its ends for another feature to be nearer)."""
    if ax <= px < bx:
        if pz >= az:
            return 0.0
        d = az - pz
        if level_interior(d, px, ax, bx):
            return d
    return -1.0


@nb.njit(cache=True, inline="always")
def segment_at(segs, lo: int, hi: int, x: float) -> int:
    """The segment of [lo, hi) over ``x`` (``ax <= x < bx``: the one ``point_query`` tests a point at ``x``
    against; never a vertical face), else -1. A point over it and on or above its higher end is free."""
    for s in range(lo, hi):
        su = nb.uint64(s)
        if segs[su, S_AX] <= x < segs[su, S_BX]:
            return s
    return -1


@nb.njit(cache=True, inline="always")
def plain_level(segs, s: int) -> bool:
    """Whether segment ``s`` (>= 0) is plain level: rise exactly 0, normal exactly (+-0, 1), no convex corner at
    either end. Over it ``point_query`` answers by its level shortcut (depth ``az - pz`` where ``level_interior``,
    free above), so a caller that has found it once can answer the same for many points."""
    su = nb.uint64(s)
    return (segs[su, S_BZ] - segs[su, S_AZ] == 0.0 and segs[su, S_CA] < 0.0 and segs[su, S_CB] < 0.0
            and segs[su, S_NZ] == 1.0)  # fmt: skip


@nb.njit(cache=True, inline="always")
def plain_level_at(segs, lo: int, hi: int, x: float) -> int:
    """The segment of [lo, hi) over ``x`` if it is plain level (``plain_level``), else -1."""
    s = segment_at(segs, lo, hi, x)
    return s if s >= 0 and plain_level(segs, s) else -1


@nb.njit(cache=True, inline="always")
def point_query(px: float, pz: float, segs, cors, lo: int, hi: int, ztop: float = 1e300):
    """Depth (> 0: in contact), outward normal (nx, nz), segment id, mu_s, mu_d, p of the point (px, pz) against
    segments [lo, hi) of one terrain (see the module docstring); ``ztop``: their highest vertex (a point above it
    is free at once)."""
    if pz >= ztop:
        return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
    # Inside? The non-vertical segment over px gives the height there.
    inside = False
    for s in range(lo, hi):
        su = nb.uint64(s)  # unsigned: no negative-index wrap-around code (lo >= 0)
        ax = segs[su, S_AX]
        bx = segs[su, S_BX]
        if ax <= px < bx:
            az = segs[su, S_AZ]
            rise = segs[su, S_BZ] - az
            if rise == 0.0:
                # A level segment's height is az exactly ((px - ax) * 0 / (bx - ax) = 0): no division.
                if pz >= az:
                    return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
                # Its interior is strictly nearer than every other feature (they all lie beyond x = ax or x = bx;
                # the margin is far above the rounding of the squared distances compared below) and no convex corner
                # ends it: the general search below would find exactly this (depth |pz - az|, normal (-0, 1)).
                d = az - pz
                plain = segs[su, S_CA] < 0.0 and segs[su, S_CB] < 0.0 and segs[su, S_NZ] == 1.0
                if plain and level_interior(d, px, ax, bx):
                    return d, segs[su, S_NX], segs[su, S_NZ], s, segs[su, S_MUS], segs[su, S_MUD], segs[su, S_P]
                inside = True
            else:
                inside = pz < az + (px - ax) * rise / (bx - ax)
            break
    if not inside:
        return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
    # Nearest feature: a segment's interior (its normal) or a vertex (the direction to it: concave corners).
    # Squared distances are compared; the one square root is taken for the winner.
    best = 1e300
    bs = -1
    vx = vz = 0.0  # offset from the nearest vertex (if a vertex wins)
    vert = False
    for s in range(lo, hi):
        su = nb.uint64(s)
        dx = px - segs[su, S_AX]
        dz = pz - segs[su, S_AZ]
        t = dx * segs[su, S_TX] + dz * segs[su, S_TZ]
        if t <= 0.0:
            d2 = dx * dx + dz * dz
            if d2 < best:
                best, bs, vert, vx, vz = d2, s, True, dx, dz
        elif t >= segs[su, S_LEN]:
            ex = px - segs[su, S_BX]
            ez = pz - segs[su, S_BZ]
            d2 = ex * ex + ez * ez
            if d2 < best:
                best, bs, vert, vx, vz = d2, s, True, ex, ez
        else:
            d = dx * segs[su, S_NX] + dz * segs[su, S_NZ]
            d2 = d * d
            if d2 < best:
                best, bs, vert, vx = d2, s, False, d
    if vert:
        best = math.sqrt(best)
        bnx, bnz = (-vx / best, -vz / best) if best > 0.0 else (segs[bs, S_NX], segs[bs, S_NZ])
    else:
        best = abs(vx)
        bnx, bnz = segs[bs, S_NX], segs[bs, S_NZ]
    depth = best
    mus = segs[bs, S_MUS]
    mud = segs[bs, S_MUD]
    pexp = segs[bs, S_P]
    # Convex corner next to the nearest face: smooth minimum with the other face's depth.
    hb = 0.0
    ob = -1
    kk = 0.0
    for end in range(2):
        cid = int(segs[bs, S_CB]) if end == 1 else int(segs[bs, S_CA])
        if cid < 0:
            continue
        o = bs + 1 if end == 1 else bs - 1
        k = cors[cid, K_SMK]
        b_o = (segs[o, S_AX] - px) * segs[o, S_NX] + (segs[o, S_AZ] - pz) * segs[o, S_NZ]
        if k < 0.0:  # the v0 rules: the corner's rounding square belongs to its edge contact alone
            r = cors[cid, K_R]
            if depth < r and b_o < r:
                return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
            continue
        if k == 0.0:
            continue
        h = (k - abs(b_o - depth)) / k
        if h > hb:
            hb, ob = h, o
            kk = k
    if ob >= 0:
        w = 0.5 * hb
        depth = depth - 0.25 * kk * hb * hb
        nx = (1.0 - w) * bnx + w * segs[ob, S_NX]
        nz = (1.0 - w) * bnz + w * segs[ob, S_NZ]
        ln = math.sqrt(nx * nx + nz * nz)
        bnx, bnz = nx / ln, nz / ln
        mus = (1.0 - w) * mus + w * segs[ob, S_MUS]
        mud = (1.0 - w) * mud + w * segs[ob, S_MUD]
        pexp = (1.0 - w) * pexp + w * segs[ob, S_P]
    if depth <= 0.0:
        return 0.0, 0.0, 1.0, -1, 0.0, 0.0, 0.0
    return depth, bnx, bnz, bs, mus, mud, pexp


@nb.njit(cache=True, inline="always")
def corner_surface(cors, segs, cid: int, nx: float, nz: float):
    """mu_s, mu_d, p of corner ``cid`` for a contact with terrain normal (nx, nz): its two segments' surfaces, the
    second weighted by ``sin^2(pi/2 * angle / phi)`` (see the module docstring)."""
    phi = cors[cid, K_PHI]
    if phi == RIGHT_ANGLE:  # there sin^2(angle) = (n . n_b)^2: computed so, bitwise the calibrated step edge's n_z^2
        wb = nx * cors[cid, K_NBX] + nz * cors[cid, K_NBZ]
        wb = wb * wb
    else:
        nax, naz = cors[cid, K_NAX], cors[cid, K_NAZ]
        ang = math.atan2(nx * naz - nz * nax, nax * nx + naz * nz)  # clockwise angle from n_a
        sb = math.sin(0.5 * math.pi * ang / phi)
        wb = sb * sb
    sa, sbb = int(cors[cid, K_SA]), int(cors[cid, K_SB])
    mus = (1.0 - wb) * segs[sa, S_MUS] + wb * segs[sbb, S_MUS]
    mud = (1.0 - wb) * segs[sa, S_MUD] + wb * segs[sbb, S_MUD]
    pexp = (1.0 - wb) * segs[sa, S_P] + wb * segs[sbb, S_P]
    return mus, mud, pexp


@nb.njit(cache=True)
def query_batch(segs, nseg, cors, cells, ncell, x0, b, px, pz, window: float = 0.5):
    """The compiled point query for an array of points of crawler ``b`` (through the spatial index, each point
    with its own window of +/- ``window`` m): depth, nx, nz, seg, mu_s, mu_d, p arrays."""
    n = px.shape[0]
    out = np.zeros((n, 7))
    for i in range(n):
        lo, hi = segment_window(cells[b], ncell[b], x0[b], nseg[b], segs[b], px[i] - window, px[i] + window)
        top = window_top(segs[b], lo, hi)
        d, nx, nz, s, mus, mud, pe = point_query(px[i], pz[i], segs[b], cors[b], lo, hi, top)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5], out[i, 6] = d, nx, nz, s, mus, mud, pe
    return out


def query_reference(segs: np.ndarray, cors: np.ndarray, px, pz) -> tuple[np.ndarray, ...]:
    """NumPy reference of ``point_query`` over all segments (vectorised over points)."""
    px = np.atleast_1d(np.asarray(px, dtype=float))
    pz = np.atleast_1d(np.asarray(pz, dtype=float))
    shape = np.broadcast(px, pz).shape
    px, pz = np.broadcast_to(px, shape).ravel(), np.broadcast_to(pz, shape).ravel()
    ax, az, bx, bz = (segs[:, c][None] for c in (S_AX, S_AZ, S_BX, S_BZ))
    tx, tz, nx, nz, ln = (segs[:, c][None] for c in (S_TX, S_TZ, S_NX, S_NZ, S_LEN))
    x, z = px[:, None], pz[:, None]
    over = (ax <= x) & (x < bx)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(over, az + (x - ax) * (bz - az) / (bx - ax), np.inf)
    inside = (over & (z < h)).any(axis=1)
    dx, dz = x - ax, z - az
    t = dx * tx + dz * tz
    cx = np.where(t <= 0, ax, np.where(t >= ln, bx, x - (dx * nx + dz * nz) * nx))
    cz = np.where(t <= 0, az, np.where(t >= ln, bz, z - (dx * nx + dz * nz) * nz))
    dist = np.hypot(x - cx, z - cz)
    interior = (t > 0) & (t < ln)
    dist = np.where(interior, np.abs(dx * nx + dz * nz), dist)
    bs = np.argmin(dist, axis=1)
    r = np.arange(len(px))
    depth = dist[r, bs]
    with np.errstate(divide="ignore", invalid="ignore"):
        vnx = np.where(depth > 0, (cx[r, bs] - px) / depth, segs[bs, S_NX])
        vnz = np.where(depth > 0, (cz[r, bs] - pz) / depth, segs[bs, S_NZ])
    onx = np.where(interior[r, bs], segs[bs, S_NX], vnx)
    onz = np.where(interior[r, bs], segs[bs, S_NZ], vnz)
    mus, mud, pe = segs[bs, S_MUS].copy(), segs[bs, S_MUD].copy(), segs[bs, S_P].copy()
    hb = np.zeros(len(px))
    ob = np.full(len(px), -1)
    kk = np.zeros(len(px))
    exempt = np.zeros(len(px), dtype=bool)
    for col, step in ((S_CA, -1), (S_CB, 1)):
        cid = segs[bs, col].astype(int)
        ok = cid >= 0
        o = np.clip(bs + step, 0, len(segs) - 1)
        k = np.where(ok, cors[np.clip(cid, 0, max(len(cors) - 1, 0))][:, K_SMK] if len(cors) else 0.0, 0.0)
        b_o = (segs[o, S_AX] - px) * segs[o, S_NX] + (segs[o, S_AZ] - pz) * segs[o, S_NZ]
        r = np.where(ok, cors[np.clip(cid, 0, max(len(cors) - 1, 0))][:, K_R] if len(cors) else 0.0, 0.0)
        exempt |= ok & (k < 0) & (depth < r) & (b_o < r)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.where(ok & (k > 0), (k - np.abs(b_o - depth)) / k, 0.0)
        take = h > hb
        hb, ob, kk = np.where(take, h, hb), np.where(take, o, ob), np.where(take, k, kk)
    w = 0.5 * hb
    o = np.clip(ob, 0, len(segs) - 1)
    has = ob >= 0
    depth = np.where(has, depth - 0.25 * kk * hb * hb, depth)
    bnx = np.where(has, (1 - w) * onx + w * segs[o, S_NX], onx)
    bnz = np.where(has, (1 - w) * onz + w * segs[o, S_NZ], onz)
    nrm = np.hypot(bnx, bnz)
    bnx, bnz = bnx / nrm, bnz / nrm
    mus = np.where(has, (1 - w) * mus + w * segs[o, S_MUS], mus)
    mud = np.where(has, (1 - w) * mud + w * segs[o, S_MUD], mud)
    pe = np.where(has, (1 - w) * pe + w * segs[o, S_P], pe)
    contact = inside & (depth > 0) & ~exempt
    res = (
        np.where(contact, depth, 0.0),
        np.where(contact, bnx, 0.0),
        np.where(contact, bnz, 1.0),
        np.where(contact, bs, -1),
        np.where(contact, mus, 0.0),
        np.where(contact, mud, 0.0),
        np.where(contact, pe, 0.0),
    )
    return tuple(a.reshape(shape) for a in res)


def corners_near(terrain_batch: TerrainBatch, b: int, x: float, z: float, reach: float) -> np.ndarray:
    """Ids of crawler ``b``'s convex corners whose rounding circle comes within ``reach`` of (x, z)."""
    c = terrain_batch.corners[b, : terrain_batch.ncor[b]]
    d = np.hypot(c[:, K_CX] - x, c[:, K_CZ] - z)
    return np.flatnonzero(d < reach + c[:, K_R])
