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

import hashlib
import json
import re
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
from .run_folder import (
    SUMMARY_FILE,
    find_checkpoints,
    run_status,
)
from .selection import VALIDATION_HEIGHTS

__all__ = [
    "STAGE_KEYS",
    "SELECT_KEYS",
    "Recipe",
    "Stage",
    "is_recipe",
    "load_recipe",
    "resolve_recipe",
    "describe_recipe",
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
