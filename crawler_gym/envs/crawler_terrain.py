"""CrawlerStairs-v0, CrawlerTerrain-v0 and CrawlerTerrain-v1: the crawler of ``CrawlerStep-v0`` on general terrain.

Description
-----------

The same planar tracked crawler, physics and control as ``CrawlerStep-v0`` (``crawler_gym.envs.crawler_step``),
on a terrain of its own per episode (``crawler_gym.physics.terrain``):

- ``CrawlerStairs-v0`` (``kind="stairs"``): a flight of 3-5 steps, rise 0.10-0.20 m and run (tread depth)
  0.25-0.45 m drawn per episode (building codes allow rises up to about 0.18-0.20 m and runs from about 0.25 m;
  the crawler's constant-speed limit on one step is 163 mm). Success: settled on the top landing.
- ``CrawlerTerrain-v0`` (``kind="course"``): a seeded procedural course (``terrain.procedural_course``) of
  ``course_length`` (5 m) of steps up and down, slopes up to 30 deg, ditches and friction patches at a drawn
  (uniform in ``difficulty_range``) or fixed ``difficulty``. Success: the CG reaches the goal, the course's end
  (``course_start + course_length`` = 6 m from the start); progress reward.
- ``CrawlerTerrain-v1``: the same course on the extended difficulty scale (``course_scale="extended"``,
  ``terrain.COURSE_RANGES_EXTENDED``): at the top level steps up to 0.24 m (past the 200 mm a privileged planner
  climbs on one step), drops to 0.35 m, concrete slopes to 40 deg, ditches 0.45 m wide and 0.25 m deep, patches
  down to mu_d 0.15. ``-v0`` saturates (a constant 0.45 m/s finishes 19 of 20 courses at difficulty 1); ``-v1``
  grades climbing controllers (docs: the ceilings page).

All are registered from the entry points of this module with the ``kind`` keyword (as gymnasium registers
``BipedalWalkerHardcore-v3``). The task is ``TerrainTask`` (``terrain_task.py``, with its config
``TerrainTaskConfig``), batch-first: this single env is its batch of one (a ``CrawlerEnv``, ``base.py``) and
``CrawlerTerrainVectorEnv`` its batch of ``num_envs`` (a ``BatchedVectorEnv``, one physics call), as for
``CrawlerStep-v0``.

Action Space
------------

``Box(-1, 1, (1,), float32)``: the belt speed command as a fraction of ``max_speed`` (0.6 m/s), as in
``CrawlerStep-v0`` (finite values clipped, NaN / inf / wrong shape raise ``ValueError``).

Observation Space
-----------------

``Box(low, high, (7 + scan_points,), float32)`` (23 by default):

=====  =====================================================================  =====  ====  ===
Num    Observation                                                            Unit   Min   Max
=====  =====================================================================  =====  ====  ===
0      pitch (nose up positive)                                               rad    -pi   pi
1      pitch rate                                                             rad/s  -10   10
2      CG velocity along the body x axis                                      m/s    -2    2
3      CG velocity along the body z axis                                      m/s    -2    2
4      belt speed command / max_speed                                         --     -1    1
5      actual belt speed / max_speed                                          --     -1    1
6      CG height above the terrain directly below the CG                      m      0     1
7 ...  height scan: terrain height minus CG height at ``scan_points`` points  m      -1.5  1.5
=====  =====================================================================  =====  ====  ===

The scan samples are at horizontal distances ``scan_start + linspace(0, scan_length, scan_points)`` ahead of the
CG (0.1-1.5 m by default), as legged-robot envs (legged_gym ``_get_heights``) sample the terrain around the
robot; heights are the profile's (at a vertical face, the height beyond it). ``obs_noise`` adds Gaussian noise of
that std to components 0-3, 5, 6 (in their units) and ``scan_noise`` to the scan, before clipping; the
``randomization`` argument adds a standard deviation per component and a per-episode bias (see below). The
components' names (``randomization.TERRAIN_OBS_NAMES``) are ``pitch``, ``pitch_rate``, ``forward_velocity``,
``vertical_velocity``, ``belt_command``, ``belt_speed``, ``cg_height`` and ``height_scan`` (all scan samples). The
command (index 4) is the last command the agent sent (with actuation latency the belt receives it later).

Rewards
-------

``reward = forward + height + ctrl + success + failure`` with ``CrawlerStep-v0``'s terms and default weights, each
in ``info`` as ``reward_<term>``: ``forward`` = 10 per m of CG progress (the course's progress reward),
``height`` = 10 per m of CG height gain (on a course a drop gives it back), ``ctrl`` = -0.01 a^2,
``success`` = +10, ``failure`` = -10.

Starting State
--------------

At rest on flat ground (each crawler's rest pose), CG at x = 0, belt stopped. Stairs: the first face lies
``start_gap`` (0.10-0.35 m) ahead of the belt's front-most point; courses start flat up to x = 1 m. Reset
options: stairs ``n_steps``, ``rise``, ``run``, ``start_gap``, ``level``; course ``course_seed``, ``difficulty``,
``level``; both every randomization draw (``terrain_task.DRAW_ORDER``: ``mass_scale``, ..., ``latency_steps``,
``obs_bias_<name>``). Unknown keys or values out of range raise ``ValueError``.

Episode End
-----------

1. Termination (success): stairs: the whole belt beyond the last face, on the top landing, level and settled
   (the step env's climb criterion, ``climb_criterion``, at the top); course: CG x >= the goal.
2. Termination (failure): tipped (``|pitch| > 80 deg``), backed away (CG 0.3 m behind its start) or diverged
   (non-finite or impossible physics state, or more terrain corners under the belt than its
   ``TERRAIN_EDGE_SLOTS`` = 6 edge contact slots).
3. Truncation: ``max_episode_steps`` 2000 (stairs, 40 s: the 0.12 m/s baseline needs ~30 s for 5 long steps)
   or 3000 (course, 60 s: 6 m at 0.12 m/s is 50 s): ``TERRAIN_MAX_EPISODE_STEPS_BY_KIND``.

Curriculum
----------

``curriculum=True`` gives each (sub-)env a terrain level (``curriculum.py``): up after a success, down after a
failure or time-out, on every reset that follows an episode (autoresets included); the level fixes the stair rise
(``rise_range`` split into ``n_levels``) or the course difficulty. ``info["level"]`` reports it.

Arguments
---------

All keyword arguments are ``TerrainTaskConfig`` fields (one home of the defaults), plus ``render_mode``,
``width``, ``height`` (and for the vector env ``num_envs``, ``max_episode_steps``, ``autoreset_mode``).

====================  ==============  ==============================================================================
Parameter             Default         Description
====================  ==============  ==============================================================================
``kind``              "stairs"        "stairs" or "course" (set by the registered id)
``frame_skip``        20              physics substeps (1 ms) per action
``n_steps_range``     (3, 5)          number of stairs, drawn uniformly (inclusive)
``rise_range``        (0.10, 0.20)    stair rise draw [m]
``run_range``         (0.25, 0.45)    stair run draw [m]
``start_gap_range``   (0.10, 0.35)    gap from the belt front to the first face [m]
``difficulty``        None            fixed course difficulty in [0, 1]; None: drawn from ``difficulty_range``
``difficulty_range``  (0.0, 1.0)      course difficulty draw
``course_length``     5.0             course length [m] after ``course_start`` (1 m)
``course_scale``      "standard"      difficulty scale: "standard" (-v0) or "extended" (-v1, set by the id)
``curriculum``        False           terrain levels (see Curriculum), ``n_levels`` 10, ``max_init_level`` 0
``scan_points``       16              height-scan samples; ``scan_start`` 0.1 m, ``scan_length`` 1.4 m
``scan_noise``        0.0             std of the scan noise [m]; ``obs_noise``: proprioception noise std
reward weights        as CrawlerStep  ``forward_reward_weight``, ``height_reward_weight``, ``ctrl_cost_weight``, ...
``max_pitch_deg``     80              tipping threshold [deg]; ``max_backoff`` 0.3 m
``params``            DEFAULT_PARAMS  physics parameters
``randomization``     None (off)      per-episode domain randomization: ``TerrainDomainRandomization``, a dict
                                      of its fields, a ``DomainRandomization`` (converted) or None (below)
====================  ==============  ==============================================================================

>>> import gymnasium as gym
>>> env = gym.make("crawler_gym:CrawlerStairs-v0")
>>> obs, info = env.reset(seed=0, options={"rise": 0.15, "n_steps": 4})
>>> envs = gym.make_vec("crawler_gym:CrawlerTerrain-v0", num_envs=64, curriculum=True)

Domain randomization
--------------------

``randomization=`` is ``CrawlerStep-v0``'s (``crawler_gym.envs.randomization``, one implementation for all envs):
at every reset, from the env's own generator after the level and the terrain, it draws the crawler's mass, pitch
inertia, CG offset, contact k and b, motor max_accel and max_speed (``BatchSimulator.set_crawler``; each crawler
rests in its own pose, the stairs' start gap is measured from its own belt front and the top-landing test uses
its own belt outline), an actuation latency in whole control steps (the belt command stays 0 until the first
action arrives) and a per-episode sensor bias, and it sets a sensor noise std per component. The height scan's
noise model: one independent normal per sample and step (std ``obs_noise_std["height_scan"]``), plus one
per-episode bias shared by all samples (``obs_bias_std["height_scan"]``, a mounting / calibration error). Off by
default (nothing more is drawn: both envs' trajectories stay bitwise those of their recording). Every draw is in
``info`` as ``rand_<name>`` (vector env: arrays with masks) and ``reset(options={<name>: value})`` fixes it.
``CrawlerStairsRandomized-v0`` and ``CrawlerTerrainRandomized-v0`` register the "everything together" ranges
(every randomization at once) with the height scan's noise (``randomization.EVERYTHING_TOGETHER_TERRAIN``):

>>> env = gym.make("crawler_gym:CrawlerStairsRandomized-v0")
>>> obs, info = env.reset(seed=0, options={"mass_scale": 1.2, "latency_steps": 3})
>>> info["rand_contact_k_scale"]  # drawn from 0.5-2

Copies and states
-----------------

``copy.deepcopy`` and pickle copy an env mid-episode whole (physics, terrain, task bookkeeping, curriculum level,
latency queue, generator, wrappers): the copy continues bitwise as the original would. For planning and
model-predictive control without copying objects, ``env.unwrapped.get_state()`` returns the env's state
(physics, belt, contact and edge-contact states, the terrain, the task's bookkeeping, the randomization's draws
and latency queue, the curriculum, the generator) as a dict of copies (the immutable ``Terrain`` objects are
shared) and ``set_state(state)`` restores it into any env of the same config, also one never reset;
``CrawlerTerrainVectorEnv.get_state(indices)`` / ``set_state(state, indices)`` do the same per sub-env (one
sub-env's state can be broadcast to all, to roll out candidates side by side).

Version History
---------------

* v0: Initial version. Later, without changing the trajectories of ``CrawlerStairs-v0`` / ``CrawlerTerrain-v0``
  (tested bitwise against a recording): ``randomization`` and the ``*Randomized-v0`` variants, the randomization
  names as reset options, ``get_state`` / ``set_state``. The generator draws nothing more while the
  randomization is off.
* ``CrawlerTerrain-v1``: the course's extended difficulty scale (``course_scale``); ``-v0`` unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.vector import AutoresetMode

from .base import CrawlerEnv
from .batched_vector_env import BatchedVectorEnv
from .config import FAIL_FLAGS, REWARD_TERMS
from .curriculum import initial_level, next_level
from .terrain_task import (
    TERRAIN_EDGE_SLOTS,
    TERRAIN_MAX_EPISODE_STEPS_BY_KIND,
    TerrainTask,
    TerrainTaskConfig,
    make_spaces,
    parse_options,
)

if TYPE_CHECKING:
    from .rendering import CrawlerRenderer

# What users of the envs read (limits, info keys, the config); the task's code is terrain_task's.
__all__ = [
    "FAIL_FLAGS",
    "REWARD_TERMS",
    "TERRAIN_EDGE_SLOTS",
    "TERRAIN_MAX_EPISODE_STEPS_BY_KIND",
    "CrawlerTerrainEnv",
    "CrawlerTerrainVectorEnv",
    "TerrainTask",
    "TerrainTaskConfig",
]


class CrawlerTerrainEnv(CrawlerEnv):
    """One crawler on stairs or a procedural course; see the module docstring.

    ``get_state()`` keys: ``"config"`` (the ``TerrainTaskConfig``), ``"task"`` (``TerrainTask.get_state``, one
    row: physics state, belt, contact displacements and stick / slip states incl. the edge contacts' corners, the
    terrain, scenario, curriculum level, goal, the randomization's draws and latency queue), ``"rng"`` (a list of
    one bit-generator state: scenario, curriculum and randomization draws, sensor noise), ``"curriculum"`` (the
    level and the last episode's outcome that the next reset moves it by) and ``"info"`` (the last info; empty
    before the first reset)."""

    _EXTRA_STATE_KEYS = ("curriculum",)

    def __init__(self, *, render_mode: str | None = None, width: int = 640, height: int = 400, **config: Any) -> None:
        """``config``: any ``TerrainTaskConfig`` field by name (the Arguments table of the module docstring)."""
        cfg = TerrainTaskConfig.from_kwargs(config, "CrawlerTerrainEnv")
        super().__init__(cfg, render_mode=render_mode, width=width, height=height)
        self._level: int | None = None  # the curriculum level (None: none yet, or the curriculum is off)
        self._stepped = False  # the episode has stepped: the next reset moves the level
        self._success = False  # ... up (success) or down (failure, time-out)

    # ----------------------------------------------------------------------------------------------- hooks
    def _make_spaces(self) -> tuple[Any, Any]:
        return make_spaces(self.config)

    def _make_task(self) -> TerrainTask:
        return TerrainTask(1, self.config)

    def _parse_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        return parse_options(options, self.config)

    def _draw_scenario(self, seed: int | None, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        if c.curriculum:  # the level of this episode first (it shapes the scenario)
            if self._level is None or seed is not None:
                self._level = initial_level(self.np_random, c.max_init_level)
            elif self._stepped:
                self._level = next_level(self._level, self._success, c.n_levels, self.np_random)
        return self.task.draw(self.np_random, options, self._level or 0)

    def _after_reset(self, row: np.ndarray) -> None:
        self._level = int(row[-1]) if self.config.curriculum else None
        self._stepped, self._success = False, False

    def _after_step(self, success: bool) -> None:
        self._stepped = True
        self._success = success

    # ---------------------------------------------------------------------------------------------- state
    def _extra_state(self) -> dict[str, Any]:
        return {"curriculum": {"level": self._level, "stepped": self._stepped, "success": self._success}}

    def _check_extra_state(self, state: Mapping[str, Any]) -> None:
        cur = state["curriculum"]
        if not isinstance(cur, Mapping) or sorted(cur) != ["level", "stepped", "success"]:
            raise ValueError(f"state['curriculum'] must be a dict with the keys level, stepped, success, got {cur!r}")

    def _set_extra_state(self, state: Mapping[str, Any]) -> None:
        cur = state["curriculum"]
        self._level = None if cur["level"] is None else int(cur["level"])
        self._stepped, self._success = bool(cur["stepped"]), bool(cur["success"])


class CrawlerTerrainVectorEnv(BatchedVectorEnv):
    """``num_envs`` crawlers on their own terrains, one physics batch, with ``CrawlerStepVectorEnv``'s conventions
    (both ``BatchedVectorEnv`` subclasses): sub-env ``i`` seeded ``s + i`` follows the single env seeded ``s + i``;
    ``autoreset_mode`` SAME_STEP (default), NEXT_STEP or DISABLED with the same infos layout (``final_obs`` /
    ``final_info`` and masks); partial resets with ``reset(options={"reset_mask": mask})``; the time limit
    ``max_episode_steps``. With ``curriculum=True`` each sub-env's level moves on each of its resets after an
    episode (autoresets included). With ``randomization`` each sub-env draws its own crawler at each reset from its
    own generator (``rand_<name>`` info arrays with masks); ``get_state`` / ``set_state`` per sub-env."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.SAME_STEP}
    REWARD_TERMS = REWARD_TERMS
    FAIL_FLAGS = FAIL_FLAGS
    _WARN_NO_RENDER_MODE = True

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 400,
        **config: Any,
    ) -> None:
        """``config``: any ``TerrainTaskConfig`` field by name, as for ``CrawlerTerrainEnv``; ``max_episode_steps``
        None: the kind's registered limit (``TERRAIN_MAX_EPISODE_STEPS_BY_KIND``)."""
        self._check_num_envs(num_envs)
        self.config = TerrainTaskConfig.from_kwargs(config, "CrawlerTerrainVectorEnv")
        kind_steps = TERRAIN_MAX_EPISODE_STEPS_BY_KIND[self.config.kind]
        steps = kind_steps if max_episode_steps is None else max_episode_steps
        self._check_max_episode_steps(steps, max_episode_steps)
        n = int(num_envs)
        self._stepped = np.zeros(n, dtype=bool)
        self._success = np.zeros(n, dtype=bool)
        self._fresh = np.ones(n, dtype=bool)  # no level yet (or reseeded): the curriculum draws a first one
        self._setup(
            num_envs,
            max_episode_steps=steps,
            autoreset_mode=autoreset_mode,
            render_mode=render_mode,
            width=width,
            height=height,
        )

    @property
    def levels(self) -> np.ndarray:
        """(num_envs,) current curriculum level of every sub-env (0 with the curriculum off)."""
        return self.task.levels.copy()

    # ----------------------------------------------------------------------------------------------- hooks
    def _make_spaces(self) -> tuple[Any, Any]:
        return make_spaces(self.config)

    def _make_task(self) -> TerrainTask:
        return TerrainTask(self.num_envs, self.config)

    def _parse_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        return parse_options(options, self.config)

    def _on_seed(self, i: int) -> None:
        self._fresh[i] = True

    def _after_task_step(self, live: np.ndarray, success: np.ndarray) -> None:
        self._stepped |= live
        self._success[live] = success[live]

    def _reset_scenarios(self, ids: np.ndarray, options: Sequence[dict[str, Any]]) -> None:
        task, c = self.task, self.config
        rows = []
        for i, o in zip(ids, options, strict=True):
            rng = self._rng(i)
            level = int(task.levels[i])
            if c.curriculum:  # as the single env: the level first, then the scenario
                if self._fresh[i]:
                    level = initial_level(rng, c.max_init_level)
                elif self._stepped[i]:
                    level = next_level(level, bool(self._success[i]), c.n_levels, rng)
            rows.append(task.draw(rng, o, level))
        task.reset(ids, np.stack([row for row, _ in rows]), np.stack([d for _, d in rows]))
        self._fresh[ids] = False
        self._stepped[ids] = False
        self._success[ids] = False

    def _render_frame(self, renderer: CrawlerRenderer, i: int) -> np.ndarray:
        return renderer.draw(self.task.sim, i)

    # ---------------------------------------------------------------------------------------------- state
    # get_state / set_state are BatchedVectorEnv's; this env adds its curriculum bookkeeping.
    _EXTRA_STATE_KEYS = ("curriculum",)

    def _extra_state(self, ids: np.ndarray) -> dict[str, Any]:
        """``"curriculum"``: per index ``fresh`` (no level yet), ``stepped`` / ``success`` (what the next reset
        moves the level by); the level itself is in the task's rows."""
        return {
            "curriculum": {
                "fresh": self._fresh[ids].copy(),
                "stepped": self._stepped[ids].copy(),
                "success": self._success[ids].copy(),
            }
        }

    def _check_extra_state(self, state: Mapping[str, Any]) -> None:
        cur = state["curriculum"]
        if not isinstance(cur, Mapping) or sorted(cur) != ["fresh", "stepped", "success"]:
            raise ValueError(f"state['curriculum'] must be a dict with the keys fresh, stepped, success, got {cur!r}")

    def _set_extra_state(self, state: Mapping[str, Any], ids: np.ndarray) -> None:
        cur = state["curriculum"]
        self._fresh[ids], self._stepped[ids], self._success[ids] = cur["fresh"], cur["stepped"], cur["success"]
