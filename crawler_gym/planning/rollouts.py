"""Candidate rollouts and their score: many command sequences from the true states of a few episodes, simulated
by a copy of the env's own task in one batch.

``Rollouts`` keeps one task of the env's class and config (``type(task)(rows, task.config)``) and writes the
episodes' true states into it (``get_state`` / ``set_state``: physics, belt, contacts, latency queue, randomization
draws, terrain), ``samples`` rows per episode; every candidate then steps through the task's own ``step``: the
same command clip, latency, motor rate limit, tip rule, back-off rule and success test as the env.

The score ranks what a climbing controller wants, in this order (``score``): a climb (sooner is better), then no
episode end within the horizon (more forward and upward progress of the CG, then a larger pitch reserve), then a
failure (later is better). It is not the training reward: no shaping weights, no control cost.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Mean speed [m/s] of forward plus upward CG travel over the horizon at which the progress term is
#: 0.5 + 0.5 tanh(1): half the 0.6 m/s belt speed.
PROGRESS_SPEED = 0.3
#: Scores at or above this are climbs (``score``'s band (2, 3]).
CLIMB_SCORE = 2.0
#: Share of the no-end band [1, 2) given to the pitch reserve; the rest goes to progress. Small: a climb beyond
#: the static limit needs most of the 80 deg reserve, so the reserve only breaks near ties.
MARGIN_WEIGHT = 0.05


def score(
    success: np.ndarray,
    failed: np.ndarray,
    end_step: np.ndarray,
    horizon: int,
    progress: np.ndarray,
    max_pitch: np.ndarray,
    pitch_limit: float,
    progress_scale: float,
) -> np.ndarray:
    """(N,) scores, higher is better: a climb at step t scores in (2, 3] (3 - t / horizon), no end in [1, 2)
    (progress, then the pitch reserve ``1 - max|pitch| / pitch_limit``), a failure at step t in [0, 1)
    (t / horizon). ``end_step`` counts from 0 (the first planned step); ``progress_scale`` [m] is the progress
    whose term is 0.5 + 0.5 tanh(1)."""
    t = np.asarray(end_step, dtype=float) / horizon
    reserve = np.clip(1.0 - np.asarray(max_pitch) / pitch_limit, 0.0, 1.0)
    advance = 0.5 + 0.5 * np.tanh(np.asarray(progress) / progress_scale)
    running = 1.0 + (1.0 - MARGIN_WEIGHT) * advance * (1.0 - 1e-9) + MARGIN_WEIGHT * reserve * (1.0 - 1e-9)
    return np.where(success, 3.0 - t, np.where(failed, np.minimum(t, 1.0 - 1e-9), running))


class Rollouts:
    """A batch of ``rows`` crawlers of the env's task class and config, for candidate rollouts.

    ``load(task, ids, samples)`` writes the state of the source task's crawlers ``ids`` into consecutive blocks of
    ``samples`` rows; ``run(actions)`` steps them through the task's rules and returns their scores."""

    def __init__(self, source_task: Any, rows: int) -> None:
        self.rows = int(rows)
        self.task = type(source_task)(self.rows, source_task.config)
        self.pitch_limit = math.radians(source_task.config.max_pitch_deg)
        self.control_dt = float(source_task.config.control_dt)
        self._used = 0

    def load(self, source_task: Any, ids: np.ndarray, samples: int) -> None:
        """Copy the true state of ``source_task``'s crawlers ``ids`` into rows ``[j * samples, (j + 1) * samples)``
        for the j-th id; the remaining rows are left as they are and skipped by ``run``."""
        ids = np.asarray(ids, dtype=int).reshape(-1)
        used = len(ids) * samples
        if used > self.rows:
            raise ValueError(f"Rollouts: {len(ids)} episodes x {samples} samples exceed its {self.rows} rows")
        state = source_task.get_state(ids)
        rep = {
            k: ([t for t in v for _ in range(samples)] if isinstance(v, list) else np.repeat(v, samples, axis=0))
            for k, v in state.items()
        }
        self.task.set_state(rep, np.arange(used))
        self._used = used

    def run(
        self,
        actions: np.ndarray,
        prior: Any = None,
        prior_rows: np.ndarray | None = None,
        obs_rngs: Sequence[np.random.Generator] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Step the loaded rows through the (used, H) normalised ``actions``; returns their (used,) scores
        (``score``) and the (used, H) commands applied. A row stops counting at its first episode end.

        Rows ``prior_rows`` are closed loop: their command is ``prior``'s (a feed-forward policy with SB3's
        ``predict``) on the row's observation, plus the row's ``actions`` as an offset; ``obs_rngs[r]`` (one per
        used row) draws the sensor noise of row r's observations where the env has any. Every command is rounded
        to float32 and clipped to [-1, 1], as the env receives it."""
        used = self._used
        actions = np.asarray(actions, dtype=np.float64)
        if actions.ndim != 2 or actions.shape[0] != used:
            raise ValueError(f"Rollouts.run: actions must have the shape ({used}, H), got {actions.shape}")
        horizon = actions.shape[1]
        task, sim = self.task, self.task.sim
        closed = np.zeros(0, dtype=int) if prior is None or prior_rows is None else np.asarray(prior_rows, dtype=int)
        start = sim.state[:used, :2].copy()
        live = np.zeros(self.rows, dtype=bool)
        live[:used] = True
        success = np.zeros(used, dtype=bool)
        failed = np.zeros(used, dtype=bool)
        end_step = np.full(used, horizon)
        max_pitch = np.abs(sim.state[:used, 2])
        end_xz = np.empty((used, 2))
        applied = np.zeros((used, horizon))
        act = np.zeros(self.rows)
        for h in range(horizon):
            act[:used] = actions[:, h]
            rows = closed[live[closed]]
            if len(rows):
                rngs = [obs_rngs[r] for r in rows.tolist()] if task.noisy and obs_rngs is not None else None
                obs = task.observe(rngs, ids=rows)
                proposal, _ = prior.predict(obs, deterministic=True)
                act[rows] += np.asarray(proposal, dtype=np.float64).reshape(-1)
            np.clip(act.astype(np.float32), -1.0, 1.0, out=act)
            applied[:, h] = act[:used]
            _, terminated, succ, _, _ = task.step(act, active=live)
            pitch = np.abs(sim.state[:used, 2])
            now = terminated[:used] & live[:used]
            np.maximum(max_pitch, np.where(live[:used], pitch, 0.0), out=max_pitch)
            if now.any():
                success[now] = succ[:used][now]
                failed[now] = ~succ[:used][now]
                end_step[now] = h
                end_xz[now] = sim.state[:used, :2][now]
                live[:used] &= ~now
                if not live.any():
                    break
        open_rows = live[:used]
        end_xz[open_rows] = sim.state[:used, :2][open_rows]
        progress = (end_xz - start).sum(axis=1)
        scale = PROGRESS_SPEED * horizon * self.control_dt
        scores = score(success, failed, end_step, horizon, progress, max_pitch, self.pitch_limit, scale)
        return scores, applied
