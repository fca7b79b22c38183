"""The SB3 callbacks of a training run: atomic checkpoints, the evaluation (on demand too), the best model, reports
after each evaluation, a wall-clock budget, a warm start from another policy, and carrying the evaluation log over a
resume.

Importing this module imports Stable-Baselines3 (and torch): ``crawler_gym.training.train`` imports it only when it
trains, so its command line's ``--help`` stays light.
"""

from __future__ import annotations

import json
import pickle
import sys
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecFrameStack, unwrap_vec_wrapper

from .run_folder import PROGRESS_FILE, VECNORMALIZE_FILE, atomic, save_model, write_text
from .weights import extend_statistics, init_model_path, load_weights


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's ``CheckpointCallback`` writing each file to a temporary name first and renaming it, VecNormalize
    statistics (and the replay buffer, if asked) before the model, so a kill never leaves a truncated checkpoint and
    every model checkpoint has its statistics. ``progress.json`` records the cumulative wall time and the run's
    fingerprint per checkpoint (what a resume checks)."""

    def __init__(self, *args: Any, wall_offset: float = 0.0, run_fingerprint: str = "", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.wall_offset = wall_offset
        self.run_fingerprint = run_fingerprint
        self.t_start = time.perf_counter()

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.save_now()
        return True

    def save_now(self) -> None:
        self.num_timesteps = self.model.num_timesteps
        Path(self.save_path).mkdir(parents=True, exist_ok=True)
        vn = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and vn is not None:
            atomic(vn.save, self._checkpoint_path("vecnormalize_", extension="pkl"))
        model = self.model
        if self.save_replay_buffer and isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:

            def save_buffer(tmp: str) -> None:
                with open(tmp, "wb") as fh:
                    model.save_replay_buffer(fh)

            atomic(save_buffer, self._checkpoint_path("replay_buffer_", extension="pkl"))
        save_model(self.model, self._checkpoint_path(extension="zip"))
        progress_path = Path(self.save_path) / PROGRESS_FILE
        progress = json.loads(progress_path.read_text()) if progress_path.is_file() else {}
        progress[str(self.num_timesteps)] = {
            "wall_time_s": self.wall_offset + time.perf_counter() - self.t_start,
            "fingerprint": self.run_fingerprint,
        }
        write_text(progress_path, json.dumps(progress, indent=1))
        if self.verbose >= 2:
            print(f"Saved checkpoint at {self.num_timesteps} steps")


class FinalEvalCallback(EvalCallback):
    """``EvalCallback`` that can also evaluate on demand (the end of a run that its ``eval_freq`` missed)."""

    def evaluate_now(self) -> bool:
        self.num_timesteps = self.model.num_timesteps
        freq, self.eval_freq = self.eval_freq, 1  # n_calls % 1 == 0: _on_step evaluates
        try:
            return self._on_step()
        finally:
            self.eval_freq = freq


class SaveBestCallback(BaseCallback):
    """``callback_on_new_best`` of ``EvalCallback``: ``best_model.zip`` and its VecNormalize statistics, both
    written atomically (statistics first; EvalCallback's own save writes the model in place and no statistics, so it
    is not used)."""

    def __init__(self, save_path: str | Path) -> None:
        super().__init__()
        self.save_path = Path(save_path)

    def _on_step(self) -> bool:
        self.save_path.mkdir(parents=True, exist_ok=True)
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            atomic(vn.save, self.save_path / VECNORMALIZE_FILE)
        save_model(self.model, self.save_path / "best_model.zip")
        return True


class ReportCallback(BaseCallback):
    """``callback_after_eval``: calls each report function with the evaluation's record (a sweep's hook, as
    rl_zoo3's ``TrialEvalCallback``); a False return stops training (e.g. a pruned trial)."""

    def __init__(self, reports: Sequence[Callable[[dict[str, Any]], Any]], wall_offset: float) -> None:
        super().__init__()
        self.reports = list(reports)
        self.wall_offset = wall_offset
        self.t_start = time.perf_counter()

    def _on_step(self) -> bool:
        ev = self.parent
        if not isinstance(ev, EvalCallback):
            raise RuntimeError(f"ReportCallback must be an EvalCallback's callback_after_eval, its parent is {ev!r}")
        succ = ev._is_success_buffer
        record = {
            "num_timesteps": int(ev.num_timesteps),
            "eval_mean_reward": float(ev.last_mean_reward),
            "eval_success_rate": float(np.mean(succ)) if succ else None,
            "eval_index": len(ev.evaluations_timesteps),
            "wall_time_s": self.wall_offset + time.perf_counter() - self.t_start,
        }
        go = True
        for fn in self.reports:
            go = fn(dict(record)) is not False and go
        return go


class WallClockBudget(BaseCallback):
    """Stops learn() once ``minutes`` of wall time have passed since ``t0`` (a ``time.perf_counter()`` taken when
    the run was started, so its setup counts too)."""

    def __init__(self, minutes: float, t0: float) -> None:
        super().__init__()
        self.minutes = minutes
        self.t0 = t0

    def _on_step(self) -> bool:
        return time.perf_counter() - self.t0 < 60.0 * self.minutes


class WarmStartCallback(BaseCallback):
    """Loads a trained policy's weights (``weights.load_weights``) and VecNormalize statistics at the start of
    learn(). ``VecNormalize`` normalizes each frame before any ``VecFrameStack``, so its statistics carry over as
    they are."""

    def __init__(self, init: Path, log_std: float | None = None) -> None:
        super().__init__()
        self.init = Path(init)
        self.log_std = log_std

    def _on_training_start(self) -> None:
        zip_path = init_model_path(self.init)
        # Without a frame stack a larger observation extends the saved one (e.g. privileged_obs appended).
        env = self.model.get_env()
        extended = env is not None and unwrap_vec_wrapper(env, VecFrameStack) is None
        what = load_weights(self.model, zip_path, extended=extended)
        with open(zip_path.parent / VECNORMALIZE_FILE, "rb") as fh:
            src = pickle.load(fh)
        vn = self.model.get_vec_normalize_env()
        if vn is None:
            raise RuntimeError("WarmStartCallback: the trained model's env has no VecNormalize to load statistics into")
        if extended and src.obs_rms.mean.shape != vn.obs_rms.mean.shape:  # type: ignore[attr-defined]
            rollout = getattr(self.model, "n_steps", 1) * self.model.n_envs  # one rollout's samples
            vn.obs_rms = extend_statistics(src.obs_rms, vn.obs_rms, count=rollout)
        else:
            vn.obs_rms = src.obs_rms
        vn.ret_rms = src.ret_rms
        if self.log_std is not None:
            import torch

            with torch.no_grad():
                self.model.policy.log_std.fill_(float(self.log_std))  # type: ignore[operator]
            what += f", log std {self.log_std:g}"
        print(f"initialised from {zip_path} ({what}, VecNormalize statistics)", flush=True)

    def _on_step(self) -> bool:
        return True


def restore_eval_history(eval_cb: EvalCallback, path: Path, upto: int) -> None:
    """Carry EvalCallback's log (and its best mean reward) over a resume, keeping evaluations up to ``upto``."""
    if not path.is_file():
        return
    try:
        with np.load(path, allow_pickle=True) as data:
            keep = np.asarray(data["timesteps"]) <= upto
            timesteps = [int(t) for t in np.asarray(data["timesteps"])[keep]]
            results = [list(r) for r in np.asarray(data["results"])[keep]]
            lengths = [list(r) for r in np.asarray(data["ep_lengths"])[keep]]
            successes = [list(s) for s in np.asarray(data["successes"])[keep]] if "successes" in data else []
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        # SB3 rewrites evaluations.npz in place: a kill during that write leaves it unreadable. The evaluations
        # themselves are not needed to continue; the log restarts from here.
        print(f"--resume: {path} unreadable ({exc}); the evaluation log restarts", file=sys.stderr)
        return
    eval_cb.evaluations_timesteps, eval_cb.evaluations_results = timesteps, results
    eval_cb.evaluations_length, eval_cb.evaluations_successes = lengths, successes
    if eval_cb.evaluations_results:
        eval_cb.best_mean_reward = float(max(np.mean(r) for r in eval_cb.evaluations_results))
