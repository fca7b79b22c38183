"""The run folder of a training run: its layout, atomic writes into it, and whether it may be used as asked.

    run.json                 the config's fingerprint and the run's status ("running" / "complete")
    config.yaml              the resolved config (CLI overrides applied)
    model.zip                the final model, vecnormalize.pkl beside it
    best_model/              EvalCallback's best model (by mean eval reward) with its vecnormalize.pkl
    checkpoints/             rl_model_<steps>_steps.zip + rl_model_vecnormalize_<steps>_steps.pkl (atomic writes,
                             one at the end of every session), progress.json (wall time and fingerprint per step)
    eval/evaluations.npz     EvalCallback log (rewards, lengths, successes); one evaluation at the end always
    tb/                      TensorBoard logs
    training_summary.json    versions, steps, wall time, fps, last eval success rate

A run folder that is not empty is refused unless it is resumed (continue from its newest checkpoint; the config
must have the run's fingerprint, so a foreign config or checkpoint is refused) or overwritten (deleted first).
Nothing here imports SB3 or torch except :func:`versions`.
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..policies import VECNORMALIZE_FILE as _VECNORMALIZE_FILE
from .config import NOT_IN_FINGERPRINT, ConfigError, config_diff, resolve_config

#: Files of a run (beside each other, as ``crawler_gym.policies.load_policy`` expects them).
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = _VECNORMALIZE_FILE  # one home: crawler_gym.inference, which loads it
CONFIG_FILE = "config.yaml"
SUMMARY_FILE = "training_summary.json"
RUN_FILE = "run.json"
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "rl_model"
PROGRESS_FILE = "progress.json"
BEST_MODEL_DIR = "best_model"
EVAL_DIR = "eval"
EVALUATIONS_FILE = "evaluations.npz"
TENSORBOARD_DIR = "tb"

_CKPT_RE = re.compile(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip")


class RunFolderError(ConfigError):
    """The run folder cannot be used as asked (not empty, another run's, ...)."""


# ------------------------------------------------------------------------------------------------ atomic writes
def atomic(save: Callable[[str], Any], path: str | Path) -> None:
    """Run ``save(tmp)`` then move ``tmp`` over ``path`` (same folder: an atomic rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        save(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: Path, text: str) -> None:
    """``path.write_text(text)``, atomically."""
    atomic(lambda p: Path(p).write_text(text), path)


def save_model(model: Any, path: str | Path) -> None:
    """``model.save`` to exactly ``path``, atomically."""

    def save(tmp: str) -> None:
        with open(tmp, "wb") as fh:  # a file object: SB3 must not append ".zip" to the temporary name
            model.save(fh)

    atomic(save, path)


def _plain(value: Any) -> Any:
    """Tuples -> lists, recursively (``yaml.safe_dump`` writes no tuples)."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def write_config(out: Path, cfg: Mapping[str, Any]) -> None:
    """The resolved config as ``out/config.yaml`` (what ``--resume`` without ``--config`` reads)."""
    write_text(out / CONFIG_FILE, yaml.safe_dump(_plain(dict(cfg)), sort_keys=False))


# ------------------------------------------------------------------------------------------------------ reading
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


def replay_buffer_path(model_path: Path, steps: int) -> Path:
    """The replay buffer saved beside the checkpoint ``model_path`` of ``steps`` (if it was asked for)."""
    return model_path.with_name(f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl")


def run_status(run_dir: str | Path) -> dict[str, Any] | None:
    """The run folder's ``run.json`` (fingerprint, status, num_timesteps), or None if it has none."""
    path = Path(run_dir) / RUN_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def read_progress(run_dir: str | Path) -> dict[str, Any]:
    """``checkpoints/progress.json``: per checkpoint step count, its wall time and fingerprint ({} if absent)."""
    path = Path(run_dir) / CHECKPOINT_DIR / PROGRESS_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def checkpoint_wall_time(progress: Mapping[str, Any], steps: int) -> float | None:
    """The cumulative wall time [s] ``progress`` records for the checkpoint at ``steps`` (older runs recorded the
    bare number, newer ones a record with ``wall_time_s``)."""
    rec = progress.get(str(steps))
    return rec["wall_time_s"] if isinstance(rec, dict) else rec


# ------------------------------------------------------------------------------------------------------- checks
def check_run_folder(
    out: Path, cfg: Mapping[str, Any], fp: str, resume: bool, overwrite: bool
) -> tuple[str, tuple[int, Path, Path] | None]:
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
            f"run folder {out} is not empty ({shown}): pass --resume to continue that run or --overwrite to replace it"
        )
    status = run_status(out)
    if status is None:
        raise RunFolderError(
            f"--resume: {out} has no {RUN_FILE}, so it is no run of this trainer; use --overwrite "
            "to replace it or another --out"
        )
    if status.get("fingerprint") != fp:
        try:
            theirs = resolve_config(yaml.safe_load((out / CONFIG_FILE).read_text()), source=str(out / CONFIG_FILE))
            diff = [k for k in config_diff(theirs, cfg) if k.split(".")[0] not in NOT_IN_FINGERPRINT]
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
    record = read_progress(out).get(str(steps))
    if not isinstance(record, dict) or record.get("fingerprint") != fp:
        raise RunFolderError(
            f"--resume: checkpoint {model_path.name} in {out} was not written by this run "
            f"(no matching record in {PROGRESS_FILE}); use --overwrite or another --out"
        )
    return "resume", checkpoints[-1]


def clear_run_folder(out: Path) -> None:
    """Empty ``out`` (``--overwrite``, or a restart of the same run that had no checkpoint yet)."""
    for p in out.iterdir():
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


def versions() -> dict[str, str]:
    """Versions of crawler_gym and the training stack, for the training summary."""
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
