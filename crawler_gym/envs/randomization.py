"""Domain randomization of CrawlerStep: per-episode draws of the crawler's physics, its actuation latency and its
sensor errors, in one home for the single and the vector env.

``DomainRandomization`` holds the ranges (every field "off" by default); ``draw_randomization(cfg, rng)`` is the
pure function that draws one episode's values from a generator. ``CrawlerStepTask`` calls it at every reset of
every crawler with that crawler's own generator (the single env's ``np_random``, sub-env ``i``'s generator in
the vector env), so the draws of a seed are the same in both envs and do not depend on ``num_envs``.

## What is drawn, in this order (``DRAW_ORDER``)

After the scenario (step height, step friction, ground friction, start gap: see ``CrawlerStepEnv``), and only
if the randomization is enabled (any field not at its default; "off" draws nothing, so ``CrawlerStep-v0`` is
bitwise unchanged):

| Name                | Draw                          | Applied as                                           |
|---------------------|-------------------------------|------------------------------------------------------|
| `mass_scale`        | uniform(`mass_scale`)         | mass = 25 kg x scale                                 |
| `inertia_scale`     | uniform(`inertia_scale`)      | pitch inertia = nominal x scale (mass independent)   |
| `cg_forward_offset` | uniform(`cg_forward_offset`)  | CG this far [m] forward of the nominal (belt frame)  |
| `cg_up_offset`      | uniform(`cg_up_offset`)       | CG this far [m] above the nominal                    |
| `contact_k_scale`   | uniform(`contact_k_scale`)    | contact stiffness k = Table 2 x scale                |
| `contact_b_scale`   | uniform(`contact_b_scale`)    | contact damping b = Table 2 x scale                  |
| `max_accel_scale`   | uniform(`max_accel_scale`)    | motor max_accel = 1.5 m/s^2 x scale                  |
| `max_speed_scale`   | uniform(`max_speed_scale`)    | motor max_speed = 0.6 m/s x scale (note 1)           |
| `latency_steps`     | integer in [low, high]        | the action of step t is applied in step t + k        |
| `obs_bias_<name>`   | normal(0, `obs_bias_std[n]`)  | added to component n for the whole episode (note 2)  |

Note 1: the action stays a fraction of the crawler's own max_speed; the observed belt speed (index 5) is
normalised by the nominal 0.6 m/s (the sensor's constant), so it saturates at 1 above it.
Note 2: nine draws, one per observation component in ``OBS_NAMES`` order (standard normals times the std).

Every draw happens even where a range is degenerate ((1, 1), (0, 0)) or ``reset(options=...)`` fixes the
value, so the generator advances alike and widening one range leaves the other draws of a seed unchanged. The
physics values reach the simulator through ``BatchSimulator.set_crawler`` (which also settles each crawler in
its own pose); ``info["rand_<name>"]`` reports every value of the episode.

## Sensor noise and latency

- ``obs_noise_std[name]``: the standard deviation of zero-mean Gaussian noise drawn afresh at every observation,
  per component, in that component's unit (rad, rad/s, m/s, fraction of max speed, m). It adds in quadrature to
  the env's older scalar ``obs_noise`` (which applies to every component but the command).
- ``obs_bias_std[name]``: the standard deviation of a per-episode constant bias of that component.
- Latency: a queue of whole control steps. With a latency of k steps the belt receives the agent's action k
  steps after it was sent; until the first action arrives (the first k steps of an episode) the belt command is
  0, so the crawler waits at rest where it was placed. The observation's command component (index 4) is the
  last command the agent sent, which the controller knows; the belt speed (index 5) shows what the belt does.

## Ranges of the registered ``CrawlerStepRandomized-v0`` (``EVERYTHING_TOGETHER``)

Issue 7's "everything together" world: sensor noise std pitch 0.02 rad, pitch rate 0.1 rad/s, body velocities
0.05 m/s, belt speed 2 % of max, step distance 0.01 m, step height 0.005 m, CG height 0.01 m; latency 0-3 steps
(0-60 ms at 50 Hz); max_accel x0.7-1.3; mass and pitch inertia x0.8-1.2; contact k and b x0.5-2; friction as in
``CrawlerStep-v0`` (drawn per episode there already); CG offset +/- 1 cm forward and +/- 0.5 cm up (see
``EVERYTHING_TOGETHER`` for the reason); no bias, no max_speed change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..physics.parameters import check_range

#: Observation components, in the order of the observation vector (see ``CrawlerStepEnv``).
OBS_NAMES = (
    "pitch", "pitch_rate", "forward_velocity", "vertical_velocity", "belt_command", "belt_speed",
    "step_distance", "step_height", "cg_height",
)  # fmt: skip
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
    "mass_scale", "inertia_scale", "cg_forward_offset", "cg_up_offset", "contact_k_scale", "contact_b_scale",
    "max_accel_scale", "max_speed_scale", "latency_steps", *BIAS_NAMES,
)  # fmt: skip
#: The value of each drawn name that leaves the crawler as it is.
NOMINAL = {**dict.fromkeys(SCALES, 1.0), **dict.fromkeys(OFFSETS, 0.0), "latency_steps": 0,
           **dict.fromkeys(BIAS_NAMES, 0.0)}  # fmt: skip


def _pair(name: str, value: Any, limits: tuple[float, float], integer: bool = False) -> tuple:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        lo = hi = None
    kind = "ints" if integer else "numbers"
    if lo is None or (integer and not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                                          for v in (lo, hi))):  # fmt: skip
        raise ValueError(
            f"randomization.{name} must be a (low, high) pair of {kind} within [{limits[0]:g}, {limits[1]:g}], "
            f"got {value!r}"
        )
    lo = check_range(f"randomization.{name}[0]", lo, *limits)
    hi = check_range(f"randomization.{name}[1]", hi, lo, limits[1])
    return (int(lo), int(hi)) if integer else (lo, hi)


def _stds(name: str, value: Any) -> dict[str, float]:
    if value is None:
        value = {}
    if not isinstance(value, Mapping):
        raise ValueError(f"randomization.{name} must be a dict of observation names ({', '.join(OBS_NAMES)}) to "
                         f"standard deviations, got {value!r}")  # fmt: skip
    for key in value:
        if key not in OBS_NAMES:
            raise ValueError(f"randomization.{name}: unknown observation {key!r}; allowed: {', '.join(OBS_NAMES)}")
    return {n: check_range(f"randomization.{name}['{n}']", value.get(n, 0.0), *STD_LIMITS) for n in OBS_NAMES}


@dataclass(frozen=True)
class DomainRandomization:
    """Per-episode randomization ranges (see the module docstring); every field off by default.

    The (low, high) pairs are uniform ranges: factors on the nominal value for the ``*_scale`` fields, offsets
    [m] for the CG, whole control steps for ``latency_steps``. ``obs_noise_std`` / ``obs_bias_std`` map
    observation names (``OBS_NAMES``) to a standard deviation in that component's unit; missing names are 0.
    """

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
        object.__setattr__(self, "obs_noise_std", _stds("obs_noise_std", self.obs_noise_std))
        object.__setattr__(self, "obs_bias_std", _stds("obs_bias_std", self.obs_bias_std))

    def __hash__(self) -> int:  # the std dicts are not hashable; their values are
        return hash(tuple(tuple(v.values()) if isinstance(v, dict) else v for v in self._values()))

    def _values(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    @classmethod
    def coerce(cls, value: DomainRandomization | Mapping[str, Any] | None) -> DomainRandomization:
        """A ``DomainRandomization`` from itself, a dict of its fields (validated; an unknown key is a one-line
        ``ValueError`` naming it and the allowed ones) or None (off)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not isinstance(value, Mapping):
            raise ValueError(f"randomization must be a DomainRandomization, a dict of its fields or None, "
                             f"got {type(value).__name__}")  # fmt: skip
        allowed = [f.name for f in fields(cls)]
        for key in value:
            if key not in allowed:
                raise ValueError(f"randomization: unknown field {key!r}; allowed: {', '.join(allowed)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})

    @property
    def enabled(self) -> bool:
        """Whether anything is randomized (only then are there draws, ``rand_*`` infos and bias)."""
        return self != DomainRandomization()

    @property
    def noise_std(self) -> np.ndarray:
        """(9,) sensor noise std per observation component."""
        return np.array([self.obs_noise_std[n] for n in OBS_NAMES])

    @property
    def bias_std(self) -> np.ndarray:
        """(9,) per-episode bias std per observation component."""
        return np.array([self.obs_bias_std[n] for n in OBS_NAMES])


#: Open: a real crawler's CG is known to about a centimetre (battery, payload and wear move it); larger offsets
#: would move the step limit the model was calibrated to (160 mm climbed, 165 mm failed at 0.12 m/s) itself.
_CG_FORWARD_OFFSET = (-0.01, 0.01)
_CG_UP_OFFSET = (-0.005, 0.005)

#: Issue 7's "everything together" world, registered as ``CrawlerStepRandomized-v0``.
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


def draw_randomization(cfg: DomainRandomization, rng: np.random.Generator) -> dict[str, float]:
    """One episode's draws from ``rng``, every name of ``DRAW_ORDER`` in that order (see the module docstring):
    8 uniforms (the scales and offsets), one integer (the latency), 9 normals (the biases). Pure: the result
    depends only on ``cfg`` and the generator's state, which advances by the same draws for every ``cfg``."""
    out: dict[str, Any] = {}
    for name in DRAW_ORDER[:8]:
        lo, hi = getattr(cfg, name)
        out[name] = float(rng.uniform(lo, hi))
    lo, hi = cfg.latency_steps
    out["latency_steps"] = int(rng.integers(lo, hi, endpoint=True))
    bias = rng.normal(0.0, 1.0, size=len(OBS_NAMES)) * cfg.bias_std
    out.update(zip(BIAS_NAMES, bias.tolist(), strict=True))
    return out


def parse_draw_option(name: str, value: Any) -> float | int:
    """A validated ``reset(options=...)`` value fixing the draw ``name`` (one of ``DRAW_ORDER``)."""
    key = f"options['{name}']"
    if name == "latency_steps":
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
            LATENCY_LIMITS[0] <= value <= LATENCY_LIMITS[1]
        ):
            raise ValueError(f"{key} must be an int in [{LATENCY_LIMITS[0]}, {LATENCY_LIMITS[1]}], got {value!r}")
        return int(value)
    if name in SCALES:
        return check_range(key, value, *SCALE_LIMITS)
    if name in OFFSETS:
        return check_range(key, value, *OFFSET_LIMITS)
    return check_range(key, value, -math.inf, math.inf)  # a bias: any finite value
