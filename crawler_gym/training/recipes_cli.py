"""Training recipes at a wall-clock budget, their evaluation on the fixed start-gap grid, checkpoint selection,
multi-seed aggregates, learning curves and robustness reports.

    # train until a wall-clock budget (the run then ends evaluated and saved, as every training.train run), optionally
    # starting from a trained policy's weights and VecNormalize statistics (fine-tuning):
    python -m training.recipes train --config configs/ppo_tall.yaml --out runs/ppo_tall_s0 --minutes 13 \\
        [--seed S] [--init crawler_gym/models/ppo_crawler_step] [--set KEY=VALUE ...]
    # success on the 26 start gaps 0.10-0.35 m (1 cm apart) x step heights, at the paper's friction:
    python -m training.recipes grid --run runs/ppo_tall_s0 [--model model.zip] --out docs/results/x.json \\
        [--heights 0.175:0.195:0.0025] [--env-id CrawlerStep-v0] [--env-kwargs JSON] [--repeats N]
    # model selection: the best checkpoint of one seed's runs on a validation set (random gaps, not the grid's):
    python -m training.recipes select --run runs/a_s0 [--run runs/a_more_s0] --out runs/a_sel_s0 \\
        [--heights 0.185,0.19,0.195] [--gaps 32] [--seed 20261213] [--env-id ID ...]
    # per-seed tables, IQM with 95 % stratified bootstrap intervals, learning curves (PNG):
    python -m training.recipes aggregate --grid docs/results/a.json ... --out docs/results/seeds
    # every checkpoint of a run on the gap grid, and such curves plotted:
    python -m training.recipes curve --run runs/a_s0 --out curves/a_s0.json [--heights 0.175,0.18,0.185,0.19]
    python -m training.recipes plot-curves --curve curves/a_s0.json ... --out curves.png
    # the robustness suite for several policies; success per randomization draw of one policy:
    python -m training.recipes robust --policy LABEL=RUN_DIR ... --out results/robust [--reference-from JSON]
    python -m training.recipes attribution --run RUN_DIR --out results/attribution [--height 0.175]

A chain of stages with step budgets and a selection, written as one config, runs with ``crawler-gym train --config
configs/<recipe>.yaml`` (``crawler_gym.training.stages``; the shipped default: ``configs/ppo_crawler_step.yaml``);
the subcommands here are the single steps.

Why beside ``training.train`` / ``training.evaluate``: ``training.train`` stops at ``total_timesteps``, not at a
wall-clock budget, and cannot start from another run's weights; the evaluation CLI draws its start gaps at random,
while the recipes' goals are stated on the fixed 26-gap grid. The work is the library's:
``crawler_gym.training.recipes`` (stages), ``crawler_gym.training.selection`` (grid, select) and
``crawler_gym.training.reports`` (aggregate, curves, robustness, attribution); this module parses and prints.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import yaml

from ..protocol import DEFAULT_ENV_ID, VALIDATION_GAPS, VALIDATION_SEED
from .selection import VALIDATION_HEIGHTS


def _heights(text: str) -> np.ndarray:
    """``LO:HI:STEP`` [m], HI included."""
    lo, hi, step = (float(x) for x in text.split(":"))
    return np.round(np.arange(lo, hi + step / 2, step), 6)


def _floats(text: str) -> list[float]:
    return [float(h) for h in text.split(",")]


def cmd_train(args: argparse.Namespace) -> None:
    import time

    from .recipes import train_stage

    t0 = time.perf_counter()
    overrides = {}
    for item in args.set:
        k, _, v = item.partition("=")
        overrides[k] = yaml.safe_load(v)
    summary = train_stage(args.config, args.out, args.minutes, args.seed, args.init, overrides, t0=t0)
    print(json.dumps({k: summary[k] for k in ("num_timesteps", "wall_time_s", "fps", "last_eval")}))


def cmd_grid(args: argparse.Namespace) -> None:
    from .selection import grid_report

    kw = json.loads(args.env_kwargs) if args.env_kwargs else None
    out = grid_report(Path(args.run), _heights(args.heights), args.model, args.env_id, kw, args.repeats, args.label)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"{out['label']}: {out['num_timesteps']} steps, 50 % height {out['height_50_text']}")
    for r in out["rows"]:
        print(
            f"  {r['step_height_m'] * 1e3:6.1f} mm  {100 * r['success_rate']:5.1f} %  "
            f"[{100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f}]  {r['outcomes']}"
        )


def cmd_select(args: argparse.Namespace) -> None:
    from .selection import select_checkpoint

    sel = select_checkpoint(args.run, args.out, _floats(args.heights), args.gaps, args.seed, args.env_id)
    row = sel["selected_from"]
    print(f"selected {row['run']} at {row['steps']} steps ({row['successes']}/{row['episodes']}) -> {Path(args.out)}")


def cmd_aggregate(args: argparse.Namespace) -> None:
    from .reports import aggregate

    print(aggregate(args.grid, args.out, args.title, with_iqm=not args.no_aggregate))


def cmd_curve(args: argparse.Namespace) -> None:
    from .reports import checkpoint_curve

    checkpoint_curve(Path(args.run), args.out, np.array(_floats(args.heights)), args.label)


def cmd_plot_curves(args: argparse.Namespace) -> None:
    from .reports import plot_curves

    plot_curves(args.curve, args.out, args.title)


def cmd_attribution(args: argparse.Namespace) -> None:
    from .reports import attribution

    try:
        text = attribution(args.run, args.out, args.height, args.episodes, args.env_id, args.seed, args.model)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    print(text)


def cmd_robust(args: argparse.Namespace) -> None:
    from .reports import robustness_report

    heights, seeds = _floats(args.heights), [int(x) for x in args.seeds.split(",")]
    rows = robustness_report(args.policy, args.out, heights, seeds, args.worlds, args.reference_from)
    for r in rows:
        print(
            f"{r['perturbation']:15s} {r['policy']:12s} {r['step_height_m'] * 1e3:.1f} mm "
            f"{100 * r['success_rate']:5.1f} % [{100 * r['ci_low']:.0f}, {100 * r['ci_high']:.0f}]  ref "
            f"{r['reference_height_m']}"
        )


COMMANDS = {
    "attribution": cmd_attribution,
    "robust": cmd_robust,
    "train": cmd_train,
    "grid": cmd_grid,
    "select": cmd_select,
    "aggregate": cmd_aggregate,
    "curve": cmd_curve,
    "plot-curves": cmd_plot_curves,
}


def build_parser(prog: str = "python -m training.recipes") -> argparse.ArgumentParser:
    """The parser of ``python -m training.recipes`` (one subcommand per recipe step)."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="a training stage at a wall-clock budget, optionally warm-started")
    t.add_argument("--config", required=True)
    t.add_argument("--out", required=True)
    t.add_argument("--minutes", type=float, required=True)
    t.add_argument("--seed", type=int)
    t.add_argument("--init")
    t.add_argument("--set", action="append", default=[])
    g = sub.add_parser("grid", help="success on the 26-gap grid x step heights at the paper's friction")
    g.add_argument("--run", required=True)
    g.add_argument("--model", default="model.zip")
    g.add_argument("--out", required=True)
    g.add_argument("--label")
    g.add_argument("--heights", default="0.175:0.195:0.0025")
    g.add_argument("--env-id", default=DEFAULT_ENV_ID)
    g.add_argument("--env-kwargs")
    g.add_argument("--repeats", type=int, default=1, help="runs of the gap grid (randomized envs: other draws)")
    sl = sub.add_parser("select", help="the best checkpoint of a seed's runs on a validation set")
    sl.add_argument("--run", action="append", required=True)
    sl.add_argument("--out", required=True)
    sl.add_argument("--heights", default=",".join(str(h) for h in VALIDATION_HEIGHTS))
    sl.add_argument("--gaps", type=int, default=VALIDATION_GAPS)
    sl.add_argument("--seed", type=int, default=VALIDATION_SEED)
    sl.add_argument(
        "--env-id",
        action="append",
        help=f"an env the validation episodes run on (repeatable; default {DEFAULT_ENV_ID})",
    )
    a = sub.add_parser("aggregate", help="per-run table, IQM row and learning curves of grid results")
    a.add_argument("--grid", nargs="+", required=True)
    a.add_argument("--out", required=True)
    a.add_argument("--title", default="")
    a.add_argument("--no-aggregate", action="store_true", help="a comparison of recipes: no IQM row")
    c = sub.add_parser("curve", help="every checkpoint of a run on the gap grid")
    c.add_argument("--run", required=True)
    c.add_argument("--out", required=True)
    c.add_argument("--label")
    c.add_argument("--heights", default="0.175,0.18,0.185,0.19")
    p = sub.add_parser("plot-curves", help="curves of `curve` vs env steps and wall time (PNG)")
    p.add_argument("--curve", nargs="+", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--title", default="")
    r = sub.add_parser("robust", help="the robustness suite for several policies on the gap grid")
    r.add_argument("--policy", action="append", required=True, metavar="LABEL=RUN_DIR")
    r.add_argument("--out", required=True)
    r.add_argument("--heights", default="0.165,0.17,0.175")
    r.add_argument("--seeds", default="0,1")
    r.add_argument("--worlds", default="all")
    r.add_argument("--reference-from", help="robustness.json of an earlier run: reuse its references")
    at = sub.add_parser("attribution", help="success per quartile of every randomization draw, one height")
    at.add_argument("--run", required=True)
    at.add_argument("--model", default="model.zip")
    at.add_argument("--out", required=True, help="output path without suffix (.json and .md are written)")
    at.add_argument("--height", type=float, default=0.175)
    at.add_argument("--episodes", type=int, default=512)
    at.add_argument("--env-id", default="CrawlerStepRandomized-v0")
    at.add_argument("--seed", type=int, default=777)
    return ap


def main(argv: list[str] | None = None) -> None:
    """Run one subcommand of ``python -m training.recipes``."""
    args = build_parser().parse_args(argv)
    COMMANDS[args.cmd](args)


if __name__ == "__main__":
    main()
