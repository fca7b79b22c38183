"""Running a recipe (``crawler_gym.training.stages``): stage after stage into one folder, resumable after a kill.

The folder layout and what "finished" means are in ``stages``' docstring; this module trains each stage
(``train.train``), warm-starts it from the previous stage's chosen model, selects its checkpoint and writes the
final model and its summary.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import platform
import shlex
import shutil
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from . import run_folder
from .config import (
    fingerprint,
)
from .recipes import RECIPE_SUMMARY_FILE
from .run_folder import (
    CONFIG_FILE,
    MODEL_FILE,
    SUMMARY_FILE,
    VECNORMALIZE_FILE,
    RunFolderError,
    atomic,
    check_run_folder,
    read_progress,
    run_status,
    versions,
    write_text,
)
from .selection import SELECTION_RULE
from .stages import (
    RECIPE_FILE,
    RECIPE_RUN_FILE,
    SELECTED_DIR,
    SELECTION_FILE,
    STAGES_DIR,
    Recipe,
    Stage,
)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _copy(src: Path, dst: Path) -> None:
    atomic(lambda tmp: shutil.copyfile(src, tmp), dst)


def _write_json(path: Path, data: Any) -> None:
    write_text(path, json.dumps(data, indent=1))


def _command(recipe: Recipe, out: Path) -> str:
    """The command line that runs ``recipe`` into ``out`` from scratch."""
    args = ["crawler-gym", "train", "--config", recipe.source, "--out", str(out)]
    for key, value in recipe.overrides.items():
        args += ["--set", f"{key}={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"]
    return shlex.join(args)


def _check_out(recipe: Recipe, out: Path, resume: bool, overwrite: bool) -> dict[str, Any] | None:
    """How ``out`` may be used (as ``run_folder.check_run_folder`` for a run): returns the stored run record on a
    resume, None for a new run; raises ``RunFolderError``. Reads only."""
    if resume and overwrite:
        raise RunFolderError("--resume and --overwrite exclude each other")
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"run folder {out} exists and is not a folder")
    entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if not entries or overwrite:
        return None
    if not resume:
        shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        raise RunFolderError(
            f"run folder {out} is not empty ({shown}): pass --resume to continue that run or --overwrite to replace it"
        )
    try:
        return json.loads((out / RECIPE_RUN_FILE).read_text())
    except (OSError, ValueError):
        raise RunFolderError(
            f"--resume: {out} has no {RECIPE_RUN_FILE}, so it is no recipe run; use --overwrite to replace it or "
            "another --out"
        ) from None


def _finished_record(recipe: Recipe, out: Path, stage: Stage, init_sha: str | None) -> dict[str, Any] | None:
    """The selection record of a finished stage (checked against this recipe), None if it is not finished."""
    d = recipe.stage_dir(out, stage)
    if not ((d / SUMMARY_FILE).is_file() and (d / SELECTION_FILE).is_file()):
        return None
    rec = json.loads((d / SELECTION_FILE).read_text())
    if rec.get("spec_hash") != stage.spec_hash():
        raise RunFolderError(
            f"--resume: stage {stage.index} ({stage.name}) in {d} was run with another stage spec (config, "
            "total_timesteps, init, select or max_wall_minutes); restore the recipe it was run with, or delete "
            f"{d} (and the stages after it) to retrain it"
        )
    if rec.get("init_sha256") != init_sha:
        raise RunFolderError(
            f"--resume: stage {stage.index} ({stage.name}) in {d} started from another model than the previous "
            f"stage's choice; delete {d} (and the stages after it) to retrain it"
        )
    return rec


def _trained_summary(d: Path, cfg: Mapping[str, Any]) -> dict[str, Any] | None:
    """The training summary of a stage folder whose training ended as ``cfg`` asks (killed before its selection),
    else None."""
    status = run_status(d)
    if not (status and status.get("status") == "complete" and status.get("fingerprint") == fingerprint(cfg)):
        return None
    try:
        summary = json.loads((d / SUMMARY_FILE).read_text())
    except (OSError, ValueError):
        return None
    return summary if summary.get("total_timesteps_requested") == cfg["total_timesteps"] else None


def _check_stages(recipe: Recipe, out: Path) -> None:
    """Before a resume writes anything: the finished stages were run as ``recipe`` says, each from the model the
    stage before it chose; the first unfinished one can be continued (``run_folder.check_run_folder``); no stage
    after it exists (it would not have started from it). Raises ``RunFolderError``; reads only."""
    chosen: Path | None = None
    for stage in recipe.stages:
        init = chosen if stage.init == "previous" else None
        rec = _finished_record(recipe, out, stage, _sha256(init / MODEL_FILE) if init is not None else None)
        if rec is not None:
            chosen = out / rec["chosen"]["folder"]
            continue
        later = [s.folder for s in recipe.stages[stage.index :] if recipe.stage_dir(out, s).exists()]
        if later:
            raise RunFolderError(
                f"--resume: stage {stage.index} ({stage.name}) is not finished but later stages exist in "
                f"{out / STAGES_DIR} ({', '.join(later)}): they did not start from it; delete them or use --overwrite"
            )
        d = recipe.stage_dir(out, stage)
        if d.is_dir() and any(d.iterdir()) and _trained_summary(d, stage.cfg) is None:
            try:
                with contextlib.redirect_stderr(io.StringIO()):  # train() says it again when it acts on it
                    check_run_folder(d, stage.cfg, fingerprint(stage.cfg), resume=True, overwrite=False)
            except RunFolderError as exc:
                msg = f"stage {stage.index} ({stage.name}): {exc} (or delete {d} to retrain that stage)"
                raise RunFolderError(msg) from None
        return


def _train_stage(
    recipe: Recipe, out: Path, stage: Stage, init: Path | None, callbacks: Sequence[Any]
) -> dict[str, Any]:
    """Train (or continue, or just read back) the stage's run folder; returns its training summary."""
    from .train import train

    d = recipe.stage_dir(out, stage)
    cfg = stage.cfg
    summary = _trained_summary(d, cfg)
    if summary is not None:
        print(f"stage {stage.index} ({stage.name}): trained already ({summary['num_timesteps']:,} steps)")
        return summary
    checkpoints = run_folder.find_checkpoints(d)
    cbs: list[Any] = []
    if init is not None and not checkpoints:  # a resumed stage continues its own checkpoint, not the warm start
        from .callbacks import WarmStartCallback

        cbs.append(WarmStartCallback(init, log_std=cfg.get("warm_start_log_std")))
    if stage.max_wall_minutes is not None:
        from .callbacks import WallClockBudget

        done = 0.0
        if checkpoints:  # the cap counts the earlier sessions up to the checkpoint resumed from
            rec = read_progress(d).get(str(checkpoints[-1][0]))
            done = float(rec["wall_time_s"]) if isinstance(rec, dict) else 0.0
        cbs.append(WallClockBudget(stage.max_wall_minutes, time.perf_counter() - done))
    cbs += list(callbacks)
    resume = d.is_dir() and any(d.iterdir())
    print(
        f"stage {stage.index}/{len(recipe.stages)} ({stage.name}): "
        + (f"resuming at {checkpoints[-1][0]:,} steps" if checkpoints else "training")
        + (f" from {init}" if init is not None and not checkpoints else "")
        + f" -> {d}",
        flush=True,
    )
    try:
        return train(cfg, d, resume=resume, callbacks=cbs)
    except RunFolderError as exc:
        raise RunFolderError(
            f"stage {stage.index} ({stage.name}): {exc} (or delete {d} to retrain that stage)"
        ) from None


def _select_stage(recipe: Recipe, out: Path, stage: Stage, summary: Mapping[str, Any]) -> dict[str, Any]:
    """The model the stage hands on: its final model, or the checkpoint ``select`` chooses (into selected/)."""
    d = recipe.stage_dir(out, stage)
    rel = d.relative_to(out)
    if stage.select is None:
        return {
            "folder": str(rel),
            "run": str(rel),
            "checkpoint_steps": int(summary["num_timesteps"]),
            "rule": "the final model (no select)",
            "successes": None,
            "episodes": None,
            "selection_wall_time_s": 0.0,
        }
    from .selection import select_checkpoint

    sel = stage.select
    by_name = {s.name: s for s in recipe.stages}
    runs = [recipe.stage_dir(out, by_name[n]) for n in sel["include"]] + [d]
    print(f"stage {stage.index} ({stage.name}): selecting among the checkpoints of {', '.join(r.name for r in runs)}")
    t0 = time.perf_counter()
    res = select_checkpoint(runs, d / SELECTED_DIR, sel["heights"], sel["gaps"], sel["seed"], sel["env_ids"])
    row = res["selected_from"]
    return {
        "folder": str(rel / SELECTED_DIR),
        "run": str(Path(row["run"]).relative_to(out)),
        "checkpoint_steps": int(row["steps"]),
        "rule": SELECTION_RULE,
        "successes": row["successes"],
        "episodes": row["episodes"],
        "validation": res["validation"],
        "selection_wall_time_s": time.perf_counter() - t0,
    }


def run_recipe(
    recipe: Recipe,
    out: str | Path,
    resume: bool = False,
    overwrite: bool = False,
    callbacks: Sequence[Any] = (),
    stop_after: int | None = None,
) -> dict[str, Any]:
    """Run ``recipe``'s stages in order into ``out`` (module docstring) and write the final chosen model there;
    returns the final training summary (or, with ``stop_after``, the records of the stages run so far).

    Args:
        recipe: ``load_recipe`` / ``resolve_recipe``.
        out: the recipe's run folder. Not empty: refused unless ``resume`` (skip finished stages, continue the
            unfinished one) or ``overwrite`` (delete what it holds first).
        callbacks: ``train(callbacks=...)`` of every stage (report functions, SB3 callbacks; an SB3 callback sees
            the warm-started model at its training start).
        stop_after: stop once this many stages are finished (the rest stays for a resume).
    """
    out = Path(out)
    stored = _check_out(recipe, out, resume, overwrite)
    if stored is not None:
        _check_stages(recipe, out)
    if overwrite and out.is_dir():
        run_folder.clear_run_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    if stored is not None and stored.get("recipe") == recipe.raw:
        command = stored["command"]  # the same recipe: the command that started it still reproduces it
        config_file = stored.get("config_file", recipe.source)
    else:
        command, config_file = _command(recipe, out), recipe.source
        if stored is not None:
            print(f"--resume: the recipe differs from the one {out} was started with; its finished stages are checked")
    run_record = {
        "command": command,
        "config_file": config_file,
        "overrides": recipe.overrides,
        "recipe": recipe.raw,
        "status": "running",
        "stages": [s.folder for s in recipe.stages],
    }
    write_text(out / RECIPE_FILE, yaml.safe_dump(recipe.raw, sort_keys=False))
    _write_json(out / RECIPE_RUN_FILE, run_record)

    records: list[dict[str, Any]] = []
    chosen: Path | None = None
    for stage in recipe.stages:
        d = recipe.stage_dir(out, stage)
        init = chosen if stage.init == "previous" else None
        init_sha = _sha256(init / MODEL_FILE) if init is not None else None
        rec = _finished_record(recipe, out, stage, init_sha)
        if rec is not None:
            print(f"stage {stage.index} ({stage.name}): finished ({d})")
        else:
            summary = _train_stage(recipe, out, stage, init, callbacks)
            recipe_summary = {
                **summary,
                "budget_minutes": stage.max_wall_minutes,
                "init_from": str(init) if init is not None else None,
                "config_file": config_file,
                "stage": stage.name,
            }
            _write_json(d / RECIPE_SUMMARY_FILE, recipe_summary)
            choice = _select_stage(recipe, out, stage, summary)
            rec = {
                "index": stage.index,
                "name": stage.name,
                "spec_hash": stage.spec_hash(),
                "init_from": str(init.relative_to(out)) if init is not None else None,
                "init_sha256": init_sha,
                "num_timesteps": int(summary["num_timesteps"]),
                "total_timesteps_requested": int(summary["total_timesteps_requested"]),
                "wall_time_s": float(summary["wall_time_s"]),
                "max_wall_minutes": stage.max_wall_minutes,
                "resumed_from_steps": summary.get("resumed_from_steps"),
                "last_eval": summary.get("last_eval"),
                "chosen": choice,
            }
            _write_json(d / SELECTION_FILE, rec)  # last: the stage is finished from here on
        chosen = out / rec["chosen"]["folder"]  # records hold paths relative to out: the folder may move
        records.append(rec)
        if stop_after is not None and len(records) >= stop_after and len(records) < len(recipe.stages):
            print(f"stopped after stage {stage.index} ({stage.name}); --resume runs the rest")
            return {"stopped_after": stage.name, "stages": records}
    assert chosen is not None  # a recipe has at least one stage
    return _finalize(recipe, out, run_record, records, chosen)


def _finalize(
    recipe: Recipe, out: Path, run_record: dict[str, Any], records: list[dict[str, Any]], chosen: Path
) -> dict[str, Any]:
    """The final chosen model, its config and the recipe's training summary in ``out``."""
    for name in (VECNORMALIZE_FILE, MODEL_FILE):  # statistics first, as every checkpoint of the trainer
        _copy(chosen / name, out / name)
    _copy(chosen / CONFIG_FILE, out / CONFIG_FILE)
    last = recipe.stages[-1].cfg
    final = records[-1]["chosen"]
    train_wall = sum(r["wall_time_s"] for r in records)
    select_wall = sum(r["chosen"]["selection_wall_time_s"] for r in records)
    how = (
        f"the checkpoint with the most successes ({final['successes']}/{final['episodes']}) on the validation set"
        if final["successes"] is not None
        else "the final model of the last stage"
    )
    summary = {
        "algo": last["algo"],
        "env_id": last["env_id"],
        "seed": last["seed"],
        "command": run_record["command"],
        "config_file": run_record["config_file"],
        "overrides": run_record["overrides"],
        "recipe": recipe.raw,
        "num_timesteps": sum(r["num_timesteps"] for r in records),
        "wall_time_s": train_wall + select_wall,
        "training_wall_time_s": train_wall,
        "selection_wall_time_s": select_wall,
        "model_file": f"{final['run']} at {final['checkpoint_steps']} steps: {how}",
        "validation": final.get("validation"),
        "stages": [
            {
                "index": r["index"],
                "name": r["name"],
                "folder": str(Path(STAGES_DIR) / f"{r['index']}_{r['name']}"),
                "init_from": r["init_from"],
                "num_timesteps": r["num_timesteps"],
                "total_timesteps_requested": r["total_timesteps_requested"],
                "wall_time_s": r["wall_time_s"],
                "max_wall_minutes": r["max_wall_minutes"],
                "chosen": {k: v for k, v in r["chosen"].items() if k != "validation"},
            }
            for r in records
        ],
        "versions": versions(),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "note": "num_timesteps and wall_time_s add up every stage; a stage's wall time counts its earlier sessions "
        "up to the checkpoint it was resumed from",
    }
    _write_json(out / SUMMARY_FILE, summary)
    _write_json(out / RECIPE_RUN_FILE, {**run_record, "status": "complete"})
    print(
        f"recipe {recipe.source}: {summary['num_timesteps']:,} steps in {summary['wall_time_s']:.0f} s -> "
        f"{out / MODEL_FILE} ({summary['model_file']})"
    )
    return summary
