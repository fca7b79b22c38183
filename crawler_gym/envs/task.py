"""``BatchTask``: what every batch-first crawler task shares (``CrawlerStepTask``, ``TerrainTask``).

A task owns one ``BatchSimulator(num)`` and writes its scenario draws, observation, reward and episode ends once
for the batch: the single env is its batch of one, the vector env its batch of ``num_envs``. This base holds the
per-crawler bookkeeping both tasks keep (CG at the last step and at the start, last action and command), the
state copies (``get_state`` / ``set_state`` of the arrays ``SIM_STATE`` and ``TASK_STATE`` name) and the
per-episode and per-step infos; the domain randomization is ``RandomizedTaskMixin``'s. A task adds ``draw``,
``reset``, ``observe`` and ``step``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..physics import BatchSimulator
from .config import FAIL_FLAGS, REWARD_TERMS, REWARD_WEIGHTS
from .randomization import RandomizedTaskMixin

_TERM_KEYS = tuple(f"reward_{t}" for t in REWARD_TERMS)


class BatchTask(RandomizedTaskMixin):
    """``num`` crawlers of one task on one ``BatchSimulator``; see the module docstring.

    A subclass calls ``__init__`` with its config (``EpisodeRules`` fields and ``params``), its simulator and its
    raw observation width, sets ``keys`` (the scenario columns) and ``TASK_STATE``, and sets up the randomization
    (``_init_randomization``)."""

    #: The ``BatchSimulator`` arrays that make up a crawler's dynamic state: CG state, belt (phase, speed,
    #: command), contact displacements and states (free / stick / slip), the edge slots' normals and corners,
    #: ``scen`` (the simulator's step face x and height), friction, last contact forces, status, time, and the
    #: per-crawler constants (``set_crawler`` values, rest height) with the CG they encode.
    SIM_STATE = (
        "state",
        "belt",
        "xi",
        "contact",
        "contact_normal",
        "edge_corner",
        "scen",
        "fric",
        "out",
        "status",
        "time",
        "cst",
        "_cg",
    )
    #: The task's own per-crawler arrays that ``get_state`` copies (set by each task).
    TASK_STATE: tuple[str, ...] = ()
    #: Scenario keys whose values are integers (counts, seeds, levels): ints in the infos.
    INT_KEYS: tuple[str, ...] = ()

    keys: tuple[str, ...]  # the scenario's columns (its ``info`` keys), in order
    scenario: np.ndarray  # (num, len(keys)) the episode's scenario per crawler

    def __init__(self, num: int, config: Any, sim: BatchSimulator, obs_size: int) -> None:
        self.num = int(num)
        self.config = config
        self.sim = sim
        self.max_speed = config.params.motor.max_speed
        self.prev = np.zeros((self.num, 2))  # CG (x, z) at the last step: the forward and height rewards
        self.x_start = np.zeros(self.num)  # CG x at the episode's start: backing away
        self._act = np.zeros(self.num)  # last normalised action
        self._cmd = np.zeros(self.num)  # last command sent [m/s at the nominal max speed]
        self._weights = np.array([getattr(config, w) for w in REWARD_WEIGHTS])
        self._max_pitch = math.radians(config.max_pitch_deg)
        self._raw = np.zeros((self.num, obs_size))  # raw observations, before sensor errors and clipping

    # ---------------------------------------------------------------------------------------------- state
    def get_state(self, ids: np.ndarray | None = None) -> dict[str, Any]:
        """Copies of the per-crawler state arrays of crawlers ``ids`` (default all), rows in that order: the
        physics (``sim.<name>`` for ``SIM_STATE``) and the task's bookkeeping (``TASK_STATE``)."""
        sel = slice(None) if ids is None else np.asarray(ids, dtype=int)
        out = {f"sim.{k}": getattr(self.sim, k)[sel].copy() for k in self.SIM_STATE}
        out.update({k.lstrip("_"): getattr(self, k)[sel].copy() for k in self.TASK_STATE})
        return out

    def set_state(self, state: Mapping[str, Any], ids: np.ndarray | None = None) -> None:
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

    # ---------------------------------------------------------------------------------------------- infos
    def episode_values(self) -> dict[str, np.ndarray]:
        """The (B,) per-episode values by ``info`` key: the scenario (``INT_KEYS`` as int64) and, if enabled, the
        randomization draws (views: copy what you keep)."""
        out = {key: self.scenario[:, k] for k, key in enumerate(self.keys)}
        for key in self.INT_KEYS:
            if key in out:
                out[key] = out[key].astype(np.int64)
        out.update(self._randomization_values())
        return out

    def scenario_info(self, i: int) -> dict[str, Any]:
        """The reset ``info`` of crawler ``i``: its scenario (ints for ``INT_KEYS``) and, if enabled, its
        randomization draws."""
        info: dict[str, Any] = dict(zip(self.keys, self.scenario[i].tolist(), strict=True))
        for key in self.INT_KEYS:
            if key in info:
                info[key] = int(info[key])
        info.update(self._randomization_info(i))
        return info

    def step_info(self, i: int, success: np.ndarray, terms: np.ndarray, flags: np.ndarray) -> dict[str, Any]:
        """The single-env ``info`` of crawler ``i`` after ``step`` (``success``, ``terms`` and ``flags`` as
        ``step`` returns them): CG pose, belt speed, time, the reward terms, success, the failure flags and the
        scenario."""
        sim = self.sim
        x, z, th = sim.state[i, :3].tolist()
        info: dict[str, Any] = {
            "x_position": x,
            "z_position": z,
            "pitch": th,
            "belt_speed": float(sim.belt[i, 1]),
            "time": float(sim.time[i]),
        }
        info.update(zip(_TERM_KEYS, terms[i].tolist(), strict=True))
        info["is_success"] = bool(success[i])
        info.update(zip(FAIL_FLAGS, flags[i].tolist(), strict=True))
        info.update(self.scenario_info(i))
        return info
