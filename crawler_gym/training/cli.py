"""Train a policy on a crawler_gym env (Stable-Baselines3 / sb3-contrib, native batched env).

    python -m training.train --config configs/ppo.yaml [--out DIR] [--resume | --overwrite] [--total-timesteps N]
                             [--seed S] [--n-envs N] [--set KEY=VALUE ...] [--dry-run]

The command line of ``crawler_gym.training.train.train`` (also ``crawler-gym train`` and ``python -m
crawler_gym.training.cli``): the config file, CLI overrides over it, the run folder. The config's keys are in
``crawler_gym.training.config``, the run folder's layout in ``crawler_gym.training.run_folder``.

A run folder that is not empty is refused unless ``--resume`` (continue from its newest checkpoint; the config must
have the run's fingerprint, so a foreign config or checkpoint is refused) or ``--overwrite`` (delete it first).
``--resume --out DIR`` without ``--config`` continues the run with its own ``DIR/config.yaml``.

A config with ``stages:`` is a recipe (``crawler_gym.training.stages``): its stages run in order into
``DIR/stages/<i>_<name>/``, each warm-started from the one before, and the chosen model ends in ``DIR`` itself;
``--resume`` skips the finished stages and continues the unfinished one (without ``--config`` it reads
``DIR/recipe.yaml``). Overrides apply to every stage. ``--dry-run`` prints the resolved stages (or config) and exits.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from ..cli_args import ArgumentParser
from .config import ConfigError, apply_overrides, effective_timesteps, read_config, resolve_config
from .run_folder import CONFIG_FILE
from .stage_runner import run_recipe
from .stages import RECIPE_FILE, RECIPE_RUN_FILE, describe_recipe, is_recipe, resolve_recipe
from .train import train


def build_parser(prog: str = "crawler-gym train") -> argparse.ArgumentParser:
    """The parser of ``crawler-gym train`` (also ``python -m training.train``)."""
    ap = ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML config (default with --resume: the run folder's config.yaml)")
    ap.add_argument("--total-timesteps", type=int, help="override total_timesteps [env steps]")
    ap.add_argument("--out", help="run folder (default: runs/<config name>)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    ap.add_argument("--overwrite", action="store_true", help="delete what --out holds and start a new run there")
    ap.add_argument("--seed", type=int, help="override seed")
    ap.add_argument("--n-envs", type=int, help="override n_envs")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config key, dotted for sections (eval.n_envs=8); VALUE is YAML",
    )
    ap.add_argument("--no-progress-bar", action="store_true", help="no tqdm/rich progress bar")
    ap.add_argument(
        "--dry-run", action="store_true", help="print the resolved stages (or config) and exit without training"
    )
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Parse ``argv``, load the config (or recipe) with its overrides and train; returns the training summary. User
    errors end in one line on stderr (exit status 2), before anything is written (a stage of a recipe refused on a
    resume: before anything more is written)."""
    ap = build_parser()
    args = ap.parse_args(argv)
    config_path = args.config
    if config_path is None:
        # A recipe's folder holds the last stage's config.yaml too: its recipe comes first.
        found = [Path(args.out) / n for n in (RECIPE_FILE, CONFIG_FILE)] if args.resume and args.out else []
        found = [p for p in found if p.is_file() and (p.name != RECIPE_FILE or (p.parent / RECIPE_RUN_FILE).is_file())]
        if not found:
            ap.error("--config is required (without it, --resume --out DIR reads DIR/recipe.yaml or DIR/config.yaml)")
        config_path = found[0]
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
    out = Path(args.out) if args.out else Path("runs") / Path(config_path).stem
    try:
        raw = read_config(config_path)
        if is_recipe(raw):
            recipe = resolve_recipe(raw, str(config_path), overrides)
        else:
            cfg = resolve_config(apply_overrides(raw, overrides), source=str(config_path))
    except (OSError, ValueError, yaml.YAMLError) as exc:
        ap.error(str(exc) if isinstance(exc, ValueError) else f"--config {config_path}: {exc}")
    if args.dry_run:
        if is_recipe(raw):
            print(describe_recipe(recipe, out))
            return {"dry_run": True, "stages": [s.name for s in recipe.stages]}
        end = effective_timesteps(cfg)
        print(
            f"config {config_path}: {cfg['total_timesteps']:,} steps"
            + (f" (-> {end:,}: whole rollouts)" if end not in (None, cfg["total_timesteps"]) else "")
            + f", seed {cfg['seed']}, {cfg['algo']} on {cfg['env_id']} -> {out}"
        )
        return {"dry_run": True, "stages": []}
    try:
        if is_recipe(raw):
            return run_recipe(recipe, out, resume=args.resume, overwrite=args.overwrite)
        return train(cfg, out, resume=args.resume, overwrite=args.overwrite)
    except ConfigError as exc:  # values the env or algorithm refuse, run folder conflicts (nothing written)
        ap.error(str(exc))
    raise AssertionError("unreachable")


if __name__ == "__main__":
    main()
