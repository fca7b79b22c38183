"""CrawlerStep-v0: a planar tracked crawler drives from rest on the ground into one step and has to climb it.

## Description

The crawler of "Fundamental Contact Dynamics Model of a Crawler-Type Vehicle Simulation" (660 mm, 25 kg, belt
contacts with Hunt-Crossley normal and stick-spring / Coulomb tangential forces, ``crawler_gym.physics``) starts
at rest on a plastic tile floor in front of a concrete step. The agent sets the belt speed. Driven slowly (the
paper's quasi-static 0.12 m/s), the crawler climbs steps up to about 161-163 mm: above that its CG never gets
over the step edge. Momentum helps, so a policy that times its speed can climb higher, and one that rushes can
tip over backwards. The physics runs at the paper's 1 ms; the agent acts every ``frame_skip`` substeps (default
20: 50 Hz control).

The task logic (scenario draws, observation, reward, termination) is written once, batch-first, in
``CrawlerStepTask``; this single env is its batch of one and ``CrawlerStepVectorEnv`` its batch of ``num_envs``,
so both produce the same trajectory for the same scenario and actions.

## Action Space

``Box(-1, 1, (1,), float32)``: the belt speed command as a fraction of ``params.motor.max_speed`` (0.6 m/s),
positive forward. The belt follows the command rate-limited by ``max_accel`` (1.5 m/s^2). Finite actions
outside [-1, 1] are clipped; NaN or infinite actions and actions of another shape raise ``ValueError``.

## Observation Space

``Box(low, high, (9,), float32)`` of what the crawler's own sensors give (IMU, belt encoder, a forward range
sensor, its height sensor):

| Num | Observation                                                   | Unit  | Min   | Max  |
|-----|---------------------------------------------------------------|-------|-------|------|
| 0   | pitch (nose up positive)                                      | rad   | -pi   | pi   |
| 1   | pitch rate                                                    | rad/s | -10   | 10   |
| 2   | CG velocity along the body x axis (forward)                   | m/s   | -2    | 2    |
| 3   | CG velocity along the body z axis (up)                        | m/s   | -2    | 2    |
| 4   | belt speed command / max_speed                                | -     | -1    | 1    |
| 5   | actual belt speed / max_speed                                 | -     | -1    | 1    |
| 6   | horizontal distance from the belt's front-most point to the step face (negative once past it) | m | -1 | 1 |
| 7   | step height (the range sensor's reading of the edge)          | m     | 0     | 0.5  |
| 8   | CG height above the ground                                    | m     | 0     | 1    |

Values are clipped to these bounds (e.g. the front distance saturates at -1 m, beyond any successful climb,
and at +1 m). With ``obs_noise > 0`` zero-mean Gaussian noise of that standard deviation, in each component's
own unit, is added to every sensed component (all but the command, index 4) before clipping; the
``randomization`` argument adds a standard deviation per component and a per-episode bias (see below).
The command (index 4) is the last command the agent sent (with actuation latency the belt receives it later).

## Rewards

``reward = forward + height + ctrl + success + failure``, each term also in ``info`` as ``reward_<term>``:

- ``forward = forward_reward_weight * dx``: forward progress of the CG during the step [m] (default 10 per m,
  about +10 over a whole climb). A difference of positions, so backing up for a run-up is not lost.
- ``height = height_reward_weight * dz``: gain of CG height [m] (default 10 per m).
- ``ctrl = -ctrl_cost_weight * a^2``: a small drive-energy cost of the normalised command (default 0.01).
- ``success = success_reward`` on the step that meets the climb criterion (default +10).
- ``failure = -failure_penalty`` on tipping over or backing away (default -10).

## Starting State

At rest on flat ground (the settled pose of ``crawler_gym.physics.settled_pose``), CG at x = 0, belt stopped.
Every reset draws, independently and uniformly, from the env's generator:

- the step height from ``step_height_range`` (default 0.10-0.20 m, both sides of the 163 mm limit),
- the dynamic friction of the step from ``step_mu_d_range`` (default 1.0-1.4 around Table 2's concrete 1.2)
  and of the ground from ``ground_mu_d_range`` (default 0.4-0.6 around the tile's 0.5); in both the static
  coefficient is ``mu_s = 1.2 mu_d``, the ratio of both of the paper's pairs (1.44/1.2, 0.6/0.5),
- the gap from the belt's front-most point to the step face from ``start_gap_range`` (default 0.10-0.35 m).

All four are always drawn (so the generator advances alike); ``reset(options=...)`` overrides any of them:
``step_height`` [m] in [0, 0.4], ``step_friction`` and ``ground_friction`` as ``(mu_s, mu_d)`` with
0 <= mu_d <= mu_s <= 5, ``start_gap`` [m] in [0, 1]. An unknown key or out-of-range value raises ``ValueError``.

## Episode End

1. Termination (success): the physics' climb criterion ``BatchSimulator.climbed()``: the whole belt is beyond
   the step face and on top, level and settled. ``info["is_success"]`` is True.
2. Termination (failure): tipped, ``|pitch| > max_pitch_deg`` (default 80 deg: the climb itself peaks near 50);
   or backed away, the CG more than ``max_backoff`` (default 0.3 m) behind its start; or a non-finite physics
   state (``info["diverged"]``; never seen with the default parameters).
3. Truncation: the registered time limit, ``max_episode_steps = 1500`` steps (30 s at the default 50 Hz, enough
   for the 0.12 m/s baseline to climb from the largest gap: it needs about 10 s).

## Arguments

```python
>>> import gymnasium as gym
>>> env = gym.make("crawler_gym:CrawlerStep-v0", render_mode="rgb_array", obs_noise=0.0)
>>> obs, info = env.reset(seed=0, options={"step_height": 0.16, "start_gap": 0.2})
>>> envs = gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=64)  # CrawlerStepVectorEnv, one physics batch
>>> from gymnasium.vector import AutoresetMode  # gymnasium's vector wrappers need NEXT_STEP (default: SAME_STEP)
>>> envs = gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=64, autoreset_mode=AutoresetMode.NEXT_STEP)
```

``gym.make_vec`` also takes ``autoreset_mode`` (``SAME_STEP`` by default, as before; ``NEXT_STEP``;
``DISABLED``): see ``crawler_gym.envs.crawler_step_vector`` for which to use with what.

All arguments are keyword arguments. Every one but ``render_mode``, ``width`` and ``height`` is a field of
``CrawlerStepConfig``, which validates it and holds its default (the one home of the defaults below); an unknown
name raises ``ValueError`` naming it and the allowed ones.

| Parameter               | Type          | Default         | Description                                              |
|-------------------------|---------------|-----------------|----------------------------------------------------------|
| `frame_skip`            | int           | 20              | physics substeps (of `params.dt` = 1 ms) per action      |
| `step_height_range`     | (float,float) | (0.10, 0.20)    | step height draw [m], within [0, 0.4]                    |
| `step_mu_d_range`       | (float,float) | (1.0, 1.4)      | dynamic friction draw of the step; mu_s = 1.2 mu_d       |
| `ground_mu_d_range`     | (float,float) | (0.4, 0.6)      | dynamic friction draw of the ground; mu_s = 1.2 mu_d     |
| `start_gap_range`       | (float,float) | (0.10, 0.35)    | front-to-step-face gap draw [m], within [0, 1]           |
| `forward_reward_weight` | float         | 10.0            | reward per metre of CG progress                          |
| `height_reward_weight`  | float         | 10.0            | reward per metre of CG height gain                       |
| `ctrl_cost_weight`      | float         | 0.01            | cost per step of the squared normalised command          |
| `success_reward`        | float         | 10.0            | bonus on success                                         |
| `failure_penalty`       | float         | 10.0            | penalty on tipping over or backing away                  |
| `max_pitch_deg`         | float         | 80.0            | tipping threshold [deg]                                  |
| `max_backoff`           | float         | 0.3             | allowed retreat of the CG behind its start [m]           |
| `obs_noise`             | float         | 0.0             | std of the Gaussian sensor noise (component units)       |
| `params`                | CrawlerParams | DEFAULT_PARAMS  | all physics parameters (or their nested dict)            |
| `randomization`         | DomainRandomization, dict or None | off | per-episode domain randomization (below)        |
| `smooth_step_corners`   | bool          | False           | step-edge contact rules: v0's, or continuous (below)     |
| `render_mode`           | str or None   | None            | "rgb_array" (640x400x3 uint8 frames) or "human" (pygame) |
| `width`, `height`       | int           | 640, 400        | frame size [px]                                          |

``metadata["render_fps"]`` is the control rate ``1 / (frame_skip * params.dt)`` (50 by default), so recorded
videos (gymnasium's ``RecordVideo``, needs the ``video`` extra: ``pip install crawler_gym[video]``) play in real
time.

## Domain randomization

``randomization=DomainRandomization(...)`` (or a dict of its fields; ``crawler_gym.envs.randomization``) draws,
at every reset and from the env's own generator after the scenario, the crawler's mass, pitch inertia, CG
offset, contact k and b, motor max_accel and max_speed (applied through ``BatchSimulator.set_crawler``), an
actuation latency in whole control steps (the belt command stays 0 until the first action arrives) and a
per-episode sensor bias; it also sets a sensor noise std per component. Off by default (``CrawlerStep-v0`` is
bitwise what it was). Every draw is in ``info`` as ``rand_<name>`` (reset and step infos) and
``reset(options={<name>: value})`` fixes it (names: ``randomization.DRAW_ORDER``, e.g. ``mass_scale``,
``latency_steps``, ``obs_bias_pitch``). ``CrawlerStepRandomized-v0`` registers issue 7's "everything together"
ranges (``randomization.EVERYTHING_TOGETHER``; the table is in that module's docstring):

```python
>>> env = gym.make("crawler_gym:CrawlerStepRandomized-v0")
>>> obs, info = env.reset(seed=0, options={"mass_scale": 1.2, "latency_steps": 3})
>>> info["rand_contact_k_scale"]  # drawn from 0.5-2
```

## Copies and states

``copy.deepcopy`` and pickle copy an env mid-episode whole (physics, task bookkeeping, generator, wrappers): the
copy continues bitwise as the original would. For planning and model-predictive control without copying
objects, ``env.unwrapped.get_state()`` returns the env's state (physics, belt, contact states, task
bookkeeping, generator) as a dict of copies and ``set_state(state)`` restores it into any env of the same
config; ``CrawlerStepVectorEnv.get_state(indices)`` / ``set_state(state, indices)`` do the same per sub-env
(one sub-env's state can be broadcast to all, to roll out candidates side by side).

``params`` also takes the nested dict form of ``CrawlerParams`` (what ``EnvSpec.to_json`` writes), validated
field by field: ``gym.make(EnvSpec.from_json(env.spec.to_json()))`` rebuilds the env.

## Version History

* v0: Initial version. Later, without changing ``CrawlerStep-v0``'s trajectories (tested bitwise against a
  recording): keyword-only arguments (the defaults live in ``CrawlerStepConfig``), ``randomization`` and
  ``CrawlerStepRandomized-v0``, ``get_state`` / ``set_state``, copies that continue mid-episode, ``params`` as a
  nested dict, the vector env's ``autoreset_mode``. The reset options gained the randomization names; the
  generator draws nothing more while the randomization is off. The physics moved to general terrain (the step
  is a ``Terrain``) with the step's v0 contact rules kept; ``smooth_step_corners=True`` selects the continuous
  corner rules that general terrains use (continuous normals and depths at the rounded edge, tangential
  displacement projected when a contact's surface turns): the constant-speed threshold is 162.65 mm with both,
  climb trajectories differ by a few mm. A future -v1 may make them the default.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, get_type_hints

import gymnasium as gym
import numba as nb
import numpy as np
from gymnasium import spaces

from ..physics import DEFAULT_PARAMS, BatchSimulator, CrawlerParams, Friction
from ..physics.geometry import wheels
from ..physics.parameters import MU_MAX, check_range
from .randomization import DRAW_ORDER, OBS_NAMES, DomainRandomization, RandomizedTaskMixin, parse_draw_option

#: Registered episode limit [steps] (30 s at the default 50 Hz control).
MAX_EPISODE_STEPS = 1500
#: mu_s / mu_d of both of the paper's friction pairs (Table 2: concrete 1.44 / 1.2, tile 0.6 / 0.5).
MU_S_PER_MU_D = 1.2

#: Observation bounds, see the module docstring's table.
OBS_LOW = np.array([-math.pi, -10.0, -2.0, -2.0, -1.0, -1.0, -1.0, 0.0, 0.0])
OBS_HIGH = np.array([math.pi, 10.0, 2.0, 2.0, 1.0, 1.0, 1.0, 0.5, 1.0])
#: Components that get sensor noise: all but the command (the controller knows what it sent).
OBS_NOISY = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0])

#: Allowed values of the reset options (and of the draw ranges).
STEP_HEIGHT_LIMITS = (0.0, 0.4)
START_GAP_LIMITS = (0.0, 1.0)
MU_D_LIMITS = (0.0, MU_MAX / MU_S_PER_MU_D)  # so that mu_s = 1.2 mu_d stays within Friction's [0, MU_MAX]
RESET_OPTIONS = ("step_height", "step_friction", "ground_friction", "start_gap", *DRAW_ORDER)

#: Reward terms, in the order of ``CrawlerStepTask.step``'s ``terms`` columns.
REWARD_TERMS = ("forward", "height", "ctrl", "success", "failure")
#: The ``CrawlerStepConfig`` field that weights each reward term (same order as ``REWARD_TERMS``).
REWARD_WEIGHTS = ("forward_reward_weight", "height_reward_weight", "ctrl_cost_weight", "success_reward",
                  "failure_penalty")  # fmt: skip
_TERM_KEYS = tuple(f"reward_{t}" for t in REWARD_TERMS)
#: Flags of ``CrawlerStepTask.step`` (besides success).
FAIL_FLAGS = ("tipped", "backed_off", "diverged")
#: Scenario of an episode, the reset ``info`` (and part of every step's ``info``).
SCENARIO_KEYS = ("step_height", "step_mu_s", "step_mu_d", "ground_mu_s", "ground_mu_d", "start_gap")
#: Columns of ``CrawlerStepTask.scenario`` (and of the rows ``CrawlerStepTask.draw`` returns), by name.
SC_HEIGHT, SC_STEP_MU_S, SC_STEP_MU_D, SC_GROUND_MU_S, SC_GROUND_MU_D, SC_GAP = range(len(SCENARIO_KEYS))
#: The ``info`` keys of the domain randomization draws (present when it is enabled), in ``DRAW_ORDER``.
RAND_KEYS = tuple(f"rand_{name}" for name in DRAW_ORDER)
#: The scenario columns of ``BatchSimulator.fric``'s (ground, step top, step face) x (mu_s, mu_d).
_FRICTION_COLUMNS = np.array([[SC_GROUND_MU_S, SC_GROUND_MU_D], [SC_STEP_MU_S, SC_STEP_MU_D],
                              [SC_STEP_MU_S, SC_STEP_MU_D]])  # fmt: skip
#: ``climbed()`` tests a 128-point sample of the belt outline; the exact belt (hull of the wheels) lies less than
#: a millimetre outside that sample, so "exact belt beyond the face minus this margin [m]" is a safe pre-check.
_BEYOND_MARGIN = 0.01


def _range(name: str, value: Sequence[float], limits: tuple[float, float]) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a (low, high) pair within [{limits[0]:g}, {limits[1]:g}], got {value!r}"
        ) from None
    check_range(f"{name}[0]", lo, *limits)
    check_range(f"{name}[1]", hi, lo, limits[1])
    return lo, hi


class UnknownArgumentError(ValueError, TypeError):
    """An unknown constructor argument: a ``ValueError`` (bad input, one line naming it and the allowed ones) that
    is also the ``TypeError`` Python raises for an unexpected keyword, so callers that catch either keep working."""


def coerce_dataclass(value: Any, cls: type, name: str) -> Any:
    """``value`` as a ``cls`` dataclass: an instance passes; a (nested) dict, e.g. the ``dataclasses.asdict``
    form that ``EnvSpec.to_json`` writes, is built field by field with ``cls``'s own validation. Errors are one
    line naming the nested field (``params.geometry.mass must be in ...``, ``params.motor: unknown field ...``)."""
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a {cls.__name__} or a dict of its fields, got {type(value).__name__}")
    hints = get_type_hints(cls)
    allowed = [f.name for f in fields(cls)]
    kwargs: dict[str, Any] = {}
    for key, item in value.items():
        if key not in allowed:
            raise ValueError(f"{name}: unknown field {key!r}; allowed: {', '.join(allowed)}")
        typ = hints[key]
        if typ is Friction and not isinstance(item, Mapping):
            item = Friction.coerce(item, f"{name}.{key}")  # a (mu_s, mu_d) pair
        elif isinstance(typ, type) and is_dataclass(typ):
            item = coerce_dataclass(item, typ, f"{name}.{key}")
        elif isinstance(item, list):
            item = tuple(item)  # JSON has no tuples
        kwargs[key] = item
    try:
        return cls(**kwargs)
    except ValueError as exc:  # the dataclasses name their fields "Class.field": name them by their path
        msg = str(exc)
        prefix = f"{cls.__name__}."
        raise ValueError(f"{name}.{msg[len(prefix):]}" if msg.startswith(prefix) else f"{name}: {msg}") from None


class EnvConfigMixin:
    """What the env configs (``CrawlerStepConfig``, ``TerrainTaskConfig``) share: construction from an env's
    keyword arguments and the control period. Needs the dataclass fields ``frame_skip`` and ``params``."""

    frame_skip: int
    params: CrawlerParams

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any], owner: str | None = None):
        """The config of an env's keyword arguments; an unknown name is a one-line ``ValueError`` naming it and
        the allowed ones (instead of ``TypeError``)."""
        # Sorted: the fields come from several bases (EpisodeRules first), so their order says nothing.
        allowed = sorted(f.name for f in fields(cls))  # type: ignore[arg-type]
        for key in kwargs:
            if key not in allowed:
                raise UnknownArgumentError(
                    f"{owner or cls.__name__} got an unknown argument {key!r}; allowed: {', '.join(allowed)}"
                )
        return cls(**kwargs)

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per env step."""
        return self.frame_skip * self.params.dt

    @property
    def render_fps(self) -> int | float:
        fps = 1.0 / self.control_dt
        return int(round(fps)) if abs(fps - round(fps)) < 1e-9 else fps


@dataclass(frozen=True)
class EpisodeRules:
    """The reward weights and episode ends every crawler task shares (``CrawlerStepConfig``, ``TerrainTaskConfig``):
    the one home of their defaults and allowed ranges. The reward terms are ``REWARD_TERMS`` weighted by the fields
    ``REWARD_WEIGHTS`` names; an episode fails when the pitch passes ``max_pitch_deg`` (the tip-over rule) or when
    its CG backs off more than ``max_backoff`` [m] behind its start."""

    forward_reward_weight: float = 10.0
    height_reward_weight: float = 10.0
    ctrl_cost_weight: float = 0.01
    success_reward: float = 10.0
    # Subtracted once when an episode fails; 0 in the stage-3 recipes (configs/ppo_tall_stage3.yaml), so that a
    # tipped attempt earns what a wait in front of the step earns.
    failure_penalty: float = 10.0
    max_pitch_deg: float = 80.0
    max_backoff: float = 0.3

    def _check_episode_rules(self) -> None:
        """Validate (and coerce to float) the fields above; called by the subclasses' ``__post_init__``."""
        for name in REWARD_WEIGHTS:
            object.__setattr__(self, name, check_range(name, getattr(self, name), 0.0, 1e6))
        object.__setattr__(self, "max_pitch_deg", check_range("max_pitch_deg", self.max_pitch_deg, 1.0, 180.0))
        object.__setattr__(self, "max_backoff", check_range("max_backoff", self.max_backoff, 0.0, 10.0))


@dataclass(frozen=True)
class CrawlerStepConfig(EpisodeRules, EnvConfigMixin):
    """The validated constructor arguments shared by the single and the vector env (see the module docstring).

    The one home of their defaults: both envs take these fields as keyword arguments (``CrawlerStepEnv(**kw)``,
    ``CrawlerStepVectorEnv(num_envs, **kw)``) and pass them here by name (``from_kwargs``); variants are
    ``dataclasses.replace(config, ...)``."""

    frame_skip: int = 20
    step_height_range: tuple[float, float] = (0.10, 0.20)
    step_mu_d_range: tuple[float, float] = (1.0, 1.4)
    ground_mu_d_range: tuple[float, float] = (0.4, 0.6)
    start_gap_range: tuple[float, float] = (0.10, 0.35)
    obs_noise: float = 0.0
    params: CrawlerParams = field(default=DEFAULT_PARAMS)
    randomization: DomainRandomization = field(default_factory=DomainRandomization)
    # Off: v0's calibrated step-edge contact rules (bitwise the recorded trajectories and what the shipped policies
    # trained on); on: issue 10.4's continuous corner rules (``Terrain.smooth_corners``), same 162.65 mm threshold.
    smooth_step_corners: bool = False

    def __post_init__(self) -> None:
        fs = self.frame_skip
        if isinstance(fs, bool) or not isinstance(fs, (int, np.integer)) or not 1 <= fs <= 10_000:
            raise ValueError(f"frame_skip must be an int in [1, 10000], got {fs!r}")
        object.__setattr__(self, "frame_skip", int(fs))
        for name, limits in (
            ("step_height_range", STEP_HEIGHT_LIMITS),
            ("step_mu_d_range", MU_D_LIMITS),
            ("ground_mu_d_range", MU_D_LIMITS),
            ("start_gap_range", START_GAP_LIMITS),
        ):
            object.__setattr__(self, name, _range(name, getattr(self, name), limits))
        self._check_episode_rules()
        object.__setattr__(self, "obs_noise", check_range("obs_noise", self.obs_noise, 0.0, 10.0))
        if self.params is None:
            object.__setattr__(self, "params", DEFAULT_PARAMS)
        # A dict is the nested form that EnvSpec.to_json / from_json round-trips.
        object.__setattr__(self, "params", coerce_dataclass(self.params, CrawlerParams, "params"))
        object.__setattr__(self, "randomization", DomainRandomization.coerce(self.randomization))
        if not isinstance(self.smooth_step_corners, (bool, np.bool_)):
            raise ValueError(f"smooth_step_corners must be True or False, got {self.smooth_step_corners!r}")
        object.__setattr__(self, "smooth_step_corners", bool(self.smooth_step_corners))



def make_spaces() -> tuple[spaces.Box, spaces.Box]:
    """The single env's (observation_space, action_space)."""
    obs = spaces.Box(OBS_LOW.astype(np.float32), OBS_HIGH.astype(np.float32), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    return obs, act


def parse_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validated reset options: floats for heights and gaps, ``Friction`` for the pairs."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict with keys from {RESET_OPTIONS}, got {options!r}")
    out: dict[str, Any] = {}
    for key, value in options.items():
        if key == "step_height":
            out[key] = check_range("options['step_height']", value, *STEP_HEIGHT_LIMITS)
        elif key == "start_gap":
            out[key] = check_range("options['start_gap']", value, *START_GAP_LIMITS)
        elif key in ("step_friction", "ground_friction"):
            out[key] = Friction.coerce(value, f"options['{key}']")
        elif key in DRAW_ORDER:
            out[key] = parse_draw_option(key, value)
        else:
            raise ValueError(f"unknown reset option {key!r}; allowed options: {', '.join(RESET_OPTIONS)}")
    return out


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """(n,) float64 normalised commands from an action of ``shape``: finite values are clipped to [-1, 1]."""
    if isinstance(action, np.ndarray) and action.dtype in _ACTION_DTYPES:
        a = action  # the clip reads float32 / float64 as they are (float32 -> float64 is exact): no converted copy
    else:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a float array of shape {shape}, got {action!r}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got shape {a.shape}: {action!r}")
    out = np.empty(a.size)
    if not _clip_unit(a.reshape(-1), out):
        raise ValueError(f"action must be finite (a normalised belt speed in [-1, 1]), got {action!r}")
    return out


#: Action dtypes that ``check_action`` clips without converting them first.
_ACTION_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


@nb.njit(cache=True)
def _clip_unit(a, out):
    """Clip ``a`` to [-1, 1] into ``out``; False if any value is NaN or infinite."""
    for i in range(a.shape[0]):
        v = a[i]
        if not math.isfinite(v):
            return False
        out[i] = min(max(v, -1.0), 1.0)
    return True


@nb.njit(cache=True)
def _observe(state, belt, cmd, scen, whl, off, inv_umax, obs):
    """Raw observations (B, 9), unclipped. The belt is the convex hull of the wheels (body frame, nominal CG; ``off``
    (B, 2) shifts them to each crawler's CG), so its front-most point is the front-most point of a wheel. ``cmd``:
    the last command sent [m/s at the nominal max speed]."""
    for b in range(state.shape[0]):
        x, z, th, vx, vz, w = state[b, 0], state[b, 1], state[b, 2], state[b, 3], state[b, 4], state[b, 5]
        c, s = math.cos(th), math.sin(th)
        front = -1e30
        for k in range(whl.shape[0]):
            front = max(front, x + c * (whl[k, 0] + off[b, 0]) - s * (whl[k, 1] + off[b, 1]) + whl[k, 2])
        obs[b, 0] = th
        obs[b, 1] = w
        obs[b, 2] = c * vx + s * vz
        obs[b, 3] = -s * vx + c * vz
        obs[b, 4] = cmd[b] * inv_umax
        obs[b, 5] = belt[b, 1] * inv_umax
        obs[b, 6] = scen[b, 0] - front
        obs[b, 7] = scen[b, 1]
        obs[b, 8] = z


@nb.njit(cache=True)
def _clip32(raw, low, high, out):
    for b in range(raw.shape[0]):
        for j in range(raw.shape[1]):
            out[b, j] = min(max(raw[b, j], low[j]), high[j])


@nb.njit(cache=True)
def _observe_clip32(state, belt, cmd, scen, whl, off, inv_umax, raw, low, high, out):
    """``_observe`` then ``_clip32`` in one call: the observation of crawlers without sensor errors."""
    _observe(state, belt, cmd, scen, whl, off, inv_umax, raw)
    _clip32(raw, low, high, out)


@nb.njit(cache=True)
def _write_frictions(rows, ids, fric):
    """``fric[ids[j]]`` = (ground, step top, step face) (mu_s, mu_d) pairs of scenario ``rows[j]`` (the step's pair
    for top and face), if every id indexes ``fric`` and every pair has 0 <= mu_d <= mu_s <= MU_MAX (``Friction``'s
    ranges); else False, none written."""
    for j in range(rows.shape[0]):
        if not 0 <= ids[j] < fric.shape[0]:  # compiled code does not check its indices
            return False
        if not (0.0 <= rows[j, SC_GROUND_MU_D] <= rows[j, SC_GROUND_MU_S] <= MU_MAX
                and 0.0 <= rows[j, SC_STEP_MU_D] <= rows[j, SC_STEP_MU_S] <= MU_MAX):  # fmt: skip
            return False
    for j in range(rows.shape[0]):
        i = ids[j]
        fric[i, 0, 0], fric[i, 0, 1] = rows[j, SC_GROUND_MU_S], rows[j, SC_GROUND_MU_D]
        for k in (1, 2):
            fric[i, k, 0], fric[i, k, 1] = rows[j, SC_STEP_MU_S], rows[j, SC_STEP_MU_D]
    return True


@nb.njit(cache=True)
def _start_episodes(ids, rows, state, last_act, last_cmd, scenario, x_start, prev):
    """The task's bookkeeping of crawlers ``ids`` placed at the start of scenarios ``rows``: nothing sent yet, the
    scenario, the start and the last CG position."""
    for j in range(ids.shape[0]):
        i = ids[j]
        last_act[i] = 0.0
        last_cmd[i] = 0.0
        scenario[i, :] = rows[j, :]
        x_start[i] = state[i, 0]
        prev[i, 0] = state[i, 0]
        prev[i, 1] = state[i, 1]


@nb.njit(cache=True)
def _command(act, applied, max_speed, umax, last_act, last_cmd, belt):
    """Store the normalised actions ``act`` (B,) and the observed command (``act * max_speed``, the nominal max
    speed) and set the belt commands to the ``applied`` fractions (the latency queue's output) of each crawler's
    own ``umax``."""
    for b in range(act.shape[0]):
        last_act[b] = act[b]
        last_cmd[b] = act[b] * max_speed
        belt[b, 2] = applied[b] * umax[b]


@nb.njit(cache=True)
def _assess(state, scen, status, whl, off, act, prev, x_start, weights, max_pitch, max_backoff, terms, flags,
            reward, success, terminated):  # fmt: skip
    """Per crawler: reward terms (forward, height, ctrl, success = 0, failure), reward and flags (climb candidate,
    tipped, backed off, diverged, failed) as if not climbed (``CrawlerStepTask.step`` corrects climbed rows);
    updates ``prev`` (B, 2) to the current CG, clears ``success`` and sets ``terminated`` to the failures.
    ``weights``: forward, height, ctrl, success, failure. Returns the numbers of climb candidates and of diverged
    crawlers (what needs more work)."""
    candidates = 0
    diverged = 0
    for b in range(state.shape[0]):
        x, z, th = state[b, 0], state[b, 1], state[b, 2]
        terms[b, 0] = weights[0] * (x - prev[b, 0])
        terms[b, 1] = weights[1] * (z - prev[b, 1])
        terms[b, 2] = -weights[2] * act[b] * act[b]
        terms[b, 3] = 0.0
        prev[b, 0] = x
        prev[b, 1] = z
        c, s = math.cos(th), math.sin(th)
        rear = 1e30
        for k in range(whl.shape[0]):
            rear = min(rear, x + c * (whl[k, 0] + off[b, 0]) - s * (whl[k, 1] + off[b, 1]) - whl[k, 2])
        flags[b, 0] = status[b] == 0 and rear > scen[b, 0] - _BEYOND_MARGIN
        flags[b, 1] = abs(th) > max_pitch
        flags[b, 2] = x < x_start[b] - max_backoff
        flags[b, 3] = status[b] != 0
        flags[b, 4] = flags[b, 1] or flags[b, 2] or flags[b, 3]
        terms[b, 4] = -weights[4] if flags[b, 4] else 0.0
        reward[b] = terms[b, 0] + terms[b, 1] + terms[b, 2] + terms[b, 4]
        success[b] = False
        terminated[b] = flags[b, 4]
        candidates += flags[b, 0]
        diverged += flags[b, 3]
    return candidates, diverged


def generator_state(rng: np.random.Generator | None) -> dict[str, Any] | None:
    """A copy of ``rng``'s bit-generator state (None for None), restored by ``generator_from_state``."""
    return None if rng is None else copy.deepcopy(rng.bit_generator.state)


def generator_from_state(state: Mapping[str, Any] | None) -> np.random.Generator | None:
    if state is None:
        return None
    try:
        bit_generator = getattr(np.random, state["bit_generator"])()
        bit_generator.state = state
    except (AttributeError, KeyError, TypeError, ValueError):
        raise ValueError(f"state['rng'] entries must be numpy bit-generator states, got {state!r}") from None
    return np.random.Generator(bit_generator)


class CrawlerStepTask(RandomizedTaskMixin):
    """Scenario draws, observation, reward and termination of ``B`` crawlers, batch-first, on one
    ``BatchSimulator(B)``. Used by ``CrawlerStepEnv`` (B = 1) and ``CrawlerStepVectorEnv`` (B = num_envs). The
    domain randomization is ``RandomizedTaskMixin``'s (shared with the terrain envs' ``TerrainTask``)."""

    #: The ``BatchSimulator`` arrays that make up a crawler's dynamic state: CG state, belt (phase, speed,
    #: command), contact displacements and states (free / stick / slip), step, friction, last contact forces,
    #: status, time, and the per-crawler constants (``set_crawler`` values, rest height) with the CG they encode.
    SIM_STATE = ("state", "belt", "xi", "contact", "contact_normal", "edge_corner", "scen", "fric", "out", "status",
                 "time", "cst", "_cg")
    #: The task's own per-crawler bookkeeping: CG at the last step (reward), CG x at the start (backing away),
    #: scenario, last action and command, randomization draws, latency, per-crawler max speed and body offset,
    #: actions waiting in the latency queue.
    TASK_STATE = ("prev", "x_start", "scenario", "_act", "_cmd", "draws", "latency", "umax", "offset", "_queue",
                  "_custom")  # fmt: skip

    def __init__(self, num: int, config: CrawlerStepConfig) -> None:
        self.config = config
        self.num = int(num)
        self.sim = BatchSimulator(self.num, config.params, smooth_step_corners=config.smooth_step_corners)
        p = config.params
        self.max_speed = p.motor.max_speed
        self.wheels = np.ascontiguousarray(np.array(wheels(p.geometry), dtype=np.float64))
        # The front-most orbit point in the body frame: the start gap is measured from it (as ``simulate`` does).
        self.front_body = float(self.sim.orbit.table[:, 0].max())
        self.prev = np.zeros((self.num, 2))
        self.x_start = np.zeros(self.num)
        # Scenario per crawler, columns SCENARIO_KEYS (SC_HEIGHT, ...).
        self.scenario = np.zeros((self.num, len(SCENARIO_KEYS)))
        self._weights = np.array([getattr(config, w) for w in REWARD_WEIGHTS])
        self._max_pitch = math.radians(config.max_pitch_deg)
        self._raw = np.zeros((self.num, len(OBS_NAMES)))
        self._terms = np.zeros((self.num, len(REWARD_TERMS)))
        self._flags = np.zeros((self.num, 5), dtype=np.bool_)
        self._reward = np.zeros(self.num)
        self._success = np.zeros(self.num, dtype=np.bool_)
        self._terminated = np.zeros(self.num, dtype=np.bool_)  # success or failure
        self._act = np.zeros(self.num)  # last normalised action
        self._cmd = np.zeros(self.num)  # last command sent [m/s at the nominal max speed]
        # Domain randomization (draws, latency queue, per-crawler physics): RandomizedTaskMixin. Sensor noise std
        # per component: the scalar obs_noise (all but the command) and the per-component one, in quadrature;
        # with only obs_noise the draws are exactly the older ones.
        rnd = config.randomization
        self._init_randomization(rnd, self.max_speed, OBS_NAMES, config.obs_noise * OBS_NOISY)
        self._noise_legacy = not rnd.noise_std.any()

    # ------------------------------------------------------------------------------------------------ reset
    def draw(self, rng: np.random.Generator, options: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """One episode's scenario row (columns ``SCENARIO_KEYS``) and randomization row (columns ``DRAW_ORDER``)
        from ``rng``, drawn in this order: step height, step mu_d, ground mu_d, start gap, then (only if the
        randomization is enabled) ``draw_randomization``'s draws. Every draw happens even where ``options``
        (already parsed) fix the value, so the generator advances alike."""
        c = self.config
        h = rng.uniform(*c.step_height_range)
        mu_step = rng.uniform(*c.step_mu_d_range)
        mu_ground = rng.uniform(*c.ground_mu_d_range)
        gap = rng.uniform(*c.start_gap_range)
        step = options.get("step_friction") or Friction(MU_S_PER_MU_D * mu_step, mu_step)
        ground = options.get("ground_friction") or Friction(MU_S_PER_MU_D * mu_ground, mu_ground)
        row = np.empty(len(SCENARIO_KEYS))
        row[SC_HEIGHT] = options.get("step_height", h)
        row[SC_STEP_MU_S], row[SC_STEP_MU_D] = step.mu_s, step.mu_d
        row[SC_GROUND_MU_S], row[SC_GROUND_MU_D] = ground.mu_s, ground.mu_d
        row[SC_GAP] = options.get("start_gap", gap)
        return row, self._draw_randomization(rng, options)

    def reset(self, ids: np.ndarray, rows: np.ndarray, draws: np.ndarray | None = None) -> None:
        """Place crawlers ``ids`` at rest before their scenarios ``rows`` (len(ids), len(SCENARIO_KEYS)), with the
        randomization ``draws`` (len(ids), len(DRAW_ORDER); default nominal) applied."""
        sim = self.sim
        ids = np.asarray(ids, dtype=int).reshape(-1)
        rows = np.asarray(rows, dtype=float)
        if rows.shape != (len(ids), len(SCENARIO_KEYS)):
            raise ValueError(f"reset: rows must have the shape ({len(ids)}, {len(SCENARIO_KEYS)}), got {rows.shape}")
        # The frictions as ``BatchSimulator.set_friction`` writes them (ground; step top and face alike), for all
        # rows at once: ``place`` below packs the step terrains of ``ids`` from them (one packing, not one per row
        # and then another). Validated as ``set_friction`` does; the per-row message only where a pair is bad.
        if not _write_frictions(rows, ids, sim.fric):
            sim._ids(ids)  # raises for an id out of range, as set_friction did
            pairs = rows[:, _FRICTION_COLUMNS]
            for ground, step in pairs[:, :2]:
                Friction.coerce(ground, "ground_friction")
                Friction.coerce(step, "step_friction")
            sim.fric[ids] = pairs
        if draws is not None:
            self._apply_draws(ids, np.asarray(draws, dtype=float))
        # The start gap is measured from the belt's front-most point: the nominal one, shifted by the body offset.
        front = self.front_body + self.offset[ids, 0]
        sim.place(step_x=front + rows[:, SC_GAP], step_height=rows[:, SC_HEIGHT], idx=ids, x0=0.0)
        self._reset_randomization(ids)
        _start_episodes(ids, rows, sim.state, self._act, self._cmd, self.scenario, self.x_start, self.prev)

    # ---------------------------------------------------------------------------------------------- state
    def get_state(self, ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Copies of the per-crawler state arrays of crawlers ``ids`` (default all), rows in that order: the
        physics (``sim.<name>`` for ``SIM_STATE``) and the task's bookkeeping (``TASK_STATE``)."""
        sel = slice(None) if ids is None else np.asarray(ids, dtype=int)
        out = {f"sim.{k}": getattr(self.sim, k)[sel].copy() for k in self.SIM_STATE}
        out.update({k.lstrip("_"): getattr(self, k)[sel].copy() for k in self.TASK_STATE})
        return out

    def set_state(self, state: Mapping[str, np.ndarray], ids: np.ndarray | None = None) -> None:
        """Write a ``get_state`` result into crawlers ``ids`` (default all); a state of one row is broadcast."""
        ids = np.arange(self.num) if ids is None else np.asarray(ids, dtype=int).reshape(-1)
        targets = {f"sim.{k}": (self.sim, k) for k in self.SIM_STATE}
        targets.update({k.lstrip("_"): (self, k) for k in self.TASK_STATE})
        if not isinstance(state, Mapping) or sorted(state) != sorted(targets):
            got = sorted(state) if isinstance(state, Mapping) else type(state).__name__
            raise ValueError(f"state['task'] must have the keys {sorted(targets)}, got {got}")
        values = {}
        for key, (owner, attr) in targets.items():
            dest = getattr(owner, attr)
            value = np.asarray(state[key])
            if value.shape[1:] != dest.shape[1:] or value.shape[0] not in (1, len(ids)):
                raise ValueError(
                    f"state['task']['{key}'] must have shape ({len(ids)} or 1, {', '.join(map(str, dest.shape[1:]))})"
                    f", got {value.shape}"
                )
            values[key] = value
        for key, (owner, attr) in targets.items():  # all checked: write
            getattr(owner, attr)[ids] = values[key]

    def episode_values(self) -> dict[str, np.ndarray]:
        """The (B,) per-episode values by ``info`` key: the scenario and, if enabled, the randomization draws
        (views: copy what you keep)."""
        out = {key: self.scenario[:, k] for k, key in enumerate(SCENARIO_KEYS)}
        out.update(self._randomization_values())
        return out

    def scenario_info(self, i: int) -> dict[str, float]:
        """The reset ``info`` of crawler ``i``: its scenario (and its randomization draws, if enabled)."""
        info = dict(zip(SCENARIO_KEYS, self.scenario[i].tolist(), strict=True))
        info.update(self._randomization_info(i))
        return info

    # ---------------------------------------------------------------------------------------- observation
    def observe(self, rngs: Sequence[np.random.Generator] | None = None, ids: np.ndarray | None = None) -> np.ndarray:
        """(B, 9) float32 observations, or (len(ids), 9) of crawlers ``ids``; ``rngs[j]`` draws the sensor noise
        of the j-th returned row (needed if ``noisy``: 9 normals per row, one per component). The episode's bias
        is added too; both before the clip to the observation bounds."""
        sim = self.sim
        if ids is None and not self.noisy and not self.randomized:  # nothing to add before the clip: one call
            out = np.empty(self._raw.shape, dtype=np.float32)
            _observe_clip32(sim.state, sim.belt, self._cmd, sim.scen, self.wheels, self.offset, 1.0 / self.max_speed,
                            self._raw, OBS_LOW, OBS_HIGH, out)  # fmt: skip
            return out
        _observe(sim.state, sim.belt, self._cmd, sim.scen, self.wheels, self.offset, 1.0 / self.max_speed, self._raw)
        raw = self._raw if ids is None else self._raw[ids]
        self._sensor_errors(raw, rngs, ids)
        out = np.empty(raw.shape, dtype=np.float32)
        _clip32(raw, OBS_LOW, OBS_HIGH, out)
        return out

    def _add_noise(self, raw: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        if self._noise_legacy:  # the scalar obs_noise alone: exactly the draws of CrawlerStep-v0
            sigma = self.config.obs_noise
            for j, rng in enumerate(rngs):
                raw[j] += rng.normal(0.0, sigma, size=raw.shape[1]) * OBS_NOISY
        else:
            super()._add_noise(raw, rngs)

    # ----------------------------------------------------------------------------------------------- step
    def step(
        self, act: np.ndarray, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Apply the clipped normalised commands ``act`` (B,), advance ``frame_skip`` substeps.

        ``active`` (B,) bool, default all: rows that are not active (a vector env's sub-envs waiting for their
        next-step autoreset, which then overwrites their state) get zero reward, terms and flags and no warning.
        Returns reward (B,), terminated (B,), success (B,), terms (B, 5) as in ``REWARD_TERMS`` and flags
        (B, 3) as in ``FAIL_FLAGS`` (reused buffers: copy what you keep)."""
        sim = self.sim
        c = self.config
        # Validated and clipped by check_action, so the command is within each crawler's max_speed (a fraction of
        # it: what set_command checks); for the nominal crawler the same product as the observed command.
        _command(act, self._actuate(act), self.max_speed, self.umax, self._act, self._cmd, sim.belt)
        sim.advance(c.frame_skip, check=False)  # a diverged crawler fails its episode instead of raising
        terms, flags, reward = self._terms, self._flags, self._reward
        success, terminated = self._success, self._terminated
        candidates, diverged = _assess(sim.state, sim.scen, sim.status, self.wheels, self.offset, self._act,
                                       self.prev, self.x_start, self._weights, self._max_pitch, c.max_backoff, terms,
                                       flags, reward, success, terminated)  # fmt: skip
        if active is not None:
            idle = ~active
            terms[idle] = 0.0
            flags[idle] = False
            reward[idle] = 0.0
            terminated[idle] = False
        # The climb criterion (``BatchSimulator.climbed``) is costly: only on the rows where the whole belt may be
        # past the face, the same test row by row.
        sel = np.flatnonzero(flags[:, 0]) if candidates else ()
        if len(sel):
            success[sel] = sim.climbed(idx=sel)
            if success.any():
                flags[success, 4] = False  # success wins over a simultaneous failure
                terms[success, 3] = c.success_reward
                terms[success, 4] = 0.0
                reward[success] = terms[success, :4].sum(axis=1)
                terminated[success] = True
        if diverged and flags[:, 3].any():
            bad = np.flatnonzero(flags[:, 3]).tolist()
            gym.logger.warn(f"CrawlerStep: diverged (non-finite physics state or impossible energy) in batch "
                            f"entries {bad}; ending their episodes")  # fmt: skip
        return reward, terminated, success, terms, flags[:, 1:4]

    def step_info(self, i: int, success: np.ndarray, terms: np.ndarray, flags: np.ndarray) -> dict[str, Any]:
        """The single-env ``info`` of crawler ``i`` after ``step``."""
        sim = self.sim
        x, z, th = sim.state[i, :3].tolist()
        info: dict[str, Any] = {"x_position": x, "z_position": z, "pitch": th, "belt_speed": float(sim.belt[i, 1]),
                                "time": float(sim.time[i])}  # fmt: skip
        info.update(zip(_TERM_KEYS, terms[i].tolist(), strict=True))
        info["is_success"] = bool(success[i])
        info.update(zip(FAIL_FLAGS, flags[i].tolist(), strict=True))
        info.update(self.scenario_info(i))
        return info


class SingleEnvRenderMixin:
    """``sim`` / ``dt`` / ``render`` / ``close`` / pickling of a single crawler env (``CrawlerStepEnv``,
    ``CrawlerTerrainEnv``): the renderer (pygame, GL) is built on the first ``render()`` and left out of pickle /
    deepcopy copies, which carry the whole env (mid-episode too). Needs ``render_mode``, ``width``, ``height``,
    ``metadata``, ``task``, ``config`` and ``_last_info``."""

    #: What ``render()`` without a render mode warns.
    _NO_RENDER_MODE_WARNING = "You are calling render method without specifying any render mode."

    @property
    def sim(self) -> BatchSimulator:
        """The underlying ``BatchSimulator(1)``."""
        return self.task.sim

    @property
    def dt(self) -> float:
        """Simulated seconds per step (``frame_skip * params.dt``), as gymnasium's MuJoCo envs define it."""
        return self.config.control_dt

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None  # rebuilt on demand
        return d

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(self._NO_RENDER_MODE_WARNING)
            return None
        if self._renderer is None:
            from .rendering import CrawlerRenderer

            self._renderer = CrawlerRenderer(self.width, self.height, self.render_mode, self.metadata["render_fps"])
        return self._renderer.render(self.task.sim, 0, self._last_info)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class CrawlerStepEnv(SingleEnvRenderMixin, gym.Env[np.ndarray, np.ndarray]):
    """The crawler-climbs-a-step task, one crawler; see the module docstring."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}  # 1 / (20 * 1 ms), set in __init__
    _NO_RENDER_MODE_WARNING = (
        "You are calling render method without specifying any render mode. You can specify the render_mode "
        'at initialization, e.g. gym.make("crawler_gym:CrawlerStep-v0", render_mode="rgb_array")'
    )

    def __init__(
        self, *, render_mode: str | None = None, width: int = 640, height: int = 400, **config: Any
    ) -> None:
        """``config``: any ``CrawlerStepConfig`` field by name (the Arguments table of the module docstring)."""
        self.config = CrawlerStepConfig.from_kwargs(config, "CrawlerStepEnv")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.config.render_fps}
        self.observation_space, self.action_space = make_spaces()
        self.task = CrawlerStepTask(1, self.config)
        self.width, self.height = int(width), int(height)
        self._renderer = None
        self._last_info: dict[str, Any] = {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = parse_options(options)
        row, draws = self.task.draw(self.np_random, opts)
        self.task.reset(np.zeros(1, dtype=int), row[None], draws[None])
        obs = self.task.observe((self.np_random,))[0]
        info = self.task.scenario_info(0)
        self._last_info = info
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._last_info:
            raise RuntimeError("CrawlerStepEnv: call reset() before step()")
        act = check_action(action, (1,))
        reward, terminated, success, terms, flags = self.task.step(act)
        obs = self.task.observe((self.np_random,))[0]
        info = self.task.step_info(0, success, terms, flags)
        self._last_info = info
        if self.render_mode == "human":
            self.render()
        return obs, float(reward[0]), bool(terminated[0]), False, info

    # ---------------------------------------------------------------------------------------------- state
    def get_state(self) -> dict[str, Any]:
        """Everything the rest of the episode depends on, as copies, for planning / model-predictive control:
        ``set_state`` of it (on this env or another one of the same config) continues bitwise as this env would.

        Keys: ``"config"`` (the ``CrawlerStepConfig``), ``"task"`` (``CrawlerStepTask.get_state``: physics state,
        belt phase / speed / command, contact displacements and stick / slip states, step and friction, the
        task's bookkeeping; one row), ``"rng"`` (a list of one bit-generator state: scenario draws and sensor
        noise), ``"info"`` (the last info; empty before the first reset). Wrappers keep their own state (e.g.
        ``TimeLimit``'s step count): to copy a wrapped env whole, ``copy.deepcopy`` it (or pickle it)."""
        return {"config": self.config, "task": self.task.get_state(), "rng": [generator_state(self.np_random)],
                "info": copy.deepcopy(self._last_info)}  # fmt: skip

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a ``get_state`` result (of this env's config); raises ``ValueError`` naming what does not fit."""
        check_state(state, ("config", "task", "rng", "info"), self.config, 1)
        self.task.set_state(state["task"])
        self._np_random = generator_from_state(state["rng"][0])
        self._last_info = copy.deepcopy(dict(state["info"]))


def check_state(state: Any, keys: tuple[str, ...], config: CrawlerStepConfig, rows: int) -> None:
    """One-line ``ValueError`` unless ``state`` is a ``get_state`` result of ``config`` with ``rows`` rows."""
    if not isinstance(state, Mapping) or sorted(state) != sorted(keys):
        got = sorted(state) if isinstance(state, Mapping) else type(state).__name__
        raise ValueError(f"state must be a get_state() result with the keys {sorted(keys)}, got {got}")
    if state["config"] != config:
        raise ValueError("state['config'] differs from this env's config: a state only fits an env of its config")
    if not isinstance(state["rng"], Sequence) or len(state["rng"]) != rows:
        raise ValueError(f"state['rng'] must be a list of {rows} generator states, got {state['rng']!r}")
