"""Train a policy on a crawler_gym env (Stable-Baselines3 / sb3-contrib, native batched env).

    python -m training.train --config configs/ppo.yaml [--out DIR] [--resume | --overwrite] [--total-timesteps N]
                             [--seed S] [--n-envs N] [--set KEY=VALUE ...]

The command line of ``crawler_gym.training.train.train`` (also ``crawler-gym train`` and ``python -m
crawler_gym.training.cli``): the config file, CLI overrides over it, the run folder. The config's keys are in
``crawler_gym.training.config``, the run folder's layout in ``crawler_gym.training.run_folder``.

A run folder that is not empty is refused unless ``--resume`` (continue from its newest checkpoint; the config must
have the run's fingerprint, so a foreign config or checkpoint is refused) or ``--overwrite`` (delete it first).
``--resume --out DIR`` without ``--config`` continues the run with its own ``DIR/config.yaml``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from ..cli_args import ArgumentParser
from .config import ConfigError, load_config
from .run_folder import CONFIG_FILE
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
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Parse ``argv``, load the config with its overrides and train; returns the training summary. User errors
    end in one line on stderr (exit status 2), before anything is written."""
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
