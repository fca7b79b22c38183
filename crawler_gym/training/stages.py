"""Recipes as data: a config with ``stages:``, run stage after stage into one folder, resumable.

A recipe is a config (``crawler_gym.training.config``, ``base:`` inheritance included) with a ``stages`` list. Each
item is a config overlay merged over the config of the stage before it (the first over the recipe's top-level
keys), mappings key by key, so a stage writes only what changes (``env_kwargs.step_height_range``,
``failure_penalty``, ``learning_rate``, ``seed``, ``n_envs``, ...; ``total_timesteps`` is the stage's budget in
env steps), plus the stage keys (:data:`STAGE_KEYS`):

- ``name``: the stage's folder name (default ``stage<i>``);
- ``init``: ``previous`` (the default from stage 2 on: warm start from the previous stage's chosen model, weights,
  optimizer and VecNormalize statistics, ``weights.load_weights``) or ``none`` (the default of stage 1);
- ``select``: checkpoint selection on a validation set (``selection.select_checkpoint``: the most successes, the
  later checkpoint on a tie): ``heights`` [m], ``gaps`` (validation gaps per height), ``seed``, ``env_ids`` and
  ``include`` (earlier stages whose checkpoints compete too); defaults ``selection.VALIDATION_HEIGHTS``,
  ``protocol.VALIDATION_GAPS``, ``protocol.VALIDATION_SEED``, ``protocol.DEFAULT_ENV_ID``. ``select: {}`` takes
  every default; without ``select`` the stage hands on its final model;
- ``max_wall_minutes``: an optional wall-clock cap (the budget is ``total_timesteps``; a cap makes a stage's length
  depend on the machine, so it is for safety, not the recipe).

    runs/<name>/recipe.yaml          the recipe as run: bases merged, command-line overrides in every stage
    runs/<name>/recipe_run.json      the command that reproduces the run, the config file, the overrides, status
    runs/<name>/stages/<i>_<name>/   stage i: a train() run folder, recipe_summary.json, selection.json (which
                                     model the stage hands on) and, with select, selected/ (that checkpoint)
    runs/<name>/model.zip            the final chosen model, vecnormalize.pkl beside it, config.yaml (the config of
                                     the run it came from: the last stage's unless an included stage won) and
                                     training_summary.json (command, recipe, per-stage steps, wall times and
                                     choices, totals)

A stage is finished when its folder holds its ``training_summary.json`` and ``selection.json``; a resume skips
finished stages (after checking they were run with the same spec, from the same model), continues an unfinished
one from its newest checkpoint (``train(resume=True)``) and selects where training was done but selection was
not. Command-line overrides apply to every stage's config (they win over the stages' own values).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import platform
import re
import shlex
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..protocol import DEFAULT_ENV_ID, VALIDATION_GAPS, VALIDATION_SEED
from .config import (
    DEFAULTS,
    ConfigError,
    apply_overrides,
    canonical_algo,
    config_diff,
    effective_timesteps,
    env_spec,
    fingerprint,
    hyperparameter_names,
    merge,
    read_config,
    resolve_config,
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
    clear_run_folder,
    find_checkpoints,
    read_progress,
    run_status,
    versions,
    write_text,
)
from .selection import SELECTION_RULE, VALIDATION_HEIGHTS

__all__ = [
    "STAGE_KEYS",
    "SELECT_KEYS",
    "Recipe",
    "Stage",
    "is_recipe",
    "load_recipe",
    "resolve_recipe",
    "describe_recipe",
    "run_recipe",
    "stage_state",
]

#: The keys of a stages item that are no config keys.
STAGE_KEYS = ("name", "init", "select", "max_wall_minutes")
#: The keys of a stage's ``select``.
SELECT_KEYS = ("heights", "gaps", "seed", "env_ids", "include")
#: The values of a stage's ``init``.
INIT_VALUES = ("previous", "none")

RECIPE_FILE = "recipe.yaml"
RECIPE_RUN_FILE = "recipe_run.json"
STAGES_DIR = "stages"
SELECTION_FILE = "selection.json"
SELECTED_DIR = "selected"

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


@dataclass(frozen=True)
class Stage:
    """One resolved stage of a recipe."""

    index: int  # 1-based
    name: str
    cfg: dict[str, Any]  # the resolved config (resolve_config)
    init: str  # "previous" or "none"
    select: dict[str, Any] | None  # every key of SELECT_KEYS, or None
    max_wall_minutes: float | None

    @property
    def folder(self) -> str:
        return f"{self.index}_{self.name}"

    def spec_hash(self) -> str:
        """A hash of what defines the stage's result: the config's fingerprint, its budget, init, select, cap."""
        spec = {
            "name": self.name,
            "fingerprint": fingerprint(self.cfg),
            "total_timesteps": self.cfg["total_timesteps"],
            "init": self.init,
            "select": self.select,
            "max_wall_minutes": self.max_wall_minutes,
        }
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Recipe:
    """A resolved recipe: where it was read from, its raw form as run and its stages."""

    source: str
    raw: dict[str, Any]  # bases merged, overrides written into every stage: what RECIPE_FILE holds
    overrides: dict[str, Any]
    stages: tuple[Stage, ...]

    def stage_dir(self, out: str | Path, stage: Stage) -> Path:
        return Path(out) / STAGES_DIR / stage.folder


# ------------------------------------------------------------------------------------------------------- resolve
def is_recipe(raw: Mapping[str, Any]) -> bool:
    """Whether a raw config (``config.read_config``) is a recipe."""
    return "stages" in raw


def load_recipe(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Recipe:
    """The recipe at ``path`` (its ``base`` chain merged) with dotted-key ``overrides`` applied to every stage,
    every stage resolved and validated; a one-line ``ConfigError`` otherwise."""
    try:
        raw = read_config(path)
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"recipe {path}: {' '.join(str(exc).split())}") from None
    return resolve_recipe(raw, str(path), overrides)


def _fail(msg: str) -> ConfigError:
    return ConfigError(" ".join(msg.split()))


def _number_list(value: Any, where: str, positive: bool = True) -> list[float]:
    values = value if isinstance(value, list) else [value]
    if not values or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        raise _fail(f"{where} must be a number or a non-empty list of numbers, got {value!r}")
    if positive and any(v <= 0 for v in values):
        raise _fail(f"{where} must be > 0, got {value!r}")
    return [float(v) for v in values]


def _resolve_select(value: Any, where: str, earlier: Sequence[str]) -> dict[str, Any] | None:
    if value is None or value is False:
        return None
    if value is True:
        value = {}
    if not isinstance(value, Mapping):
        raise _fail(f"{where}: select must be a mapping of {list(SELECT_KEYS)} (or {{}} for the defaults)")
    unknown = sorted(set(value) - set(SELECT_KEYS))
    if unknown:
        raise _fail(f"{where}: unknown select key(s) {unknown}; allowed: {list(SELECT_KEYS)}")
    gaps, seed = value.get("gaps", VALIDATION_GAPS), value.get("seed", VALIDATION_SEED)
    for key, v, low in (("gaps", gaps, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise _fail(f"{where}: select.{key} must be an int >= {low}, got {v!r}")
    env_ids = value.get("env_ids", [DEFAULT_ENV_ID])
    env_ids = [env_ids] if isinstance(env_ids, str) else env_ids
    if not isinstance(env_ids, list) or not env_ids or not all(isinstance(e, str) for e in env_ids):
        raise _fail(f"{where}: select.env_ids must be an env id or a non-empty list of them, got {env_ids!r}")
    try:
        env_ids = [env_spec(e).id for e in env_ids]
    except ValueError as exc:
        raise _fail(f"{where}: select.env_ids: {exc}") from None
    include = value.get("include", [])
    include = [include] if isinstance(include, str) else include
    if not isinstance(include, list) or any(n not in earlier for n in include):
        raise _fail(f"{where}: select.include must name earlier stages {list(earlier)}, got {include!r}")
    return {
        "heights": _number_list(value.get("heights", list(VALIDATION_HEIGHTS)), f"{where}: select.heights"),
        "gaps": gaps,
        "seed": seed,
        "env_ids": env_ids,
        "include": [n for n in earlier if n in include],  # in stage order: the later checkpoint wins a tie
    }


def resolve_recipe(
    raw: Mapping[str, Any], source: str = "recipe", overrides: Mapping[str, Any] | None = None
) -> Recipe:
    """``raw`` (a recipe mapping, bases merged) resolved stage by stage; ``overrides`` (dotted config keys) apply
    to every stage. A one-line ``ConfigError`` names the first bad key or value."""
    raw = dict(raw)
    overrides = dict(overrides or {})
    items = raw.pop("stages", None)
    if not isinstance(items, list) or not items:
        raise _fail(f"{source}: stages must be a non-empty list of stage mappings, got {items!r}")
    for key in raw:
        if key in STAGE_KEYS:
            raise _fail(f"{source}: {key} is a stage key: it belongs in a stages item")
    for key in overrides:
        top = str(key).split(".")[0]
        if top in STAGE_KEYS or top == "stages":
            raise _fail(f"override {key}: stage keys {list(STAGE_KEYS)} are set in the recipe, not as overrides")
    stages: list[Stage] = []
    as_run: list[dict[str, Any]] = []
    merged: dict[str, Any] = raw
    for i, item in enumerate(items, start=1):
        if not isinstance(item, Mapping):
            raise _fail(f"{source}: stage {i} must be a mapping (config keys and {list(STAGE_KEYS)}), got {item!r}")
        name = item.get("name", f"stage{i}")
        where = f"{source}: stage {i} ({name})"
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise _fail(
                f"{source}: stage {i}: name must be a folder name (letters, digits, _ . -; a letter or digit "
                f"first), got {name!r}"
            )
        if name in [s.name for s in stages]:
            raise _fail(f"{where}: the name is used by an earlier stage")
        overlay = {k: v for k, v in item.items() if k not in STAGE_KEYS}
        overlay = apply_overrides(overlay, overrides) if overrides else overlay
        candidate = merge(merged, overlay)
        try:
            algo = canonical_algo(candidate.get("algo", DEFAULTS["algo"]))
        except ValueError as exc:
            raise _fail(f"{where}: {exc}") from None
        hyper = hyperparameter_names(algo)
        unknown = sorted(set(item) - set(STAGE_KEYS) - set(DEFAULTS) - hyper)
        if unknown:
            raise _fail(
                f"{where}: unknown key(s) {unknown}; allowed: the stage keys {list(STAGE_KEYS)}, the config keys "
                f"{sorted(DEFAULTS)} and the {algo} hyperparameters {sorted(hyper)}"
            )
        init = item.get("init", "previous" if i > 1 else "none")
        if init not in INIT_VALUES:
            raise _fail(f"{where}: init must be one of {list(INIT_VALUES)}, got {init!r}")
        if init == "previous" and i == 1:
            raise _fail(f"{where}: init previous: the first stage has no previous stage")
        select = _resolve_select(item.get("select"), where, [s.name for s in stages])
        cap = item.get("max_wall_minutes")
        if cap is not None:
            if isinstance(cap, bool) or not isinstance(cap, (int, float)) or cap <= 0:
                raise _fail(f"{where}: max_wall_minutes must be a number > 0 (or absent: no cap), got {cap!r}")
            cap = float(cap)
        try:
            cfg = resolve_config(candidate, source=where)
        except ValueError as exc:
            raise _fail(str(exc)) from None
        merged = candidate
        stages.append(Stage(i, name, cfg, init, select, cap))
        as_run.append({**{k: item[k] for k in STAGE_KEYS if k in item}, **overlay})
    return Recipe(source, {**raw, "stages": as_run}, overrides, tuple(stages))


# ------------------------------------------------------------------------------------------------------- describe
def _fmt_steps(cfg: Mapping[str, Any]) -> str:
    total = int(cfg["total_timesteps"])
    end = effective_timesteps(cfg)
    if end is None:
        return f"{total:,} steps (then whole episodes)"
    return f"{total:,} steps" + (f" (-> {end:,}: whole rollouts)" if end != total else "")


def _fmt_select(sel: Mapping[str, Any] | None) -> str:
    if sel is None:
        return "none (the final model)"
    heights = "/".join(f"{h * 1e3:g}" for h in sel["heights"])
    text = f"{heights} mm x {sel['gaps']} gaps on {', '.join(sel['env_ids'])} (seed {sel['seed']})"
    return text + (f", with the checkpoints of {', '.join(sel['include'])}" if sel["include"] else "")


def stage_state(recipe: Recipe, out: str | Path, stage: Stage) -> str:
    """What the stage's folder under ``out`` holds: ``finished``, ``selecting`` (trained, not selected),
    ``at <steps> steps`` (a checkpoint to resume from) or ``not started``."""
    d = recipe.stage_dir(out, stage)
    if (d / SUMMARY_FILE).is_file() and (d / SELECTION_FILE).is_file():
        return "finished"
    status = run_status(d)
    if status and status.get("status") == "complete" and (d / SUMMARY_FILE).is_file():
        return "selecting"
    ckpts = find_checkpoints(d)
    return f"at {ckpts[-1][0]:,} steps" if ckpts else "not started"


def describe_recipe(recipe: Recipe, out: str | Path | None = None) -> str:
    """The resolved stages, one block each (name, steps, init, select, cap and the keys that changed), and, if
    ``out`` exists, what each stage's folder holds."""
    n = len(recipe.stages)
    lines = [f"recipe {recipe.source}: {n} stage{'s' * (n != 1)}" + (f" -> {out}" if out else "")]
    prev: Stage | None = None
    for s in recipe.stages:
        init = "none" if s.init == "none" else f"previous ({prev.name if prev else '?'})"
        cfg = s.cfg
        head = f"  {s.index} {s.name}: {_fmt_steps(cfg)}, seed {cfg['seed']}, {cfg['algo']} on {cfg['env_id']}"
        if out is not None and Path(out).is_dir():
            head += f"  [{stage_state(recipe, out, s)}]"
        lines.append(head)
        lines.append(f"      init {init}; select {_fmt_select(s.select)}")
        if s.max_wall_minutes is not None:
            lines.append(f"      wall-clock cap {s.max_wall_minutes:g} min")
        if prev is not None:
            changed = [k for k in config_diff(prev.cfg, cfg) if k != "total_timesteps"]
            if changed:
                lines.append(f"      changes {', '.join(changed)}")
        prev = s
    total = sum(effective_timesteps(s.cfg) or s.cfg["total_timesteps"] for s in recipe.stages)
    lines.append(f"  total {total:,} env steps")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------------------ run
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
    checkpoints = find_checkpoints(d)
    cbs: list[Any] = []
    if init is not None and not checkpoints:  # a resumed stage continues its own checkpoint, not the warm start
        from .callbacks import WarmStartCallback

        cbs.append(WarmStartCallback(init))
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
        clear_run_folder(out)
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
