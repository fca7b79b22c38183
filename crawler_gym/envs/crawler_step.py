"""CrawlerStep-v0: a planar tracked crawler drives from rest on the ground into one step and has to climb it.

Description
-----------

The crawler of "Fundamental Contact Dynamics Model of a Crawler-Type Vehicle Simulation" (660 mm, 25 kg, belt
contacts with Hunt-Crossley normal and stick-spring / Coulomb tangential forces, ``crawler_gym.physics``) starts
at rest on a plastic tile floor in front of a concrete step. The agent sets the belt speed. Driven slowly (the
paper's quasi-static 0.12 m/s), the crawler climbs steps up to about 161-163 mm: above that its CG never gets
over the step edge. Momentum helps, so a policy that times its speed can climb higher, and one that rushes can
tip over backwards. The physics runs at the paper's 1 ms; the agent acts every ``frame_skip`` substeps (default
20: 50 Hz control).

The task logic (scenario draws, observation, reward, termination) is written once, batch-first, in
``CrawlerStepTask`` (``step_task.py``, with its config ``CrawlerStepConfig``); this single env is its batch of one
(a ``CrawlerEnv``, ``base.py``) and ``CrawlerStepVectorEnv`` its batch of ``num_envs``, so both produce the same
trajectory for the same scenario and actions.

Action Space
------------

``Box(-1, 1, (1,), float32)``: the belt speed command as a fraction of ``params.motor.max_speed`` (0.6 m/s),
positive forward. The belt follows the command rate-limited by ``max_accel`` (1.5 m/s^2). Finite actions
outside [-1, 1] are clipped; NaN or infinite actions and actions of another shape raise ``ValueError``.

Observation Space
-----------------

``Box(low, high, (9,), float32)`` of what the crawler's own sensors give (IMU, belt encoder, a forward range
sensor, its height sensor):

===  ====================================================  =====  ===  ===
Num  Observation                                           Unit   Min  Max
===  ====================================================  =====  ===  ===
0    pitch (nose up positive)                              rad    -pi  pi
1    pitch rate                                            rad/s  -10  10
2    CG velocity along the body x axis (forward)           m/s    -2   2
3    CG velocity along the body z axis (up)                m/s    -2   2
4    belt speed command / max_speed                        --     -1   1
5    actual belt speed / max_speed                         --     -1   1
6    horizontal distance from the belt's front-most point  m      -1   1
     to the step face (negative once past it)
7    step height (the range sensor's reading of the edge)  m      0    0.5
8    CG height above the ground                            m      0    1
===  ====================================================  =====  ===  ===

Values are clipped to these bounds (e.g. the front distance saturates at -1 m, beyond any successful climb,
and at +1 m). With ``obs_noise > 0`` zero-mean Gaussian noise of that standard deviation, in each component's
own unit, is added to every sensed component (all but the command, index 4) before clipping; the
``randomization`` argument adds a standard deviation per component and a per-episode bias (see below).
The command (index 4) is the last command the agent sent (with actuation latency the belt receives it later).

Rewards
-------

``reward = forward + height + ctrl + success + failure``, each term also in ``info`` as ``reward_<term>``:

- ``forward = forward_reward_weight * dx``: forward progress of the CG during the step [m] (default 10 per m,
  about +10 over a whole climb). A difference of positions, so backing up for a run-up is not lost.
- ``height = height_reward_weight * dz``: gain of CG height [m] (default 10 per m).
- ``ctrl = -ctrl_cost_weight * a^2``: a small drive-energy cost of the normalised command (default 0.01).
- ``success = success_reward`` on the step that meets the climb criterion (default +10).
- ``failure = -failure_penalty`` on tipping over or backing away (default -10).

Starting State
--------------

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

Episode End
-----------

1. Termination (success): the physics' climb criterion ``BatchSimulator.climbed()``: the whole belt is beyond
   the step face and on top, level and settled. ``info["is_success"]`` is True.
2. Termination (failure): tipped, ``|pitch| > max_pitch_deg`` (default 80 deg: the climb itself peaks near 50);
   or backed away, the CG more than ``max_backoff`` (default 0.3 m) behind its start; or a non-finite physics
   state (``info["diverged"]``; never seen with the default parameters).
3. Truncation: the registered time limit, ``max_episode_steps = 1500`` steps (``CRAWLER_STEP_MAX_EPISODE_STEPS``;
   30 s at the default 50 Hz, enough for the 0.12 m/s baseline to climb from the largest gap: it needs about
   10 s).

Arguments
---------

>>> import gymnasium as gym
>>> env = gym.make("crawler_gym:CrawlerStep-v0", render_mode="rgb_array", obs_noise=0.0)
>>> obs, info = env.reset(seed=0, options={"step_height": 0.16, "start_gap": 0.2})
>>> envs = gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=64)  # CrawlerStepVectorEnv, one physics batch
>>> from gymnasium.vector import AutoresetMode  # gymnasium's vector wrappers need NEXT_STEP (default: SAME_STEP)
>>> envs = gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=64, autoreset_mode=AutoresetMode.NEXT_STEP)

``gym.make_vec`` also takes ``autoreset_mode`` (``SAME_STEP`` by default; ``NEXT_STEP``;
``DISABLED``): see ``crawler_gym.envs.crawler_step_vector`` for which to use with what.

All arguments are keyword arguments. Every one but ``render_mode``, ``width`` and ``height`` is a field of
``CrawlerStepConfig``, which validates it and holds its default (the one home of the defaults below); an unknown
name raises ``ValueError`` naming it and the allowed ones.

=========================  =============  ==============  ====================================================
Parameter                  Type           Default         Description
=========================  =============  ==============  ====================================================
``frame_skip``             int            20              physics substeps (of ``params.dt`` = 1 ms) per action
``step_height_range``      (float,float)  (0.10, 0.20)    step height draw [m], within [0, 0.4]
``step_mu_d_range``        (float,float)  (1.0, 1.4)      dynamic friction draw of the step; mu_s = 1.2 mu_d
``ground_mu_d_range``      (float,float)  (0.4, 0.6)      dynamic friction draw of the ground; mu_s = 1.2 mu_d
``start_gap_range``        (float,float)  (0.10, 0.35)    front-to-step-face gap draw [m], within [0, 1]
``forward_reward_weight``  float          10.0            reward per metre of CG progress
``height_reward_weight``   float          10.0            reward per metre of CG height gain
``ctrl_cost_weight``       float          0.01            cost per step of the squared normalised command
``success_reward``         float          10.0            bonus on success
``failure_penalty``        float          10.0            penalty on tipping over or backing away
``max_pitch_deg``          float          80.0            tipping threshold [deg]
``max_backoff``            float          0.3             allowed retreat of the CG behind its start [m]
``obs_noise``              float          0.0             std of the Gaussian sensor noise (component units)
``params``                 CrawlerParams  DEFAULT_PARAMS  all physics parameters (or their nested dict)
``randomization``          dataclass      None (off)      per-episode domain randomization (below):
                                                          ``DomainRandomization``, a dict of its fields or None
``smooth_step_corners``    bool           False           step-edge contact rules: v0's, or continuous (below)
``privileged_obs``         bool           False           append what only the simulator knows (below)
``render_mode``            str or None    None            "rgb_array" (640x400x3 uint8 frames) or "human"
                                                          (pygame)
``width``, ``height``      int            640, 400        frame size [px]
=========================  =============  ==============  ====================================================

``metadata["render_fps"]`` is the control rate ``1 / (frame_skip * params.dt)`` (50 by default), so recorded
videos (gymnasium's ``RecordVideo``, needs the ``video`` extra: ``pip install crawler_gym[video]``) play in real
time.

Domain randomization
--------------------

``randomization=DomainRandomization(...)`` (or a dict of its fields; ``crawler_gym.envs.randomization``) draws,
at every reset and from the env's own generator after the scenario, the crawler's mass, pitch inertia, CG
offset, contact k and b, motor max_accel and max_speed (applied through ``BatchSimulator.set_crawler``), an
actuation latency in whole control steps (the belt command stays 0 until the first action arrives) and a
per-episode sensor bias; it also sets a sensor noise std per component. Off by default (nothing more is
drawn: ``CrawlerStep-v0``'s trajectories stay bitwise those of its recording). Every draw is in ``info`` as
``rand_<name>`` (reset and step infos) and ``reset(options={<name>: value})`` fixes it (names:
``randomization.DRAW_ORDER``, e.g. ``mass_scale``, ``latency_steps``, ``obs_bias_pitch``).
``CrawlerStepRandomized-v0`` registers the "everything together" ranges (``randomization.EVERYTHING_TOGETHER``:
every randomization at once; the table is in that module's docstring):

>>> env = gym.make("crawler_gym:CrawlerStepRandomized-v0")
>>> obs, info = env.reset(seed=0, options={"mass_scale": 1.2, "latency_steps": 3})
>>> info["rand_contact_k_scale"]  # drawn from 0.5-2

Privileged observation
----------------------

``privileged_obs=True`` appends 24 columns to the 9 sensed ones (``Box(low, high, (33,), float32)``), what the
simulator knows and a real crawler does not: the input of a teacher policy or of an asymmetric critic, whose
student acts on the first 9 columns alone (they stay bitwise the observation without the option, noise
included). In order (``privileged.PRIVILEGED_OBS_NAMES``):

=======  ==================================================================  =========================
Num      Privileged observation                                              Range
=======  ==================================================================  =========================
9-16     the true (noise- and bias-free) components 0-3 and 5-8 above        as above
17-24    the episode's draws ``mass_scale``, ``inertia_scale``,              scales 0.05-20,
         ``cg_forward_offset``, ``cg_up_offset``, ``contact_k_scale``,       offsets -0.1-0.1 m
         ``contact_b_scale``, ``max_accel_scale``, ``max_speed_scale``
         (nominal 1 and 0 when the randomization is off)
25       ``latency_steps``: the actuation latency [control steps]            0-50
26-28    commands sent and not yet applied, due in 1, 2, 3 steps             -1-1
         (0 where none; a latency above 3 shows its next three)
29-32    step mu_s, step mu_d, ground mu_s, ground mu_d of the scenario      0-5
=======  ==================================================================  =========================

>>> env = gym.make("crawler_gym:CrawlerStepRandomized-v0", privileged_obs=True)
>>> obs, info = env.reset(seed=0)
>>> sensed, privileged = obs[:9], obs[9:]

Copies and states
-----------------

``copy.deepcopy`` and pickle copy an env mid-episode whole (physics, task bookkeeping, generator, wrappers): the
copy continues bitwise as the original would. For planning and model-predictive control without copying
objects, ``env.unwrapped.get_state()`` returns the env's state (physics, belt, contact states, task
bookkeeping, generator) as a dict of copies and ``set_state(state)`` restores it into any env of the same
config; ``CrawlerStepVectorEnv.get_state(indices)`` / ``set_state(state, indices)`` do the same per sub-env
(one sub-env's state can be broadcast to all, to roll out candidates side by side).

``params`` also takes the nested dict form of ``CrawlerParams`` (what ``EnvSpec.to_json`` writes), validated
field by field: ``gym.make(EnvSpec.from_json(env.spec.to_json()))`` rebuilds the env.

Version History
---------------

* v0: Initial version. Later, without changing ``CrawlerStep-v0``'s trajectories (tested bitwise against a
  recording): keyword-only arguments (the defaults live in ``CrawlerStepConfig``), ``randomization`` and
  ``CrawlerStepRandomized-v0``, ``get_state`` / ``set_state``, copies that continue mid-episode, ``params`` as a
  nested dict, the vector env's ``autoreset_mode``. The reset options gained the randomization names; the
  generator draws nothing more while the randomization is off. The physics moved to general terrain (the step
  is a ``Terrain``) with the step's v0 contact rules kept; ``smooth_step_corners=True`` selects the continuous
  corner rules that general terrains use (continuous normals and depths at the rounded edge, tangential
  displacement projected when a contact's surface turns): the constant-speed threshold is 162.65 mm with both,
  climb trajectories differ by a few mm. A future -v1 may make them the default. ``privileged_obs`` (off by
  default) appends the privileged observation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .base import CrawlerEnv
from .config import FAIL_FLAGS, REWARD_TERMS
from .privileged import PRIVILEGED_OBS_NAMES
from .randomization import OBS_NAMES
from .step_task import (
    CRAWLER_STEP_MAX_EPISODE_STEPS,
    MU_D_LIMITS,
    MU_S_PER_MU_D,
    OBS_HIGH,
    OBS_LOW,
    RESET_OPTIONS,
    SCENARIO_KEYS,
    START_GAP_LIMITS,
    STEP_HEIGHT_LIMITS,
    CrawlerStepConfig,
    CrawlerStepTask,
    make_spaces,
    parse_options,
)

#: The old name of ``CRAWLER_STEP_MAX_EPISODE_STEPS``, for code that still imports it from here.
MAX_EPISODE_STEPS = CRAWLER_STEP_MAX_EPISODE_STEPS

# What users of the env read (limits, spaces, info keys, the config); the task's code is step_task's.
__all__ = [
    "CRAWLER_STEP_MAX_EPISODE_STEPS",
    "FAIL_FLAGS",
    "MAX_EPISODE_STEPS",
    "MU_D_LIMITS",
    "MU_S_PER_MU_D",
    "OBS_HIGH",
    "OBS_LOW",
    "OBS_NAMES",
    "PRIVILEGED_OBS_NAMES",
    "RESET_OPTIONS",
    "REWARD_TERMS",
    "SCENARIO_KEYS",
    "START_GAP_LIMITS",
    "STEP_HEIGHT_LIMITS",
    "CrawlerStepConfig",
    "CrawlerStepEnv",
    "CrawlerStepTask",
]


class CrawlerStepEnv(CrawlerEnv):
    """The crawler-climbs-a-step task, one crawler; see the module docstring.

    ``get_state()`` keys: ``"config"`` (the ``CrawlerStepConfig``), ``"task"`` (``CrawlerStepTask.get_state``:
    physics state, belt phase / speed / command, contact displacements and stick / slip states, step and friction,
    the task's bookkeeping; one row), ``"rng"`` (a list of one bit-generator state: scenario draws and sensor
    noise) and ``"info"`` (the last info; empty before the first reset)."""

    _NO_RENDER_MODE_WARNING = (
        "You are calling render method without specifying any render mode. You can specify the render_mode "
        'at initialization, e.g. gym.make("crawler_gym:CrawlerStep-v0", render_mode="rgb_array")'
    )

    def __init__(self, *, render_mode: str | None = None, width: int = 640, height: int = 400, **config: Any) -> None:
        """``config``: any ``CrawlerStepConfig`` field by name (the Arguments table of the module docstring)."""
        cfg = CrawlerStepConfig.from_kwargs(config, "CrawlerStepEnv")
        super().__init__(cfg, render_mode=render_mode, width=width, height=height)

    # ----------------------------------------------------------------------------------------------- hooks
    def _make_spaces(self) -> tuple[Any, Any]:
        return make_spaces(self.config.privileged_obs)

    def _make_task(self) -> CrawlerStepTask:
        return CrawlerStepTask(1, self.config)

    def _parse_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        return parse_options(options)

    def _draw_scenario(self, seed: int | None, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        return self.task.draw(self.np_random, options)
