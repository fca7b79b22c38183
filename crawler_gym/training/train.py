"""Train a policy on a crawler_gym env (Stable-Baselines3 / sb3-contrib, native batched env).

    python -m training.train --config configs/ppo.yaml [--out DIR] [--resume | --overwrite] [--total-timesteps N]
                             [--seed S] [--n-envs N] [--set KEY=VALUE ...]

The config (``configs/*.yaml``, see ``crawler_gym.training.config``) names the algorithm (``algo``: PPO,
RecurrentPPO, SAC or TQC), the env id (any registered crawler_gym id; its registered ``kwargs`` apply under
``env_kwargs``), the algorithm's hyperparameters as top-level keys (``learning_rate`` may be ``lin_3e-4`` for a
linear decay, as in the RL Zoo), ``normalize`` (``VecNormalize`` arguments), an optional ``frame_stack`` (observation
history through ``VecFrameStack``), ``eval`` and ``checkpoint``. Every key is validated against the class that takes
it before anything is written: a typo is one line naming the key and the allowed ones.

The crawlers of all ``n_envs`` run in one physics batch (``crawler_gym.sb3.CrawlerVecEnv`` over the id's native
vector env), wrapped in ``VecMonitor``, ``VecNormalize`` and (if asked) ``VecFrameStack``. The run folder gets:

    run.json                 the config's fingerprint and the run's status ("running" / "complete")
    config.yaml              the resolved config (CLI overrides applied)
    model.zip                the final model, vecnormalize.pkl beside it
    best_model/              EvalCallback's best model (by mean eval reward) with its vecnormalize.pkl
    checkpoints/             rl_model_<steps>_steps.zip + rl_model_vecnormalize_<steps>_steps.pkl (atomic writes,
                             one at the end of every session), progress.json (wall time and fingerprint per step)
    eval/evaluations.npz     EvalCallback log (rewards, lengths, successes); one evaluation at the end always
    tb/                      TensorBoard logs
    training_summary.json    versions, steps, wall time, fps, last eval success rate

A run folder that is not empty is refused unless ``--resume`` (continue from its newest checkpoint; the config must
have the run's fingerprint, so a foreign config or checkpoint is refused) or ``--overwrite`` (delete it first).
``total_timesteps`` is reached in whole rollouts (on-policy: ``n_steps x n_envs``); the rounding is printed first.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import re
import shutil
import sys
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..cli_args import ArgumentParser
from ..policies import VECNORMALIZE_FILE as _VECNORMALIZE_FILE
from .config import (
    DEFAULTS,
    algo_class,
    config_diff,
    effective_timesteps,
    env_constructor,
    env_spec,
    fingerprint,
    hyperparameter_names,
    load_config,
    resolve_config,
    rollout_size,
    tuples,
)

__all__ = ["DEFAULTS", "train", "main", "load_config", "resolve_config", "find_checkpoints", "run_status",
           "algo_kwargs", "make_env", "ConfigError", "RunFolderError"]  # fmt: skip

#: Files of a run (beside each other, as ``crawler_gym.policies.load_policy`` expects them).
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = _VECNORMALIZE_FILE  # one home: crawler_gym.policies, which loads it
CONFIG_FILE = "config.yaml"
SUMMARY_FILE = "training_summary.json"
RUN_FILE = "run.json"
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "rl_model"
PROGRESS_FILE = "progress.json"

#: A callback of ``train(callbacks=...)``: called after every evaluation with its record; False stops training.
EvalReport = Callable[[dict[str, Any]], Any]


class ConfigError(ValueError):
    """A config, its values or the run folder cannot be used: raised before anything is written (one line)."""


class RunFolderError(ConfigError):
    """The run folder cannot be used as asked (not empty, another run's, ...)."""


def ppo_hyperparameter_names() -> set[str]:
    """PPO's constructor arguments a config may set (kept for callers of the PPO-only trainer)."""
    return hyperparameter_names("PPO")


# ------------------------------------------------------------------------------------------------------ config
def _schedule(value: Any, name: str) -> Any:
    """``lin_X`` (RL Zoo notation): linear decay from X to 0 over training; numbers pass through."""
    if isinstance(value, str):
        m = re.fullmatch(r"lin_([0-9.eE+-]+)", value.strip())
        if not m:
            raise ValueError(f"{name} must be a number or 'lin_<number>', got {value!r}")
        start = float(m.group(1))
        return lambda progress_remaining: progress_remaining * start
    return value


def _policy_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    kw = copy.deepcopy(dict(cfg["policy_kwargs"]))
    act = kw.get("activation_fn")
    if isinstance(act, str):
        names = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU}
        if act.lower() not in names:
            raise ValueError(f"policy_kwargs.activation_fn must be one of {sorted(names)}, got {act!r}")
        kw["activation_fn"] = names[act.lower()]
    return kw


def algo_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The hyperparameters of ``cfg`` for its algorithm (schedules resolved, YAML lists made tuples)."""
    hyper = hyperparameter_names(cfg.get("algo", "PPO"))
    kw = {k: v for k, v in cfg.items() if k in hyper}
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kw:
            kw[key] = _schedule(kw[key], key)
    if isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])
    return kw


ppo_kwargs = algo_kwargs  # the name of the PPO-only trainer


def _plain(value: Any) -> Any:
    """Tuples -> lists, recursively (``yaml.safe_dump`` writes no tuples)."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


# -------------------------------------------------------------------------------------------------------- envs
#: The step info keys training reads: VecMonitor's and EvalCallback's ``is_success``, the curriculum logger's
#: ``level``. Per-env dicts of all ~20 keys would cost ~0.5 ms a step at 256 envs (``CrawlerVecEnv(info_keys=...)``).
TRAIN_INFO_KEYS = ("is_success", "level")


def make_env(cfg: Mapping[str, Any], n_envs: int, seed: int | None, env_kwargs: Mapping[str, Any] | None = None):
    """``VecMonitor(CrawlerVecEnv)`` over ``n_envs`` crawlers of ``cfg["env_id"]`` (its registered vector entry point
    with the registered kwargs under ``env_kwargs``): one physics batch, episode statistics for the logger."""
    from stable_baselines3.common.vec_env import VecMonitor

    from crawler_gym.envs.crawler_step import MAX_EPISODE_STEPS
    from crawler_gym.sb3 import CrawlerVecEnv

    spec = env_spec(cfg["env_id"])
    kw = {**(spec.kwargs or {}), **tuples(dict(cfg["env_kwargs"] if env_kwargs is None else env_kwargs))}
    steps = cfg["max_episode_steps"] or spec.max_episode_steps or MAX_EPISODE_STEPS
    native = env_constructor(spec.id)(num_envs=int(n_envs), max_episode_steps=int(steps), **kw)
    return VecMonitor(CrawlerVecEnv(env=native, seed=seed, info_keys=TRAIN_INFO_KEYS), info_keywords=("is_success",))


def eval_env_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    return {**cfg["env_kwargs"], **(cfg["eval"].get("env_kwargs") or {})}


def _wrap(venv, cfg: Mapping[str, Any], training: bool, vecnormalize_path: Path | None = None):
    """``VecNormalize`` (new, or loaded from ``vecnormalize_path``) then ``VecFrameStack`` if ``frame_stack``. The
    training and eval envs get the same wrapper chain, which ``sync_envs_normalization`` needs."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    if vecnormalize_path is not None:
        env = VecNormalize.load(str(vecnormalize_path), venv)
        env.training = training
    else:
        kw = {"gamma": cfg.get("gamma", 0.99), **cfg["normalize"]}
        if not training:
            kw.update(training=False, norm_reward=False)
        env = VecNormalize(venv, **kw)
    if cfg["frame_stack"]:
        env = VecFrameStack(env, n_stack=int(cfg["frame_stack"]))
    return env


# -------------------------------------------------------------------------------------------------- callbacks
def _atomic(save, path: str | Path) -> None:
    """Run ``save(tmp)`` then move ``tmp`` over ``path`` (same folder: an atomic rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        save(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _write_text(path: Path, text: str) -> None:
    _atomic(lambda p: Path(p).write_text(text), path)


def _save_model(model, path: str | Path) -> None:
    def save(tmp: str) -> None:
        with open(tmp, "wb") as fh:  # a file object: SB3 must not append ".zip" to the temporary name
            model.save(fh)

    _atomic(save, path)


def _callbacks():
    """The callback classes (imported lazily: SB3 and torch load only when training)."""
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

    class AtomicCheckpointCallback(CheckpointCallback):
        """SB3's ``CheckpointCallback`` writing each file to a temporary name first and renaming it, VecNormalize
        statistics (and the replay buffer, if asked) before the model, so a kill never leaves a truncated
        checkpoint and every model checkpoint has its statistics. ``progress.json`` records the cumulative wall
        time and the run's fingerprint per checkpoint (what a resume checks)."""

        def __init__(self, *args, wall_offset: float = 0.0, run_fingerprint: str = "", **kwargs) -> None:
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
                _atomic(vn.save, self._checkpoint_path("vecnormalize_", extension="pkl"))
            if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:

                def save_buffer(tmp: str) -> None:
                    with open(tmp, "wb") as fh:
                        self.model.save_replay_buffer(fh)

                _atomic(save_buffer, self._checkpoint_path("replay_buffer_", extension="pkl"))
            _save_model(self.model, self._checkpoint_path(extension="zip"))
            progress_path = Path(self.save_path) / PROGRESS_FILE
            progress = json.loads(progress_path.read_text()) if progress_path.is_file() else {}
            progress[str(self.num_timesteps)] = {
                "wall_time_s": self.wall_offset + time.perf_counter() - self.t_start,
                "fingerprint": self.run_fingerprint,
            }
            _write_text(progress_path, json.dumps(progress, indent=1))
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
        written atomically (statistics first; EvalCallback's own save writes the model in place and no statistics,
        so it is not used)."""

        def __init__(self, save_path: str | Path) -> None:
            super().__init__()
            self.save_path = Path(save_path)

        def _on_step(self) -> bool:
            self.save_path.mkdir(parents=True, exist_ok=True)
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                _atomic(vn.save, self.save_path / VECNORMALIZE_FILE)
            _save_model(self.model, self.save_path / "best_model.zip")
            return True

    class ReportCallback(BaseCallback):
        """``callback_after_eval``: calls each report function with the evaluation's record (a sweep's hook, as
        rl_zoo3's ``TrialEvalCallback``); a False return stops training (e.g. a pruned trial)."""

        def __init__(self, reports: Sequence[EvalReport], wall_offset: float) -> None:
            super().__init__()
            self.reports = list(reports)
            self.wall_offset = wall_offset
            self.t_start = time.perf_counter()

        def _on_step(self) -> bool:
            ev = self.parent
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

    return AtomicCheckpointCallback, FinalEvalCallback, SaveBestCallback, ReportCallback


# ------------------------------------------------------------------------------------------------- run folders
_CKPT_RE = re.compile(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip")


def find_checkpoints(run_dir: str | Path) -> list[tuple[int, Path, Path]]:
    """(steps, model zip, vecnormalize pkl) of every complete checkpoint in ``run_dir``, oldest first."""
    ckpt = Path(run_dir) / CHECKPOINT_DIR
    out = []
    for p in ckpt.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip") if ckpt.is_dir() else ():
        m = _CKPT_RE.fullmatch(p.name)
        if m:
            steps = int(m.group(1))
            vn = ckpt / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl"
            if vn.is_file():
                out.append((steps, p, vn))
    return sorted(out)


def run_status(run_dir: str | Path) -> dict[str, Any] | None:
    """The run folder's ``run.json`` (fingerprint, status, num_timesteps), or None if it has none."""
    path = Path(run_dir) / RUN_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _check_run_folder(out: Path, cfg: Mapping[str, Any], fp: str, resume: bool, overwrite: bool):
    """How ``out`` may be used: ("new" | "overwrite" | "restart" | "resume", checkpoint or None). Raises
    ``RunFolderError`` (one line) when it may not. Reads only: nothing is changed here."""
    if resume and overwrite:
        raise RunFolderError("--resume and --overwrite exclude each other")
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"run folder {out} exists and is not a folder")
    entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if not entries:
        if resume:
            print(f"--resume: no checkpoint in {out / CHECKPOINT_DIR}: starting a new run", file=sys.stderr)
        return "new", None
    if overwrite:
        return "overwrite", None
    if not resume:
        shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        raise RunFolderError(
            f"run folder {out} is not empty ({shown}): pass --resume to continue that run or --overwrite to "
            "replace it"
        )
    status = run_status(out)
    if status is None:
        raise RunFolderError(f"--resume: {out} has no {RUN_FILE}, so it is no run of this trainer; use --overwrite "
                             "to replace it or another --out")  # fmt: skip
    if status.get("fingerprint") != fp:
        try:
            theirs = resolve_config(yaml.safe_load((out / CONFIG_FILE).read_text()), source=str(out / CONFIG_FILE))
            diff = [k for k in config_diff(theirs, cfg) if k.split(".")[0] not in ("total_timesteps", "progress_bar",
                    "verbose", "device", "torch_threads")]  # fmt: skip
        except (OSError, ValueError, yaml.YAMLError):
            diff = ["(its config.yaml is unreadable)"]
        raise RunFolderError(
            f"--resume: {out} belongs to another run (its config differs in {', '.join(diff) or 'its fingerprint'}); "
            "omit --config to continue it with its own config, or use another --out"
        )
    checkpoints = find_checkpoints(out)
    if not checkpoints:
        print(f"--resume: no checkpoint in {out / CHECKPOINT_DIR}: starting the run again", file=sys.stderr)
        return "restart", None
    steps, model_path, _ = checkpoints[-1]
    progress_path = out / CHECKPOINT_DIR / PROGRESS_FILE
    progress = json.loads(progress_path.read_text()) if progress_path.is_file() else {}
    record = progress.get(str(steps))
    if not isinstance(record, dict) or record.get("fingerprint") != fp:
        raise RunFolderError(f"--resume: checkpoint {model_path.name} in {out} was not written by this run "
                             f"(no matching record in {PROGRESS_FILE}); use --overwrite or another --out")  # fmt: skip
    return "resume", checkpoints[-1]


def _clear(out: Path) -> None:
    """Empty ``out`` (``--overwrite``, or a restart of the same run that had no checkpoint yet)."""
    for p in out.iterdir():
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import crawler_gym

    out = {
        "crawler_gym": crawler_gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
    try:
        import sb3_contrib

        out["sb3_contrib"] = sb3_contrib.__version__
    except ImportError:
        pass
    return out


# ------------------------------------------------------------------------------------------------------- train
def train(
    cfg: Mapping[str, Any],
    out: str | Path,
    resume: bool = False,
    overwrite: bool = False,
    callbacks: Sequence[EvalReport | Any] = (),
) -> dict[str, Any]:
    """Train (or resume) ``cfg["algo"]`` with ``cfg`` into the run folder ``out``; returns the training summary.

    Args:
        cfg: a config (``load_config`` / ``resolve_config``; validated again here).
        out: the run folder. Not empty: refused unless ``resume`` or ``overwrite`` (see the module docstring).
        resume: continue from the newest checkpoint of ``out`` (which must be this config's run).
        overwrite: delete what ``out`` holds first (only once the config and the envs have been built).
        callbacks: functions called after every evaluation with a record (``num_timesteps``, ``eval_mean_reward``,
            ``eval_success_rate``, ``eval_index``, ``wall_time_s``), e.g. a Ray Tune report; one returning False
            stops training (the run still ends with an evaluation and a save). SB3 ``BaseCallback`` instances are
            added to ``learn()``'s callbacks as they are.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    t0 = time.perf_counter()
    try:
        cfg = resolve_config(cfg, source="config")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    fp = fingerprint(cfg)
    out = Path(out)
    mode, checkpoint = _check_run_folder(out, cfg, fp, resume, overwrite)
    algo = cfg["algo"]
    cls = algo_class(algo)
    torch.set_num_threads(int(cfg["torch_threads"]))
    n_envs, seed, total = cfg["n_envs"], cfg["seed"], cfg["total_timesteps"]
    tb_dir = out / "tb"

    # Build everything in memory first: a bad value (an env range, batch_size vs n_steps, ...) fails here, before
    # the run folder is touched.
    venv = eval_venv = None
    try:
        venv = make_env(cfg, n_envs, seed)
        ev = cfg["eval"]
        eval_seed = ev["seed"] if ev["seed"] is not None else seed + 10_000
        eval_venv = make_env(cfg, int(ev["n_envs"]), eval_seed, eval_env_kwargs(cfg))
        wall_offset = 0.0
        resumed_from = None
        if checkpoint is not None:
            steps, model_path, vn_path = checkpoint
            env = _wrap(venv, cfg, training=True, vecnormalize_path=vn_path)
            model = cls.load(str(model_path), env=env, device=cfg["device"], tensorboard_log=str(tb_dir))
            buffer = model_path.with_name(f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl")
            if hasattr(model, "load_replay_buffer") and buffer.is_file():
                model.load_replay_buffer(str(buffer))
            # load() restores the model's seed-free state; reseed the env stream so a resumed run does not replay
            # the first episodes of the original one.
            venv.seed(seed + steps)
            resumed_from = steps
            progress = json.loads((out / CHECKPOINT_DIR / PROGRESS_FILE).read_text())
            wall_offset = float(progress[str(steps)]["wall_time_s"])
        else:
            env = _wrap(venv, cfg, training=True)
            model = cls(
                cfg["policy"],
                env,
                policy_kwargs=_policy_kwargs(cfg),
                tensorboard_log=str(tb_dir),
                seed=seed,
                device=cfg["device"],
                verbose=int(cfg["verbose"]),
                **algo_kwargs(cfg),
            )
        eval_env = _wrap(eval_venv, cfg, training=False)
    except (ValueError, TypeError, AssertionError) as exc:  # SB3 asserts some hyperparameter combinations
        for v in (venv, eval_venv):
            if v is not None:
                v.close()
        raise ConfigError(f"config value refused: {' '.join(str(exc).split())}") from None
    except BaseException:
        for v in (venv, eval_venv):
            if v is not None:
                v.close()
        raise

    start_steps = int(model.num_timesteps)
    end_steps = effective_timesteps(cfg, start_steps)
    _, unit_text = rollout_size(cfg)
    if end_steps != max(total, start_steps):
        shown = end_steps if end_steps is not None else "a whole number of episodes past it"
        print(f"total_timesteps {total}: training ends at {shown} steps ({unit_text})")

    # Nothing was written before this point.
    if mode in ("overwrite", "restart"):
        _clear(out)
    out.mkdir(parents=True, exist_ok=True)
    _write_text(out / CONFIG_FILE, yaml.safe_dump(_plain(dict(cfg)), sort_keys=False))
    run_info = {"fingerprint": fp, "status": "running", "algo": algo, "env_id": cfg["env_id"], "seed": seed,
                "total_timesteps": total, "num_timesteps": start_steps}  # fmt: skip
    _write_text(out / RUN_FILE, json.dumps(run_info, indent=1))

    AtomicCheckpointCallback, FinalEvalCallback, SaveBestCallback, ReportCallback = _callbacks()
    reports = [c for c in callbacks if not isinstance(c, BaseCallback)]
    sb3_callbacks = [c for c in callbacks if isinstance(c, BaseCallback)]
    curriculum_cb = None
    if cfg["env_kwargs"].get("curriculum"):  # terrain levels: their mean to TensorBoard after every rollout
        from crawler_gym.envs.curriculum import CurriculumLogCallback

        curriculum_cb = CurriculumLogCallback()
        sb3_callbacks.append(curriculum_cb)
    eval_cb = FinalEvalCallback(
        eval_env,
        n_eval_episodes=int(ev["n_eval_episodes"]),
        eval_freq=max(int(ev["eval_freq"]) // n_envs, 1),
        log_path=str(out / "eval"),
        best_model_save_path=None,  # SaveBestCallback writes best_model/ (atomically, with its statistics)
        deterministic=bool(ev["deterministic"]),
        callback_on_new_best=SaveBestCallback(out / "best_model"),
        callback_after_eval=ReportCallback(reports, wall_offset) if reports else None,
        verbose=int(cfg["verbose"]),
    )
    if resumed_from is not None:
        _restore_eval_history(eval_cb, out / "eval" / "evaluations.npz", resumed_from)
    ckpt_cb = AtomicCheckpointCallback(
        save_freq=max(int(cfg["checkpoint"]["save_freq"]) // n_envs, 1),
        save_path=str(out / CHECKPOINT_DIR),
        name_prefix=CHECKPOINT_PREFIX,
        save_vecnormalize=True,
        save_replay_buffer=bool(cfg["checkpoint"]["save_replay_buffer"]),
        wall_offset=wall_offset,
        run_fingerprint=fp,
    )
    t_learn = time.perf_counter()
    if start_steps < total:
        model.learn(
            total_timesteps=total - start_steps,
            callback=CallbackList([ckpt_cb, eval_cb, *sb3_callbacks]),
            reset_num_timesteps=resumed_from is None,
            progress_bar=bool(cfg["progress_bar"]),
            tb_log_name=algo,
        )
    learn_wall = time.perf_counter() - t_learn
    steps_done = int(model.num_timesteps)

    # Every run ends evaluated and saved, whatever its eval_freq / save_freq.
    if getattr(eval_cb, "model", None) is None:  # learn() did not run (a resume at or past total_timesteps)
        eval_cb.init_callback(model)
        ckpt_cb.init_callback(model)
    if not eval_cb.evaluations_timesteps or eval_cb.evaluations_timesteps[-1] != steps_done:
        eval_cb.evaluate_now()
    if not find_checkpoints(out) or find_checkpoints(out)[-1][0] != steps_done:
        ckpt_cb.save_now()
    _atomic(model.get_vec_normalize_env().save, out / VECNORMALIZE_FILE)
    _save_model(model, out / MODEL_FILE)

    session_wall = time.perf_counter() - t0
    successes = eval_cb.evaluations_successes
    summary = {
        "algo": algo,
        "env_id": cfg["env_id"],
        "fingerprint": fp,
        "versions": _versions(),
        "seed": seed,
        "n_envs": n_envs,
        "frame_stack": cfg["frame_stack"],
        "total_timesteps_requested": total,
        "num_timesteps": steps_done,
        "resumed_from_steps": resumed_from,
        "wall_time_s": wall_offset + session_wall,
        "session_wall_time_s": session_wall,
        "session_steps": steps_done - start_steps,
        "fps": (steps_done - start_steps) / learn_wall if learn_wall > 0 and steps_done > start_steps else None,
        "last_eval": {
            "num_timesteps": eval_cb.evaluations_timesteps[-1] if eval_cb.evaluations_timesteps else None,
            "mean_reward": float(np.mean(eval_cb.evaluations_results[-1])) if eval_cb.evaluations_results else None,
            "success_rate": float(np.mean(successes[-1])) if successes else None,
        },
        "best_eval_mean_reward": None if not np.isfinite(eval_cb.best_mean_reward) else eval_cb.best_mean_reward,
        # (steps, mean terrain level over the training envs) after each rollout of this session; None without one.
        "curriculum_mean_level": None if curriculum_cb is None else [[int(t), float(m)] for t, m in
                                                                      curriculum_cb.history],
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "note": "wall_time_s counts earlier sessions up to the checkpoint resumed from (checkpoints/progress.json)",
    }
    _write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2))
    _write_text(out / RUN_FILE, json.dumps({**run_info, "status": "complete", "num_timesteps": steps_done,
                                            "last_eval": summary["last_eval"]}, indent=1))  # fmt: skip
    if int(cfg["verbose"]) >= 0:
        print(f"trained {algo} {steps_done} steps in {summary['wall_time_s']:.0f} s -> {out / MODEL_FILE}")
    venv.close()
    eval_venv.close()
    return summary


def _restore_eval_history(eval_cb, path: Path, upto: int) -> None:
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


# --------------------------------------------------------------------------------------------------------- cli
def build_parser(prog: str = "python -m training.train") -> argparse.ArgumentParser:
    ap = ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML config (default with --resume: the run folder's config.yaml)")
    ap.add_argument("--total-timesteps", type=int, help="override total_timesteps [env steps]")
    ap.add_argument("--out", help="run folder (default: runs/<config name>)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    ap.add_argument("--overwrite", action="store_true", help="delete what --out holds and start a new run there")
    ap.add_argument("--seed", type=int, help="override seed")
    ap.add_argument("--n-envs", type=int, help="override n_envs")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override any config key, dotted for sections (eval.n_envs=8); VALUE is YAML")  # fmt: skip
    ap.add_argument("--no-progress-bar", action="store_true", help="no tqdm/rich progress bar")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = build_parser()
    args = ap.parse_args(argv)
    config_path = args.config
    if config_path is None:
        if not (args.resume and args.out and (Path(args.out) / CONFIG_FILE).is_file()):
            ap.error("--config is required (without it, --resume --out DIR reads DIR/config.yaml)")
        config_path = Path(args.out) / CONFIG_FILE
    overrides: dict[str, Any] = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            ap.error(f"--set expects KEY=VALUE, got {item!r}")
        try:
            overrides[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            ap.error(f"--set {key}: VALUE must be YAML, got {value!r}")
    for key, value in (("total_timesteps", args.total_timesteps), ("seed", args.seed), ("n_envs", args.n_envs)):
        if value is not None:
            overrides[key] = value
    if args.no_progress_bar:
        overrides["progress_bar"] = False
    try:
        cfg = load_config(config_path, overrides)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        ap.error(str(exc) if isinstance(exc, ValueError) else f"--config {config_path}: {exc}")
    out = Path(args.out) if args.out else Path("runs") / Path(config_path).stem
    try:
        return train(cfg, out, resume=args.resume, overwrite=args.overwrite)
    except ConfigError as exc:  # values the env or algorithm refuse, run folder conflicts (nothing written)
        ap.error(str(exc))
    raise AssertionError("unreachable")


if __name__ == "__main__":
    main()
