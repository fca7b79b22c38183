"""Terrain as data: a 2-D profile of straight segments, solid below, each segment with its own surface; and the
builders of the usual profiles (flat ground, steps, stairs, slopes, ditches, friction patches, procedural courses).

A ``Terrain`` is a polyline of vertices ``(x, z)`` whose ``x`` never decreases (vertical faces allowed), with the
solid below it. Beyond its first and last vertex it continues flat at the end heights, with the end segments'
surfaces. Each segment carries a ``Surface``: its friction pair and its damping exponent ``p`` (Table 2: 0.5 for
horizontal, ground-like surfaces, 1.5 for the wall; by default a segment steeper than 45 deg is wall-like).

Convex corners (where the profile turns clockwise, e.g. a step's edge) are rounded with ``corner_radius`` (what
``ContactLaw.corner_radius`` stands for at the step edge): an arc of that radius tangent to both segments, smaller
where a segment is too short to hold it (at most half of each adjacent segment is used, as the step edge of height
``h`` has ``min(radius, h / 2)``).

How the belt meets a terrain (point and corner queries): ``terrain_query``. How terrains are packed for the kernel,
one per crawler: ``terrain_batch``, whose packing functions and the segment columns the env layer reads are
re-exported here (``terrain.pack_terrains``, ``terrain.TerrainBatch``, ``terrain.S_AX``, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .parameters import CONCRETE, CONTACT_RANGES, TILE, ContactLaw, Friction, check_range, check_spec
from .terrain_batch import CELL_WIDTH as CELL_WIDTH
from .terrain_batch import S_AX as S_AX
from .terrain_batch import S_AZ as S_AZ
from .terrain_batch import S_BX as S_BX
from .terrain_batch import S_BZ as S_BZ
from .terrain_batch import TerrainBatch as TerrainBatch
from .terrain_batch import corner_rows, extended_vertices, segment_rows
from .terrain_batch import pack_steps as pack_steps
from .terrain_batch import pack_terrains as pack_terrains
from .terrain_query import query_reference

#: Default corner radius [m]: the contact law's (one home: ``ContactLaw.corner_radius``).
DEFAULT_CORNER_RADIUS = ContactLaw().corner_radius
#: Open: a segment steeper than this is wall-like (Table 2's p_wall), flatter ones ground-like (p_ground) [rad].
WALL_SLOPE = math.radians(45.0)
#: Largest allowed coordinate of a vertex [m] (inside the flat extensions).
MAX_COORD = 1.0e3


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
        check_spec("Surface.p", self.p, CONTACT_RANGES["p_ground"])  # as the law's exponents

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
        surfaces: K ``Surface`` rows, one per segment (``Surface.of`` builds them from friction pairs).
        corner_radius: rounding radius of convex corners [m], in [0, 0.05].
        name: a label for plots and logs.
        smooth_corners: the point query's smooth minimum at convex corners and the projection of a point contact's
            tangential displacement when its normal turns (``terrain_query``: no normal jump across a solid's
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
        check_spec("Terrain.corner_radius", self.corner_radius, CONTACT_RANGES["corner_radius"])
        if not isinstance(self.smooth_corners, (bool, np.bool_)):
            raise ValueError(f"Terrain.smooth_corners must be True or False, got {self.smooth_corners!r}")
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "surfaces", tuple(self.surfaces))
        object.__setattr__(
            self, "_corners", corner_rows(extended_vertices(v), self.corner_radius, bool(self.smooth_corners))
        )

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
        return segment_rows(self)

    def query(self, px: np.ndarray | float, pz: np.ndarray | float) -> tuple[np.ndarray, ...]:
        """NumPy reference of the point query (every segment, no spatial index): depth [m] (positive inside,
        0 where there is no contact), outward normal (nx, nz), segment id (-1: no contact), mu_s, mu_d, p."""
        return query_reference(self.segment_rows(), self.corners, px, pz)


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
        return Terrain(
            np.array(self.v), tuple(self.s), corner_radius=corner_radius, name=name, smooth_corners=smooth_corners
        )


def _start(x: float, law: ContactLaw | None) -> _Profile:
    """A profile on the ground z = 0 from ``x`` - 1 m (the extension continues it backwards)."""
    return _Profile(x - 1.0, 0.0, law)


def flat(
    friction: Friction | tuple[float, float] = TILE,
    *,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
    smooth_corners: bool = True,
) -> Terrain:
    """Flat ground z = 0 everywhere."""
    return _Profile(-1.0, 0.0, law).to(1.0, 0.0, friction).build("flat", corner_radius, smooth_corners)


def step_up(
    x: float,
    height: float,
    *,
    ground: Friction | tuple[float, float] = TILE,
    step: Friction | tuple[float, float] = CONCRETE,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
    smooth_corners: bool = True,
) -> Terrain:
    """Ground z = 0, then a step of ``height`` [m] (in (0, 1]) whose vertical face is at ``x`` [m]: the paper's
    scenario (tile ground, concrete step)."""
    x = check_range("step_up x", x, -MAX_COORD + 2, MAX_COORD - 2)
    h = check_range("step_up height (rise)", height, 0.0, 1.0, low_open=True)
    p = _start(x, law).to(x, 0.0, ground).to(x, h, step).to(x + 1.0, h, step)
    return p.build("step_up", corner_radius, smooth_corners)


def step_down(
    x: float,
    depth: float,
    *,
    upper: Friction | tuple[float, float] = TILE,
    lower: Friction | tuple[float, float] = TILE,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
) -> Terrain:
    """Ground z = 0, then a drop of ``depth`` [m] (in (0, 1]) at ``x``: the lower level is z = -depth."""
    x = check_range("step_down x", x, -MAX_COORD + 2, MAX_COORD - 2)
    d = check_range("step_down depth", depth, 0.0, 1.0, low_open=True)
    p = _start(x, law).to(x, 0.0, upper).to(x, -d, upper).to(x + 1.0, -d, lower)
    return p.build("step_down", corner_radius)


def stairs(
    x: float,
    n: int,
    rise: float,
    run: float,
    *,
    ground: Friction | tuple[float, float] = TILE,
    step: Friction | tuple[float, float] = CONCRETE,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
) -> Terrain:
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


def slope(
    x: float,
    angle: float,
    length: float,
    *,
    ground: Friction | tuple[float, float] = TILE,
    surface: Friction | tuple[float, float] = TILE,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
) -> Terrain:
    """Ground z = 0, then from ``x`` a ramp of ``angle`` [rad] (in [-80, 80] deg; positive rises) and ``length``
    [m] along the slope (in (0, 100]), then flat again at the ramp's end height."""
    x = check_range("slope x", x, -MAX_COORD + 2, MAX_COORD - 110)
    a = check_range("slope angle", angle, -math.radians(80.0), math.radians(80.0))
    ln = check_range("slope length", length, 0.0, 100.0, low_open=True)
    xe, ze = x + ln * math.cos(a), ln * math.sin(a)
    return _start(x, law).to(x, 0.0, ground).to(xe, ze, surface).to(xe + 1.0, ze, ground).build("slope", corner_radius)


def ditch(
    x: float,
    width: float,
    depth: float,
    *,
    ground: Friction | tuple[float, float] = TILE,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
) -> Terrain:
    """Ground z = 0 with a ditch ``width`` wide (in (0, 5] m) and ``depth`` deep (in (0, 1] m) starting at ``x``."""
    x = check_range("ditch x", x, -MAX_COORD + 2, MAX_COORD - 10)
    w = check_range("ditch width", width, 0.0, 5.0, low_open=True)
    d = check_range("ditch depth", depth, 0.0, 1.0, low_open=True)
    p = _start(x, law).to(x, 0.0, ground).to(x, -d, ground).to(x + w, -d, ground).to(x + w, 0.0, ground)
    return p.to(x + w + 1.0, 0.0, ground).build("ditch", corner_radius)


def friction_patch(
    x: float,
    length: float,
    friction: Friction | tuple[float, float],
    *,
    ground: Friction | tuple[float, float] = TILE,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
) -> Terrain:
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
#: The extended scale of ``CrawlerTerrain-v1`` (open: its top level passes what the planner climbs on one step, so a
#: course grades controllers instead of saturating): from ``COURSE_RANGES``' easy end to steps past the planner's
#: 200 mm single-step ceiling, drops of 0.35 m, 40 deg slopes (on concrete: tile holds only 31 deg), ditches wider
#: than half the 660 mm crawler and deeper than its wheels, patches as slippery as wet tile.
COURSE_RANGES_EXTENDED = {
    "step_up": (0.02, 0.24),  # rise [m]; drawn in [0.5, 1] of the level: 0.12-0.24 m at the top
    "step_down": (0.02, 0.35),  # drop [m]
    "slope": (math.radians(5.0), math.radians(40.0)),  # angle [rad]
    "ditch_width": (0.05, 0.45),  # [m]
    "ditch_depth": (0.02, 0.25),  # [m]
    "patch_mu_d": (0.5, 0.15),  # dynamic friction of a slippery patch (mu_s = 1.2 mu_d)
}
#: ``procedural_course``'s ``scale``: the magnitudes and the slopes' surface of each difficulty scale.
COURSE_SCALES: dict[str, tuple[dict[str, tuple[float, float]], Friction]] = {
    "standard": (COURSE_RANGES, TILE),
    "extended": (COURSE_RANGES_EXTENDED, CONCRETE),
}
COURSE_FEATURES = ("step_up", "step_down", "slope_up", "slope_down", "ditch", "patch")


def procedural_course(
    seed: int,
    difficulty: float,
    length: float = 8.0,
    *,
    start: float = 1.0,
    corner_radius: float = DEFAULT_CORNER_RADIUS,
    law: ContactLaw | None = None,
    scale: str = "standard",
) -> Terrain:
    """A seeded random course: flat from x = ``-1`` to ``start`` [m], then features drawn uniformly from
    ``COURSE_FEATURES`` with flat gaps of 0.4-1.2 m, until ``length`` [m] of course; magnitudes scale linearly with
    ``difficulty`` in [0, 1] between the bounds of ``scale`` (``COURSE_SCALES``: ``COURSE_RANGES`` or
    ``COURSE_RANGES_EXTENDED``; each drawn in [0.5, 1] of the level's value). The same ``seed``, ``difficulty`` and
    ``scale`` give the same course; the scales draw the same numbers, so a seed lays out the same features on both."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"procedural_course seed must be an int >= 0, got {seed!r}")
    if scale not in COURSE_SCALES:
        raise ValueError(f"procedural_course scale must be one of {list(COURSE_SCALES)}, got {scale!r}")
    ranges, slope_surface = COURSE_SCALES[scale]
    d = check_range("procedural_course difficulty", difficulty, 0.0, 1.0)
    total = check_range("procedural_course length", length, 1.0, 500.0)
    start = check_range("procedural_course start", start, -1.0, 100.0, low_open=True)
    rng = np.random.default_rng(int(seed))

    def level(key: str) -> float:
        lo, hi = ranges[key]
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
            p.to(x, z, slope_surface)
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
    name = f"course(seed={int(seed)}, difficulty={d:g}" + ("" if scale == "standard" else f", scale={scale}") + ")"
    return p.build(name, corner_radius)
