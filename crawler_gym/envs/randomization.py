"""Domain randomization: per-episode draws of the crawler's physics, its actuation latency and its sensor errors,
in one home for every env (``CrawlerStep-v0`` and the terrain envs ``CrawlerStairs-v0`` / ``CrawlerTerrain-v0``,
single and vector).

``DomainRandomization`` holds the ranges (every field "off" by default); ``draw_randomization(cfg, rng)`` is the
pure function that draws one episode's values from a generator. ``RandomizedTaskMixin`` is the one implementation
of the rest (applying the draws to the physics, the latency queue, sensor noise and bias, the ``rand_<name>``
infos), used by both batch-first tasks (``CrawlerStepTask``, ``TerrainTask``). The task draws at every reset of
every crawler with that crawler's own generator (the single env's ``np_random``, sub-env ``i``'s generator in
the vector env), so the draws of a seed are the same in both envs and do not depend on ``num_envs``.

The two observations have their own component names: ``DomainRandomization`` names ``CrawlerStep-v0``'s
(``OBS_NAMES``), ``TerrainDomainRandomization`` (same fields, ranges and draws) the terrain envs'
(``TERRAIN_OBS_NAMES``: the step env's names for the shared components, ``cg_height`` above the terrain under the
CG, and ``height_scan``). The terrain envs' ``randomization=`` converts a ``DomainRandomization`` (and the step
env a ``TerrainDomainRandomization``) where the components exist; a non-zero std of a component the other
observation lacks (``step_distance``, ``step_height``; ``height_scan``) is a ``ValueError`` naming it.

(Over 500 lines because this docstring is the one documentation of every draw, which the env cards link to; the
code is about 360 lines.)

What is drawn, in this order (``DRAW_ORDER``)
---------------------------------------------

After the scenario (step env: step height, step friction, ground friction, start gap, see ``CrawlerStepEnv``;
terrain envs: the curriculum level, then the stairs or the course, see ``crawler_terrain.py``), and only if the
randomization is enabled (any field not at its default; "off" draws nothing, so ``CrawlerStep-v0``,
``CrawlerStairs-v0`` and ``CrawlerTerrain-v0`` are bitwise unchanged):

=====================  ==============================  ===================================================
Name                   Draw                            Applied as
=====================  ==============================  ===================================================
``mass_scale``         uniform(``mass_scale``)         mass = 25 kg x scale
``inertia_scale``      uniform(``inertia_scale``)      pitch inertia = nominal x scale (mass independent)
``cg_forward_offset``  uniform(``cg_forward_offset``)  CG this far [m] forward of the nominal (belt frame)
``cg_up_offset``       uniform(``cg_up_offset``)       CG this far [m] above the nominal
``contact_k_scale``    uniform(``contact_k_scale``)    contact stiffness k = Table 2 x scale
``contact_b_scale``    uniform(``contact_b_scale``)    contact damping b = Table 2 x scale
``max_accel_scale``    uniform(``max_accel_scale``)    motor max_accel = 1.5 m/s^2 x scale
``max_speed_scale``    uniform(``max_speed_scale``)    motor max_speed = 0.6 m/s x scale (note 1)
``latency_steps``      integer in [low, high]          the action of step t is applied in step t + k
``obs_bias_<name>``    normal(0, ``obs_bias_std[n]``)  added to component n for the whole episode (note 2)
=====================  ==============================  ===================================================

Note 1: the action stays a fraction of the crawler's own max_speed; the observed belt speed (index 5) is
normalised by the nominal 0.6 m/s (the sensor's constant), so it saturates at 1 above it.
Note 2: one draw per observation name in ``OBS_NAMES`` order (standard normals times the std): nine for
``CrawlerStep-v0``, eight for the terrain envs (``obs_bias_height_scan`` shifts every scan sample alike).

A CG offset moves the belt relative to the CG (``BatchSimulator.body_offset``): the step env's front distance and
climb pre-check, the stairs' start gap (measured from the belt's front-most point at the crawler's own rest pose)
and the terrain envs' climb criterion (the shifted belt outline) all use the crawler's own belt.

Every draw happens even where a range is degenerate ((1, 1), (0, 0)) or ``reset(options=...)`` fixes the
value, so the generator advances alike and widening one range leaves the other draws of a seed unchanged. The
physics values reach the simulator through ``BatchSimulator.set_crawler`` (which also settles each crawler in
its own pose); ``info["rand_<name>"]`` reports every value of the episode.

Sensor noise and latency
------------------------

- ``obs_noise_std[name]``: the standard deviation of zero-mean Gaussian noise drawn afresh at every observation,
  per component, in that component's unit (rad, rad/s, m/s, fraction of max speed, m). It adds in quadrature to
  the env's scalar ``obs_noise`` (which applies to every component but the command).
- ``obs_bias_std[name]``: the standard deviation of a per-episode constant bias of that component.
- The terrain envs' height scan (``height_scan``, all ``scan_points`` samples): white noise, one independent
  normal per sample and observation, of std ``obs_noise_std["height_scan"]`` [m] (legged_gym's
  ``height_measurements`` noise, Gaussian here like the other components), in quadrature with the env's
  ``scan_noise``; and one per-episode bias for the whole scan, of std ``obs_bias_std["height_scan"]`` [m]: a
  range sensor's or depth camera's mounting-height / calibration error shifts every reading alike (per-sample
  biases would be a fixed distortion of the terrain's shape, which no such error makes). The CG-height reading
  (``cg_height``) is a separate sensor with its own noise and bias. Not modelled: range-dependent noise, a
  horizontal offset of the scan points, drop-outs.
- Latency: a queue of whole control steps. With a latency of k steps the belt receives the agent's action k
  steps after it was sent; until the first action arrives (the first k steps of an episode) the belt command is
  0, so the crawler waits at rest where it was placed. The observation's command component (index 4) is the
  last command the agent sent, which the controller knows; the belt speed (index 5) shows what the belt does.

Ranges of the registered ``CrawlerStepRandomized-v0`` (``EVERYTHING_TOGETHER``) and terrain variants
----------------------------------------------------------------------------------------------------

The "everything together" world (every randomization at once): sensor noise std pitch 0.02 rad, pitch rate
0.1 rad/s, body velocities 0.05 m/s, belt speed 2 % of max, step distance 0.01 m, step height 0.005 m, CG height
0.01 m; latency 0-3 steps (0-60 ms at 50 Hz); max_accel x0.7-1.3; mass and pitch inertia x0.8-1.2; contact k
and b x0.5-2; friction as in ``CrawlerStep-v0`` (drawn per episode there already); CG offset +/- 1 cm forward and
+/- 0.5 cm up (see ``EVERYTHING_TOGETHER`` for the reason); no bias, no max_speed change.

``CrawlerStairsRandomized-v0`` and ``CrawlerTerrainRandomized-v0`` (``EVERYTHING_TOGETHER_TERRAIN``): the same
physics and latency ranges and the same noise of the components both observations share (``cg_height`` 0.01 m
above the terrain); the step env's range-sensor readings become the height scan's 0.01 m per sample; friction as
in the plain terrain envs (their terrains' surfaces and the course's friction patches, left as they are).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from ..physics.parameters import check_range

#: Observation components, in the order of the observation vector (see ``CrawlerStepEnv``).
OBS_NAMES = (
    "pitch",
    "pitch_rate",
    "forward_velocity",
    "vertical_velocity",
    "belt_command",
    "belt_speed",
    "step_distance",
    "step_height",
    "cg_height",
)
#: Per-episode factors on the nominal physics values, and their allowed range (a factor of the nominal value).
SCALES = ("mass_scale", "inertia_scale", "contact_k_scale", "contact_b_scale", "max_accel_scale", "max_speed_scale")
SCALE_LIMITS = (0.05, 20.0)
#: Per-episode CG offsets [m] and their allowed range (a CG outside the belt geometry is no randomization).
OFFSETS = ("cg_forward_offset", "cg_up_offset")
OFFSET_LIMITS = (-0.1, 0.1)
#: Latency [whole control steps]: up to 1 s at 50 Hz.
LATENCY_LIMITS = (0, 50)
#: Sensor noise and bias std, in each component's unit.
STD_LIMITS = (0.0, 10.0)
BIAS_NAMES = tuple(f"obs_bias_{n}" for n in OBS_NAMES)
#: Every drawn name, in the order of the draws (the ``rand_<name>`` info keys and the reset options).
DRAW_ORDER = (
    "mass_scale",
    "inertia_scale",
    "cg_forward_offset",
    "cg_up_offset",
    "contact_k_scale",
    "contact_b_scale",
    "max_accel_scale",
    "max_speed_scale",
    "latency_steps",
    *BIAS_NAMES,
)
_N_PHYSICS = DRAW_ORDER.index("latency_steps")  # the physics draws come first
#: The value of each drawn name that leaves the crawler as it is.
NOMINAL = {
    **dict.fromkeys(SCALES, 1.0),
    **dict.fromkeys(OFFSETS, 0.0),
    "latency_steps": 0,
    **dict.fromkeys(BIAS_NAMES, 0.0),
}


def _pair(name: str, value: Any, limits: tuple[float, float], integer: bool = False) -> tuple:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        lo = hi = None
    kind = "ints" if integer else "numbers"
    if lo is None or (
        integer and not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (lo, hi))
    ):
        raise ValueError(
            f"randomization.{name} must be a (low, high) pair of {kind} within [{limits[0]:g}, {limits[1]:g}], "
            f"got {value!r}"
        )
    lo = check_range(f"randomization.{name}[0]", lo, *limits)
    hi = check_range(f"randomization.{name}[1]", hi, lo, limits[1])
    return (int(lo), int(hi)) if integer else (lo, hi)


def _stds(name: str, value: Any, names: tuple[str, ...]) -> dict[str, float]:
    if value is None:
        value = {}
    if not isinstance(value, Mapping):
        raise ValueError(
            f"randomization.{name} must be a dict of observation names ({', '.join(names)}) to "
            f"standard deviations, got {value!r}"
        )
    for key in value:
        if key not in names:
            raise ValueError(f"randomization.{name}: unknown observation {key!r}; allowed: {', '.join(names)}")
    return {n: check_range(f"randomization.{name}['{n}']", value.get(n, 0.0), *STD_LIMITS) for n in names}


@dataclass(frozen=True)
class DomainRandomization:
    """Per-episode randomization ranges (see the module docstring); every field off by default.

    The (low, high) pairs are uniform ranges: factors on the nominal value for the ``*_scale`` fields, offsets
    [m] for the CG, whole control steps for ``latency_steps``. ``obs_noise_std`` / ``obs_bias_std`` map
    observation names (``OBS_NAMES``: ``CrawlerStep-v0``'s; ``TerrainDomainRandomization`` has the terrain envs')
    to a standard deviation in that component's unit; missing names are 0.
    """

    #: The observation components the noise and bias dicts name (one bias draw per name, in this order).
    OBS_NAMES: ClassVar[tuple[str, ...]] = OBS_NAMES

    mass_scale: tuple[float, float] = (1.0, 1.0)
    inertia_scale: tuple[float, float] = (1.0, 1.0)
    contact_k_scale: tuple[float, float] = (1.0, 1.0)
    contact_b_scale: tuple[float, float] = (1.0, 1.0)
    max_accel_scale: tuple[float, float] = (1.0, 1.0)
    max_speed_scale: tuple[float, float] = (1.0, 1.0)
    cg_forward_offset: tuple[float, float] = (0.0, 0.0)
    cg_up_offset: tuple[float, float] = (0.0, 0.0)
    latency_steps: tuple[int, int] = (0, 0)
    obs_noise_std: dict[str, float] = field(default_factory=dict)
    obs_bias_std: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in SCALES:
            object.__setattr__(self, name, _pair(name, getattr(self, name), SCALE_LIMITS))
        for name in OFFSETS:
            object.__setattr__(self, name, _pair(name, getattr(self, name), OFFSET_LIMITS))
        object.__setattr__(self, "latency_steps", _pair("latency_steps", self.latency_steps, LATENCY_LIMITS, True))
        object.__setattr__(self, "obs_noise_std", _stds("obs_noise_std", self.obs_noise_std, self.OBS_NAMES))
        object.__setattr__(self, "obs_bias_std", _stds("obs_bias_std", self.obs_bias_std, self.OBS_NAMES))

    def __hash__(self) -> int:  # the std dicts are not hashable; their values are
        return hash(tuple(tuple(v.values()) if isinstance(v, dict) else v for v in self._values()))

    def _values(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    @classmethod
    def coerce(cls, value: DomainRandomization | Mapping[str, Any] | None) -> DomainRandomization:
        """A ``cls`` from itself, a dict of its fields (validated; an unknown key is a one-line ``ValueError``
        naming it and the allowed ones) or None (off). A randomization of the other observation (a
        ``DomainRandomization`` for a ``TerrainDomainRandomization`` or back) converts field by field: its zero
        noise / bias entries are dropped, a non-zero one of a component this observation lacks is that
        ``ValueError`` (e.g. ``step_distance`` for the terrain envs, which have a height scan instead)."""
        if value is None:
            return cls()
        if type(value) is cls:
            return value
        if isinstance(value, DomainRandomization):
            value = {
                f.name: (
                    {k: v for k, v in getattr(value, f.name).items() if v}
                    if f.name in ("obs_noise_std", "obs_bias_std")
                    else getattr(value, f.name)
                )
                for f in fields(value)
            }
        if not isinstance(value, Mapping):
            raise ValueError(
                f"randomization must be a DomainRandomization, a dict of its fields or None, got {type(value).__name__}"
            )
        allowed = [f.name for f in fields(cls)]
        for key in value:
            if key not in allowed:
                raise ValueError(f"randomization: unknown field {key!r}; allowed: {', '.join(allowed)}")
        # Unchecked values: __post_init__ validates every field.
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in value.items()}
        return cls(**kwargs)

    @property
    def enabled(self) -> bool:
        """Whether anything is randomized (only then are there draws, ``rand_*`` infos and bias)."""
        return self != type(self)()

    @property
    def noise_std(self) -> np.ndarray:
        """(len(OBS_NAMES),) sensor noise std per observation name (9 for ``CrawlerStep-v0``)."""
        return np.array([self.obs_noise_std[n] for n in self.OBS_NAMES])

    @property
    def bias_std(self) -> np.ndarray:
        """(len(OBS_NAMES),) per-episode bias std per observation name."""
        return np.array([self.obs_bias_std[n] for n in self.OBS_NAMES])

    @property
    def draw_order(self) -> tuple[str, ...]:
        """Every drawn name in the order of the draws: ``DRAW_ORDER`` with this class's bias names."""
        return (*DRAW_ORDER[: _N_PHYSICS + 1], *(f"obs_bias_{n}" for n in self.OBS_NAMES))


#: Observation names of the terrain envs (``CrawlerStairs-v0``, ``CrawlerTerrain-v0``; see ``terrain_task.py``):
#: the step env's names where the component is the same quantity (``cg_height`` is above the terrain under the
#: CG there), then ``height_scan``, which names all ``scan_points`` samples of the forward height scan together.
TERRAIN_OBS_NAMES = (
    "pitch",
    "pitch_rate",
    "forward_velocity",
    "vertical_velocity",
    "belt_command",
    "belt_speed",
    "cg_height",
    "height_scan",
)


@dataclass(frozen=True)
class TerrainDomainRandomization(DomainRandomization):
    """``DomainRandomization`` of the terrain envs: the same fields, ranges and draws; the noise and bias dicts
    name ``TERRAIN_OBS_NAMES`` (see the module docstring's height-scan noise model)."""

    OBS_NAMES: ClassVar[tuple[str, ...]] = TERRAIN_OBS_NAMES
    __hash__ = DomainRandomization.__hash__  # a dataclass would otherwise hash the (unhashable) std dicts


#: Open: a real crawler's CG is known to about a centimetre (battery, payload and wear move it); larger offsets
#: would move the step limit the model was calibrated to (160 mm climbed, 165 mm failed at 0.12 m/s) itself.
_CG_FORWARD_OFFSET = (-0.01, 0.01)
_CG_UP_OFFSET = (-0.005, 0.005)

#: The "everything together" world (every randomization at once), registered as ``CrawlerStepRandomized-v0``.
EVERYTHING_TOGETHER = DomainRandomization(
    mass_scale=(0.8, 1.2),
    inertia_scale=(0.8, 1.2),
    contact_k_scale=(0.5, 2.0),
    contact_b_scale=(0.5, 2.0),
    max_accel_scale=(0.7, 1.3),
    cg_forward_offset=_CG_FORWARD_OFFSET,
    cg_up_offset=_CG_UP_OFFSET,
    latency_steps=(0, 3),  # 0-60 ms at the default 50 Hz control
    obs_noise_std={
        "pitch": 0.02,  # rad: a MEMS IMU under track vibration
        "pitch_rate": 0.1,  # rad/s
        "forward_velocity": 0.05,  # m/s
        "vertical_velocity": 0.05,  # m/s
        "belt_speed": 0.02,  # 2 % of max speed (the component is belt speed / max_speed)
        "step_distance": 0.01,  # m: a range sensor reading a step edge
        "step_height": 0.005,  # m
        "cg_height": 0.01,  # m
    },
)


#: The "everything together" world for the terrain envs, registered as ``CrawlerStairsRandomized-v0`` and
#: ``CrawlerTerrainRandomized-v0``: ``EVERYTHING_TOGETHER``'s physics, latency and the noise of the components both
#: observations share; the step env's range-sensor readings (step distance 0.01 m, step height 0.005 m) become the
#: height scan's 0.01 m per sample (the same range sensor reading terrain 0.1-1.5 m ahead; a depth camera's error
#: at that range is of that order too). No bias, as in ``EVERYTHING_TOGETHER``.
EVERYTHING_TOGETHER_TERRAIN = TerrainDomainRandomization(
    **{f.name: getattr(EVERYTHING_TOGETHER, f.name) for f in fields(DomainRandomization) if f.name[:4] != "obs_"},
    obs_noise_std={
        **{n: v for n, v in EVERYTHING_TOGETHER.obs_noise_std.items() if n in TERRAIN_OBS_NAMES},
        "height_scan": 0.01,
    },  # m per scan sample
)


def draw_randomization(cfg: DomainRandomization, rng: np.random.Generator) -> dict[str, float]:
    """One episode's draws from ``rng``, every name of ``cfg.draw_order`` in that order (see the module
    docstring): 8 uniforms (the scales and offsets), one integer (the latency), one normal per observation name
    (the biases: 9 for ``CrawlerStep-v0``, 8 for the terrain envs). Pure: the result depends only on ``cfg`` and
    the generator's state, which advances by the same draws for every ``cfg`` of a class."""
    out: dict[str, Any] = {}
    for name in DRAW_ORDER[:_N_PHYSICS]:
        lo, hi = getattr(cfg, name)
        out[name] = float(rng.uniform(lo, hi))
    lo, hi = cfg.latency_steps
    out["latency_steps"] = int(rng.integers(lo, hi, endpoint=True))
    bias = rng.normal(0.0, 1.0, size=len(cfg.OBS_NAMES)) * cfg.bias_std
    out.update(zip(cfg.draw_order[_N_PHYSICS + 1 :], bias.tolist(), strict=True))
    return out


def parse_draw_option(name: str, value: Any) -> float | int:
    """A validated ``reset(options=...)`` value fixing the draw ``name`` (one of ``DRAW_ORDER``)."""
    key = f"options['{name}']"
    if name == "latency_steps":
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, np.integer))
            or not (LATENCY_LIMITS[0] <= value <= LATENCY_LIMITS[1])
        ):
            raise ValueError(f"{key} must be an int in [{LATENCY_LIMITS[0]}, {LATENCY_LIMITS[1]}], got {value!r}")
        return int(value)
    if name in SCALES:
        return check_range(key, value, *SCALE_LIMITS)
    if name in OFFSETS:
        return check_range(key, value, *OFFSET_LIMITS)
    return check_range(key, value, -math.inf, math.inf)  # a bias: any finite value


#: ``BatchSimulator.set_crawler`` value of each physics draw (``DRAW_ORDER[:8]``); offsets add to the nominal
#: value, scales multiply it.
PHYSICS_DRAWS = {
    "mass_scale": "mass",
    "inertia_scale": "inertia",
    "cg_forward_offset": "cg_forward",
    "cg_up_offset": "cg_up",
    "contact_k_scale": "k",
    "contact_b_scale": "b",
    "max_accel_scale": "max_accel",
    "max_speed_scale": "max_speed",
}
_NOMINAL_PHYSICS = np.array([NOMINAL[n] for n in DRAW_ORDER[:_N_PHYSICS]])


class RandomizedTaskMixin:
    """The per-crawler domain randomization of a batch-first task, the one implementation behind
    ``CrawlerStepTask`` and ``TerrainTask`` (draws, their application to the physics, the latency queue, sensor
    noise and bias, the ``rand_<name>`` infos).

    The task calls ``_init_randomization`` in its ``__init__`` (after ``self.sim`` and ``self.num`` exist) and then
    ``_draw_randomization`` per reset, ``_apply_draws`` + ``_reset_randomization`` on its reset rows,
    ``_actuate`` on each step's actions and ``_sensor_errors`` on each raw observation. The per-crawler arrays
    (``draws``, ``latency``, ``umax``, ``offset``, ``_queue``, ``_custom``) are attributes of the task, so its
    state copies (``get_state``) carry them."""

    #: The per-crawler arrays this mixin adds to the task's state (``TASK_STATE`` entries).
    RANDOMIZATION_STATE = ("draws", "latency", "umax", "offset", "_queue", "_custom")

    sim: Any
    num: int

    def _init_randomization(
        self, cfg: DomainRandomization, max_speed: float, components: Sequence[str], base_noise: np.ndarray
    ) -> None:
        """Set up for ``cfg``; ``components``: the noise name (``cfg.OBS_NAMES``) of each observation column;
        ``base_noise``: each column's noise std from the env's scalar arguments (``obs_noise``,
        ``scan_noise``), to which the per-component std adds in quadrature."""
        self.rand_config = cfg
        self.randomized = cfg.enabled
        self.rand_names = cfg.draw_order
        self.rand_keys = tuple(f"rand_{name}" for name in self.rand_names)
        # The draws of each crawler's episode (columns ``rand_names``), applied by ``_apply_draws``.
        self._nominal_draws = np.array([float(NOMINAL.get(n, 0.0)) for n in self.rand_names])
        self._nominal_draws.flags.writeable = False  # the row of every reset that draws nothing: never changed
        self.draws = np.tile(self._nominal_draws, (self.num, 1))
        self.latency = np.zeros(self.num, dtype=np.int64)
        self.umax = np.full(self.num, max_speed)  # each crawler's own max speed [m/s]
        self.offset = np.zeros((self.num, 2))  # BatchSimulator.body_offset, kept for the compiled read-outs
        # Latency queue: column j holds the normalised action to apply j steps from now (room for any allowed
        # latency, so that reset options and states fit every env of a config).
        self._queue = np.zeros((self.num, LATENCY_LIMITS[1] + 1))
        self._nominal = {v: float(self.sim.crawler_values(v)[0]) for v in PHYSICS_DRAWS.values()}
        self._custom = np.zeros(self.num, dtype=bool)  # crawlers whose physics differs from the nominal
        self._rows = np.arange(self.num)
        column = np.array([cfg.OBS_NAMES.index(n) for n in components], dtype=np.int64)
        self._bias_cols = _N_PHYSICS + 1 + column  # the bias draw of each observation column
        self.noise_std = np.sqrt(np.asarray(base_noise, dtype=float) ** 2 + cfg.noise_std[column] ** 2)
        self.noisy = bool(self.noise_std.any())

    def _draw_randomization(self, rng: np.random.Generator, options: Mapping[str, Any]) -> np.ndarray:
        """One episode's draws (columns ``rand_names``) from ``rng``: ``draw_randomization`` if enabled (nothing
        drawn otherwise); ``options`` (parsed) fix any of them (the draws happen all the same)."""
        if not self.randomized and not options:  # nothing drawn, nothing fixed (an autoreset): the nominal row
            return self._nominal_draws.copy()
        rand = draw_randomization(self.rand_config, rng) if self.randomized else NOMINAL
        return np.array([float(options.get(n, rand.get(n, 0.0))) for n in self.rand_names])

    def _apply_draws(self, ids: np.ndarray, draws: np.ndarray) -> np.ndarray:
        """Per-crawler physics (``BatchSimulator.set_crawler``), max speed, body offset and latency of ``draws``;
        returns the rows whose physics changed (new values or back to nominal)."""
        self.draws[ids] = draws
        self.latency[ids] = draws[:, _N_PHYSICS].astype(np.int64)
        physics = draws[:, :_N_PHYSICS]
        odd = (physics != _NOMINAL_PHYSICS).any(axis=1)
        need = odd | self._custom[ids]  # a nominal crawler that stays nominal is left alone
        if not need.any():
            return ids[:0]
        sel = ids[need]
        overrides = {}
        for j, name in enumerate(DRAW_ORDER[:_N_PHYSICS]):
            nominal = self._nominal[PHYSICS_DRAWS[name]]
            value = physics[need, j]
            overrides[PHYSICS_DRAWS[name]] = nominal + value if name in OFFSETS else nominal * value
        self.sim.set_crawler(idx=sel, **overrides)
        self._custom[sel] = odd[need]
        self.umax[sel] = self.sim.crawler_values("max_speed")[sel]
        self.offset[sel] = self.sim.body_offset[sel]
        return sel

    def _reset_randomization(self, ids: np.ndarray) -> None:
        """Empty the latency queue of crawlers ``ids`` (a new episode: nothing sent yet)."""
        self._queue[ids] = 0.0

    def _actuate(self, act: np.ndarray) -> np.ndarray:
        """The (B,) normalised commands that reach the belts now, given the ones sent now (``act``): each lands
        ``latency`` steps ahead in the queue, column 0 is applied (``act`` itself without any latency)."""
        if self.latency.any():
            q = self._queue
            q[self._rows, self.latency] = act
            applied = q[:, 0].copy()
            q[:, :-1] = q[:, 1:]
            q[:, -1] = 0.0
            return applied
        return act

    def _add_noise(self, raw: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Zero-mean Gaussian noise of ``noise_std`` per column, one standard normal per column from ``rngs[j]``
        for row j."""
        for j, rng in enumerate(rngs):
            raw[j] += rng.normal(0.0, 1.0, size=raw.shape[1]) * self.noise_std

    def _sensor_errors(
        self, raw: np.ndarray, rngs: Sequence[np.random.Generator] | None, ids: np.ndarray | None
    ) -> None:
        """Add the sensor noise (if ``noisy``: ``rngs[j]`` draws row j's) and the episode's bias (if enabled) to
        the raw observations ``raw`` of crawlers ``ids`` (default all), in place."""
        if self.noisy:
            if rngs is None or len(rngs) != raw.shape[0]:
                raise ValueError("observe: sensor noise needs one generator per returned observation")
            self._add_noise(raw, rngs)
        if self.randomized:
            raw += self.draws[slice(None) if ids is None else ids][:, self._bias_cols]  # per-episode bias

    def _randomization_values(self) -> dict[str, np.ndarray]:
        """The (B,) draws by ``info`` key (``rand_<name>``) if enabled, else nothing (views: copy what you keep)."""
        if not self.randomized:
            return {}
        out = {key: self.draws[:, k] for k, key in enumerate(self.rand_keys)}
        out["rand_latency_steps"] = self.latency
        return out

    def _randomization_info(self, i: int) -> dict[str, Any]:
        """Crawler ``i``'s draws by ``info`` key if enabled (the latency an int), else nothing."""
        if not self.randomized:
            return {}
        info: dict[str, Any] = dict(zip(self.rand_keys, self.draws[i].tolist(), strict=True))
        info["rand_latency_steps"] = int(self.latency[i])
        return info
