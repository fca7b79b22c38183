"""Every physical number of crawler_gym, in one place.

Values printed in the paper cite their table or equation; values the paper leaves open are chosen here, each
with a one-line reason. All dataclasses are frozen and validate themselves on construction: an invalid field
raises ``ValueError`` naming the field and its allowed range.

Source: "Fundamental Contact Dynamics Model of a Crawler-Type Vehicle Simulation" (single crawler, Hunt-Crossley
normal force, stick-spring / Coulomb tangential force, Tables 1-2, Eqs. 1-17).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields

import numpy as np

# ---------------------------------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------------------------------


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``float(value)`` or raise ``ValueError`` naming ``name`` and the allowed range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite and in {_interval(low, high, low_open, high_open)}, got {v!r}")
    if v < low or v > high or (low_open and v == low) or (high_open and v == high):
        raise ValueError(f"{name} must be in {_interval(low, high, low_open, high_open)}, got {v!r}")
    return v


def _interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    """The allowed range of ``check_range``'s messages, e.g. ``(0, 5]``: formatted only when one is raised (the
    check runs several times per env reset)."""
    return f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def _validate_all(obj: object, ranges: dict[str, tuple]) -> None:
    for f in fields(obj):  # type: ignore[arg-type]
        if f.name in ranges:
            spec = ranges[f.name]
            lo, hi = spec[0], spec[1]
            opts = spec[2] if len(spec) > 2 else {}
            check_range(f"{type(obj).__name__}.{f.name}", getattr(obj, f.name), lo, hi, **opts)


# ---------------------------------------------------------------------------------------------------------------
# Friction (Table 2)
# ---------------------------------------------------------------------------------------------------------------


#: Open: the largest friction coefficient accepted (a validation bound, not physics: rubber on dry surfaces stays
#: below ~1.5; higher values are allowed for studies, beyond 5 they are input errors).
MU_MAX = 5.0


@dataclass(frozen=True)
class Friction:
    """A Coulomb friction pair: static ``mu_s`` >= dynamic ``mu_d`` >= 0."""

    mu_s: float
    mu_d: float

    def __post_init__(self) -> None:
        name = type(self).__name__
        check_range(f"{name}.mu_s", self.mu_s, 0.0, MU_MAX)
        check_range(f"{name}.mu_d", self.mu_d, 0.0, MU_MAX)
        if self.mu_d > self.mu_s:
            raise ValueError(
                f"{name}.mu_d must be in [0, mu_s={self.mu_s:g}] (dynamic friction cannot exceed static), "
                f"got {self.mu_d:g}"
            )

    @classmethod
    def coerce(cls, value: Friction | tuple[float, float] | list[float], name: str = "friction") -> Friction:
        """Accept a ``Friction`` or a ``(mu_s, mu_d)`` pair; raise ``ValueError`` naming ``name`` otherwise."""
        if isinstance(value, Friction):
            return value
        try:
            mu_s, mu_d = (float(x) for x in value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a (mu_s, mu_d) pair, got {value!r}") from None
        try:
            return cls(mu_s, mu_d)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None


#: Allowed ranges (low, high[, options of ``check_range``]) of the ``ContactLaw`` fields: their one home, also used by
#: ``BatchSimulator.set_crawler``.
CONTACT_RANGES: dict[str, tuple] = {
    "k": (0.0, 1e9, {"low_open": True}),
    "b": (0.0, 1e9),
    "n": (1.0, 3.0),
    "p_ground": (0.0, 3.0),
    "p_wall": (0.0, 3.0),
    "corner_radius": (0.0, 0.05),
    "length_unit": (1e-4, 1.0),
}
#: Allowed ranges of the ``CrawlerGeometry`` fields (``cg_forward``: [0, wheelbase], checked per geometry).
GEOMETRY_RANGES: dict[str, tuple] = {
    "length": (0.05, 10.0),
    "width": (0.01, 10.0),
    "height": (0.01, 5.0),
    "mass": (0.0, 1e5, {"low_open": True}),
    "rear_radius": (0.0, 2.0, {"low_open": True}),
    "front_radius": (0.0, 2.0, {"low_open": True}),
    "front_raise": (-1.0, 1.0),
    "idler_radius": (0.0, 1.0),
    "idler_forward": (0.0, 10.0),
    "cg_up": (-1.0, 1.0),
}
#: Allowed range of ``CrawlerGeometry.inertia`` when given [kg m^2].
INERTIA_RANGE: tuple = (0.0, 1e6, {"low_open": True})
#: Allowed ranges of the ``MotorLimits`` fields.
MOTOR_RANGES: dict[str, tuple] = {
    "max_speed": (0.0, 20.0, {"low_open": True}),
    "max_accel": (0.0, 1000.0, {"low_open": True}),
}


def check_spec(name: str, value: float, spec: tuple) -> float:
    """``check_range`` with a range spec ``(low, high[, options])`` of the tables above."""
    return check_range(name, value, spec[0], spec[1], **(spec[2] if len(spec) > 2 else {}))


#: Table 2, "Concrete friction": the step the crawler climbs.
CONCRETE = Friction(mu_s=1.44, mu_d=1.2)
#: Table 2, "Initial contact surface friction": the plastic tile the crawler starts on (Sec. 3).
TILE = Friction(mu_s=0.6, mu_d=0.5)


# ---------------------------------------------------------------------------------------------------------------
# Contact law (Eqs. 5-7, Table 2)
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactLaw:
    """Hunt-Crossley normal law ``f_n = max(0, k d^n + b d^p d_dot)`` (Eq. 5) and the same law on the tangential
    deformation while sticking (Eq. 6), Coulomb slip at ``mu_d f_n`` otherwise (Eq. 7). Units: N, m, s.
    """

    k: float = 11_000.0  # Table 2: elastic coefficient [N/m^n]
    b: float = 15_000.0  # Table 2: damping coefficient [N s/m^(p+1)]
    n: float = 1.5  # Table 2: stiffness exponent
    p_ground: float = 0.5  # Table 2: damping exponent of horizontal surfaces (ground, step top)
    p_wall: float = 1.5  # Table 2: damping exponent of the wall (the step's vertical face)
    # Open: the concrete step edge is rounded with this radius so the normal turns smoothly from face to top
    # (a sharp corner makes the normal, and the tangential frame, jump by 90 degrees).
    corner_radius: float = 0.005
    # Open: the length unit in which Table 2's law is evaluated (the paper prints no units): metres, i.e. SI.
    # (0.01 reads d in cm: 1000x stiffer springs, 1e3-1e5x stronger dampers; docs/physics.md says why not.)
    length_unit: float = 1.0

    def __post_init__(self) -> None:
        _validate_all(self, CONTACT_RANGES)


# ---------------------------------------------------------------------------------------------------------------
# Crawler body and belt (Table 1 + open values)
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CrawlerGeometry:
    """Planar crawler: the belt wraps rear sprocket, front sprocket and front idler; body frame x forward, z up,
    origin at the CG."""

    length: float = 0.660  # Table 1: "All length" [m]
    width: float = 0.265  # Table 1: "Over width" [m] (planar model: used only for drawing)
    height: float = 0.195  # Table 1: "Height" [m]
    mass: float = 25.0  # Table 1: "Weight" [kg]
    # Open: rear sprocket spans the full body height (Table 1: 195 mm); it carries the crawler on the step edge.
    rear_radius: float = 0.0975
    # Open: small raised front sprocket (r = 30 mm, top 166.5 mm above the ground) with a 42 deg approach run down
    # to a front idler: the usual crawler nose, so the step edge meets an inclined belt, not a vertical wheel face.
    front_radius: float = 0.030
    front_raise: float = 0.039  # front axle height above the rear axle [m]: top at 0.0975 + 0.039 + 0.03 = 0.1665
    # Open: front idler (r = 50 mm) on the ground line 400 mm ahead of the rear axle: ends the flat lower run.
    idler_radius: float = 0.050
    idler_forward: float = 0.40
    # Open, calibrated: CG 0.236 m ahead of the rear axle (59 % of the lower run; the motor and transmission sit in
    # the front, Sec. 3, Fig. 6). Chosen so that the simulated constant-speed crawler climbs 160 mm and fails 165 mm,
    # the paper's experimental and simulated result (Sec. 4); see docs/physics.md for why the rigid static limit of
    # this geometry (127 mm) lies below the paper's 163 mm.
    cg_forward: float = 0.236
    # Open: CG on the rear axle line, half the body height above the ground (no data in the paper).
    cg_up: float = 0.0
    # Open: 48 track shoes (31.4 mm pitch on the 1.505 m belt), the paper's "crawler track elements", one reference
    # point each (Sec. 2, Fig. 1); ~15 rest on the ground. The contact law acts per shoe, so the shoe count is a
    # physical property of the belt (its stiffness per length), not a resolution: the 160 / 165 mm calibration holds
    # for 48 shoes, and another count is another crawler (docs/physics.md, "Sensitivity").
    n_shoes: int = 48
    # Open: pitch inertia of a uniform 660 x 195 mm box of 25 kg about its centre, m (L^2 + H^2) / 12.
    inertia: float | None = None

    def __post_init__(self) -> None:
        _validate_all(self, GEOMETRY_RANGES)
        ns = self.n_shoes
        if isinstance(ns, bool) or not isinstance(ns, int) or not 4 <= ns <= 4096:
            raise ValueError(f"CrawlerGeometry.n_shoes must be an int in [4, 4096], got {ns!r}")
        if self.wheelbase <= abs(self.rear_radius - self.front_radius):
            raise ValueError(
                "CrawlerGeometry.length must exceed rear_radius + front_radius + |rear_radius - front_radius| "
                f"(sprockets would overlap), got length={self.length:g}"
            )
        check_range("CrawlerGeometry.cg_forward", self.cg_forward, 0.0, self.wheelbase)
        lo, hi = self.shoe_pitch_range
        if not lo <= self.shoe_pitch <= hi:
            n_lo, n_hi = math.ceil(self.belt_length / hi), math.floor(self.belt_length / lo)
            raise ValueError(
                f"CrawlerGeometry.n_shoes must give a track shoe pitch in [{lo * 1e3:g}, {hi * 1e3:g}] mm on this "
                f"{self.belt_length:.3f} m belt, i.e. n_shoes in [{n_lo}, {n_hi}]; got {ns} "
                f"({self.shoe_pitch * 1e3:.1f} mm)"
            )
        if self.inertia is not None:
            check_spec("CrawlerGeometry.inertia", self.inertia, INERTIA_RANGE)

    def wheel_circles(self) -> list[tuple[float, float, float]]:
        """(x, z, radius) of the rear sprocket, the front sprocket and, if any, the front idler, relative to the rear
        axle (``geometry.wheels`` places them in the body frame)."""
        out = [(0.0, 0.0, self.rear_radius), (self.wheelbase, self.front_raise, self.front_radius)]
        if self.idler_radius > 0.0:
            out.append((self.idler_forward, self.idler_radius - self.rear_radius, self.idler_radius))
        return out

    @property
    def belt_length(self) -> float:
        """Length of the belt, the convex hull of the wheels [m]: Cauchy's perimeter formula, the integral of the
        hull's support function ``max_i (c_i . u(phi) + r_i)`` over the direction (within 1e-6 of the exact
        ``geometry.build_orbit(...).length``)."""
        return _belt_length(tuple(self.wheel_circles()))

    @property
    def shoe_pitch(self) -> float:
        """Track shoe pitch [m]: the belt length per shoe."""
        return self.belt_length / self.n_shoes

    @property
    def shoe_pitch_range(self) -> tuple[float, float]:
        """Allowed shoe pitch [m]. Below 10 mm a "shoe" is no rigid track element any more (a per-shoe law would just
        make the belt stiffer as shoes are added); above the diameter of the smallest wheel a rigid shoe cannot wrap
        that wheel."""
        return 0.010, 2.0 * min(r for _, _, r in self.wheel_circles())

    @property
    def wheelbase(self) -> float:
        """Horizontal distance between the sprocket axles [m]."""
        return self.length - self.rear_radius - self.front_radius

    @property
    def pitch_inertia(self) -> float:
        """Pitch moment of inertia about the CG [kg m^2]."""
        if self.inertia is not None:
            return float(self.inertia)
        return self.mass * (self.length**2 + self.height**2) / 12.0


@functools.lru_cache(maxsize=64)
def _belt_length(circles: tuple[tuple[float, float, float], ...]) -> float:
    phi = np.linspace(0.0, 2.0 * math.pi, 8192, endpoint=False)
    c = np.array(circles)
    support = (c[:, :1] * np.cos(phi) + c[:, 1:2] * np.sin(phi) + c[:, 2:3]).max(axis=0)
    return float(support.mean() * 2.0 * math.pi)


# ---------------------------------------------------------------------------------------------------------------
# Track drive (open in the paper)
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MotorLimits:
    """Kinematic belt drive: the belt speed follows the command, rate-limited and bounded."""

    # Open: 0.6 m/s, the order of small tracked rescue robots of this size (the paper gives no speed).
    max_speed: float = 0.6
    # Open: 1.5 m/s^2, reaching full speed in 0.4 s; a 25 kg crawler on tile (mu_s 0.6) cannot use more anyway.
    max_accel: float = 1.5

    def __post_init__(self) -> None:
        _validate_all(self, MOTOR_RANGES)


# ---------------------------------------------------------------------------------------------------------------
# Everything together
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CrawlerParams:
    """All physics parameters of one crawler and its world."""

    geometry: CrawlerGeometry = field(default_factory=CrawlerGeometry)
    contact: ContactLaw = field(default_factory=ContactLaw)
    motor: MotorLimits = field(default_factory=MotorLimits)
    ground_friction: Friction = TILE  # Sec. 3: the crawler starts on a plastic tile
    step_friction: Friction = CONCRETE  # Sec. 3: the step is concrete
    gravity: float = 9.81  # standard gravity [m/s^2]
    dt: float = 0.001  # Sec. 4: "The sampling time of simulation examination is 1 ms"
    # Open: 0.12 m/s, a slow, quasi-static approach like the paper's experiment (Figs. 11-14 show no speed).
    baseline_speed: float = 0.12

    def __post_init__(self) -> None:
        for name, typ in (
            ("geometry", CrawlerGeometry),
            ("contact", ContactLaw),
            ("motor", MotorLimits),
            ("ground_friction", Friction),
            ("step_friction", Friction),
        ):
            if not isinstance(getattr(self, name), typ):
                raise ValueError(f"CrawlerParams.{name} must be a {typ.__name__}, got {getattr(self, name)!r}")
        _validate_all(self, {"gravity": (0.0, 100.0), "dt": (1e-6, 0.01)})
        check_range("CrawlerParams.baseline_speed", self.baseline_speed, 0.0, self.motor.max_speed, low_open=True)

    @property
    def stability_number(self) -> float:
        """``dt`` times the one-contact natural frequency of this crawler (see ``stability_number``)."""
        g, c = self.geometry, self.contact
        return stability_number(g.mass, c.k, c.n, c.length_unit, self.gravity, self.dt)


# ---------------------------------------------------------------------------------------------------------------
# What the integrator handles
# ---------------------------------------------------------------------------------------------------------------

#: Measured (benchmarks/stability.py: k 1e4-1e9 x dt 0.1-10 ms, 0.12 and 0.6 m/s into 0.10-0.20 m steps): every
#: run with ``stability_number`` <= 0.66 stayed physical (kinetic energy <= 0.43 of the kernel's ``energy_cap``, no
#: flag); from 0.84 on some runs gain impossible energy (flagged, or up to 0.99 of the cap). Beyond this limit (margin
#: below 0.84) ``BatchSimulator`` warns (``StabilityWarning``), naming the bound.
STABILITY_LIMIT = 0.5


def stability_number(mass: float, k: float, n: float, length_unit: float, gravity: float, dt: float) -> float:
    """``dt * omega_1``, ``omega_1 = sqrt(n g / d_1)``: the natural frequency of the whole weight on ONE contact
    (depth ``d_1 = unit (m g / k)^(1/n)``, stiffness ``n m g / d_1``), the stiffest load case of a climb (the
    crawler balancing on the step edge). The linearly implicit Euler integrator stays physical up to
    ``STABILITY_LIMIT``; with Table 2's law and the paper's 1 ms it is 0.014."""
    if gravity <= 0.0:
        return 0.0  # nothing presses the contacts statically
    d1 = length_unit * (mass * gravity / k) ** (1.0 / n)
    return dt * math.sqrt(n * gravity / d1)


#: Paper Sec. 1 / Eq. 17: the static geometric step limit of the prototype [m].
PAPER_STATIC_LIMIT = 0.163
#: Paper Sec. 3-4: the step heights of the experiment and the simulation [m]: climbed, failed.
PAPER_CLIMBED_HEIGHT = 0.160
PAPER_FAILED_HEIGHT = 0.165
#: Paper Sec. 3: "When the tilt angle theta of a single crawler is about 50 deg, the limitation ... is about 163 mm".
PAPER_LIMIT_TILT_DEG = 50.0

DEFAULT_PARAMS = CrawlerParams()
