"""``PlannerPolicy``: the sampling planner behind SB3's ``predict`` signature, so that it runs wherever a policy
does (``crawler-gym evaluate --policy planner``, ``run_episodes``, the terrain sweeps, the robustness suite).

It is privileged: ``bind_env(env)`` hands it the env (single or vector, any crawler task), whose true state it plans
from; the observation passed to ``predict`` is not used. What it sends goes through the env's ``step`` like any
policy's command. ``episode_start`` (as for recurrent policies) marks the rows whose episode just began; runners
that know which rows still matter call ``set_active`` (idle rows are not planned) and ``bind_batch`` (each row's
episode index, the key of its random stream).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .config import PlannerConfig
from .rollouts import CLIMB_SCORE
from .sampling import SamplingPlanner


def load_prior(spec: str) -> Any:
    """The prior policy of ``PlannerConfig.prior``: a shipped model's name or a model path (feed-forward only: its
    closed-loop rollouts restart at every plan, with no memory to carry)."""
    from ..policies import load_policy, shipped_model

    path = Path(spec)
    if "/" not in spec and not spec.endswith(".zip"):
        path = shipped_model(spec)  # a name: its folder's model.zip
    if not (path.exists() or path.with_suffix(".zip").exists()):
        raise ValueError(f"planner prior: {spec!r} is neither a shipped model nor a model path")
    policy = load_policy(path)
    if getattr(policy, "frame_stack", None):
        raise ValueError(f"planner prior: {spec!r} stacks observations; the prior must be feed-forward")
    return policy


class PlannerPolicy:
    """A ``SamplingPlanner`` acting through an env; see the module docstring."""

    #: Needs ``bind_env`` before ``predict``: it reads the env's true state, not the observation.
    privileged = True

    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.config = config or PlannerConfig()
        self.env: Any = None
        self.planner: SamplingPlanner | None = None
        self._keys = np.zeros(0, dtype=int)
        self._since = np.zeros(0, dtype=int)  # control steps since each row's last plan
        self._committed = np.zeros(0, dtype=bool)  # rows following a plan that climbs (``commit``)
        self._active: np.ndarray | None = None
        self._prior: Any = None

    @classmethod
    def from_spec(cls, spec: str) -> PlannerPolicy:
        """``"planner"`` or ``"planner:samples=64,horizon=1.5"`` (``PlannerConfig.from_spec``)."""
        return cls(PlannerConfig.from_spec(spec))

    def bind_env(self, env: Any) -> None:
        """Plan for ``env`` (a crawler env or vector env, wrapped or not) from now on."""
        unwrapped = env.unwrapped
        if not hasattr(unwrapped, "task"):
            raise TypeError(f"PlannerPolicy: {type(unwrapped).__name__} is not a crawler_gym env (it has no task)")
        self.env = unwrapped
        if self._prior is None and self.config.prior:
            self._prior = load_prior(self.config.prior)
        self.planner = SamplingPlanner(self.config, float(unwrapped.dt), self._prior)
        n = unwrapped.task.num
        self._keys = np.arange(n)
        self._since = np.zeros(n, dtype=int)
        self._committed = np.zeros(n, dtype=bool)
        self._active = None
        self.planner.reset(self._keys)

    def bind_batch(self, keys: np.ndarray) -> None:
        """Row ``i``'s episode is number ``keys[i]`` (its random stream); takes effect at its next episode start."""
        self._keys = np.asarray(keys, dtype=int).reshape(-1).copy()

    def set_active(self, active: np.ndarray | None) -> None:
        """Only rows ``active`` (bool, one per row) are planned; the others get command 0 (None: all rows)."""
        self._active = None if active is None else np.asarray(active, dtype=bool).reshape(-1).copy()

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The commands for the env's current states: (n, 1) for a vector env, (1,) for a single env."""
        if self.env is None or self.planner is None:
            raise RuntimeError("PlannerPolicy: call bind_env(env) before predict (it plans from the env's state)")
        task = self.env.task
        n = task.num
        planner = self.planner
        if episode_start is not None:
            starts = np.flatnonzero(np.asarray(episode_start, dtype=bool).reshape(-1)[:n])
            if len(starts):
                planner.reset(self._keys[starts])
                self._since[starts] = 0
                self._committed[starts] = False
        active = np.ones(n, dtype=bool) if self._active is None else self._active[:n]
        # A committed plan is followed to its end (its climb lies inside it); past the end, planning resumes.
        self._committed &= self._since < planner.horizon
        due = active & ~self._committed & (self._since % self.config.replan_every == 0)
        act = np.zeros(n)
        rows = np.flatnonzero(due)
        if len(rows):
            for i in rows.tolist():
                planner.shift(self._keys[i : i + 1], int(self._since[i]))
            act[rows] = planner.plan(task, rows, self._keys[rows])
            self._since[rows] = 0
            if self.config.commit:
                self._committed[rows] = planner.last_scores >= CLIMB_SCORE
        for i in np.flatnonzero(active & ~due).tolist():
            act[i] = planner.sequence(int(self._keys[i]))[min(self._since[i], planner.horizon - 1)]
        self._since[active] += 1
        out = act.astype(np.float32)
        return (out.reshape(n, 1) if np.ndim(observation) > 1 else out.reshape(1)), None

    def __repr__(self) -> str:
        return f"PlannerPolicy({self.config.spec()})"
