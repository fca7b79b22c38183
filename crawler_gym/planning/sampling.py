"""``SamplingPlanner``: receding-horizon planning of the belt command for a batch of episodes, from their true
states, by predictive sampling or the cross-entropy method over a piecewise-linear command sequence.

Each plan starts from the nominal sequence (the previous plan shifted by the steps taken since, its last value held:
the warm start), perturbs its knots with Gaussian noise and simulates every candidate from the episode's true state
(``rollouts.Rollouts``: the env's own task, all episodes and candidates in one batch). Predictive sampling (MuJoCo
MPC's ``sampling`` planner) keeps the best candidate, the nominal one included, so a plan never scores below the
warm start; CEM refits the knots' mean and spread to the elite candidates ``iterations`` times. The planner is
privileged: it reads the simulator state and the randomization draws, which a real crawler cannot.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .config import PlannerConfig
from .rollouts import Rollouts

#: CEM's spread never shrinks below this share of ``noise``: a collapsed Gaussian stops exploring.
CEM_MIN_SPREAD = 0.1
#: Commands held for the whole horizon, tried beside the perturbed ones at every plan (where ``samples`` leaves room):
#: a climb often needs a commitment (full speed into the face, full reverse at the top) that small perturbations of
#: a hesitant plan never reach.
HELD_COMMANDS = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])


def knot_matrix(knots: int, steps: int) -> np.ndarray:
    """(knots, steps) weights of the piecewise-linear interpolation: ``values @ W`` is the sequence at each step,
    the first knot at step 0 and the last at step ``steps - 1``."""
    pos = np.linspace(0.0, knots - 1.0, steps)
    return np.maximum(0.0, 1.0 - np.abs(pos[None, :] - np.arange(knots)[:, None]))


class SamplingPlanner:
    """Plans the (E,) commands of E episodes of one env task at a time; see the module docstring.

    ``plan(task, ids, keys)`` takes the source task (the env's ``task``), the rows of the episodes to plan and one
    key per episode (its index in the evaluation: the episode's random stream is ``default_rng([seed, key])``,
    so a result does not depend on which other episodes share the batch). ``reset(keys)`` starts episodes anew."""

    def __init__(self, config: PlannerConfig, control_dt: float, prior: Any = None) -> None:
        self.config = config
        self.prior = prior  # a feed-forward policy (SB3's predict) proposing closed-loop candidates, or None
        self.horizon = config.horizon_steps(control_dt)
        self.weights = knot_matrix(config.knots, self.horizon)
        self._knot_steps = np.round(np.linspace(0, self.horizon - 1, config.knots)).astype(int)
        self._rollouts: dict[int, Rollouts] = {}
        self._nominal: dict[int, np.ndarray] = {}  # key -> (horizon,) nominal command sequence
        self._rng: dict[int, np.random.Generator] = {}
        self.rollout_steps = 0  # candidate control steps simulated so far (the planner's cost)
        self.last_scores = np.zeros(0)  # the best score of each episode of the last ``plan``

    def reset(self, keys: np.ndarray) -> None:
        """Forget the plans of episodes ``keys`` and restart their random streams (a new episode)."""
        for key in np.asarray(keys, dtype=int).reshape(-1).tolist():
            self._nominal[key] = np.zeros(self.horizon)
            self._rng[key] = np.random.default_rng([self.config.seed, key])

    def _rollouts_for(self, task: Any, rows: int) -> Rollouts:
        ro = self._rollouts.get(rows)
        if ro is None or type(ro.task) is not type(task) or ro.task.config != task.config:
            ro = self._rollouts[rows] = Rollouts(task, rows)
        return ro

    def shift(self, keys: np.ndarray, steps: int) -> None:
        """Advance the nominal plans of ``keys`` by ``steps`` control steps (the steps followed since the plan),
        holding the last command."""
        if steps <= 0:
            return
        held = np.minimum(np.arange(self.horizon) + steps, self.horizon - 1)
        for key in np.asarray(keys, dtype=int).reshape(-1).tolist():
            self._nominal[key] = self._nominal[key][held]

    def sequence(self, key: int) -> np.ndarray:
        """The (horizon,) command sequence of episode ``key``'s current plan."""
        return self._nominal[int(key)].copy()

    def plan(self, task: Any, ids: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """Plan episodes ``keys`` (rows ``ids`` of ``task``) from their current true states; returns the (E,)
        first commands of the new plans (each episode's plan is kept for ``sequence`` and the next warm start)."""
        cfg = self.config
        ids = np.asarray(ids, dtype=int).reshape(-1)
        keys = np.asarray(keys, dtype=int).reshape(-1)
        e, k, p = len(ids), cfg.samples, cfg.knots
        if e == 0:
            return np.zeros(0)
        ro = self._rollouts_for(task, e * k)
        nominal = np.stack([self._nominal[key] for key in keys.tolist()])  # (E, H)
        # Candidates 0 .. n_prior - 1 of each episode are closed loop (the prior policy plus a knot offset; the
        # first with none), the others open loop: the nominal sequence plus a knot offset (the first with none).
        n_prior = min(cfg.prior_samples, k - 1) if self.prior is not None else 0
        prior_rows = (np.arange(e)[:, None] * k + np.arange(n_prior)[None, :]).reshape(-1)
        obs_rngs = [self._rng[key] for key in keys.tolist() for _ in range(k)]
        # The search is over knot offsets: mean 0 and spread ``noise`` at first.
        mean, spread = np.zeros((e, p)), np.full((e, p), cfg.noise)
        best_seq, best_score = nominal.copy(), np.full(e, -np.inf)
        n_open = k - n_prior
        n_elite = max(1, int(cfg.elites * n_open))
        rows = np.arange(e)
        n_held = len(HELD_COMMANDS) if n_open > len(HELD_COMMANDS) + 1 else 0
        for it in range(cfg.iterations if cfg.method == "cem" else 1):
            noise = np.stack([self._rng[key].standard_normal((k, p)) for key in keys.tolist()])  # (E, K, P)
            noise[:, 0] = 0.0
            noise[:, n_prior] = 0.0  # the mean itself: the warm start on the first iteration
            offsets = spread[:, None, :] * noise
            offsets[:, n_prior:] += mean[:, None, :]
            seqs = offsets @ self.weights  # (E, K, H): the prior's rows take it as an offset
            seqs[:, n_prior:] = np.clip(seqs[:, n_prior:] + nominal[:, None, :], -1.0, 1.0)
            if it == 0 and n_held:  # the committed candidates (HELD_COMMANDS), in the last rows
                held = HELD_COMMANDS[None, :, None]
                seqs[:, -n_held:] = held
                offsets[:, -n_held:] = held - nominal[:, None, self._knot_steps]  # for CEM's refit
            ro.load(task, ids, k)  # every iteration starts from the true states
            scores, applied = ro.run(seqs.reshape(e * k, self.horizon), self.prior, prior_rows, obs_rngs)
            scores, applied = scores.reshape(e, k), applied.reshape(e, k, self.horizon)
            self.rollout_steps += e * k * self.horizon
            top = scores.argmax(axis=1)
            better = scores[rows, top] > best_score
            best_seq[better] = applied[rows, top][better]
            best_score[better] = scores[rows, top][better]
            if cfg.method == "cem":  # refit to the open-loop elites
                elite = n_prior + np.argsort(-scores[:, n_prior:], axis=1, kind="stable")[:, :n_elite]
                chosen = np.take_along_axis(offsets, elite[:, :, None], axis=1)
                mean = chosen.mean(axis=1)
                spread = np.maximum(chosen.std(axis=1), CEM_MIN_SPREAD * cfg.noise)
        for j, key in enumerate(keys.tolist()):
            self._nominal[key] = best_seq[j]
        self.last_scores = best_score
        return best_seq[:, 0].copy()
