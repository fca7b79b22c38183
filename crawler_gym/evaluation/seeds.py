"""Multi-seed evidence: evaluate the runs of one or more recipes (one training run per seed) on the start-gap grid,
aggregate over seeds with the interquartile mean and its 95 % stratified bootstrap interval (rliable's
definitions, as statistics.iqm_interval computes them), and draw the learning curves.

    crawler-gym evaluate seeds --group ppo=runs/ppo_s0,runs/ppo_s1,... [--group tqc=runs/tqc_s0,...] \\
        [--heights 0.165:0.20:0.005] [--success-heights 0.18,0.185,0.19] [--gaps 0.10:0.35:0.01] \\
        [--out results/seeds]

For every run (a ``crawler-gym train`` folder, or a model zip): success at every height of ``--heights`` and
``--success-heights`` on every start gap of ``--gaps`` (the paper's concrete step on tile), the 50 %-success height
from the logistic fit over those episodes, and the success at each ``--success-heights`` value. Per recipe: IQM and
interval of each metric over its seeds (a run whose 50 % height is not bracketed is left out of that metric and
counted). Learning curves: the run folder's ``eval/evaluations.npz`` (success rate per evaluation) against env
steps and against wall time (the checkpoints' recorded wall times, ``checkpoints/progress.json``, and the
training summary's end point, interpolated linearly).

Outputs in ``--out``: ``seeds.csv`` (``SEED_COLUMNS``, one row per run and metric), ``aggregate.csv``
(``AGGREGATE_COLUMNS``), ``seeds.json`` and ``learning_curves.png``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..cli_args import ArgumentParser, parse_range, positive_int
from ..protocol import DEFAULT_ENV_ID, DEFAULT_NUM_ENVS, PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION
from .runner import GAP_GRID_SPEC, Scenario, load_policies, progress_bar, run_episodes
from .statistics import BOOTSTRAP_REPS, fit_height_50, iqm_interval
from .sweeps import write_csv

SEED_COLUMNS = ("group", "run", "metric", "value")
AGGREGATE_COLUMNS = ("group", "metric", "runs", "runs_used", "iqm", "ci_low", "ci_high")
#: Step heights [m] of the 50 %-height fit (``LO:HI:STEP``) and those whose success is reported.
DEFAULT_HEIGHTS = "0.165:0.20:0.005"
DEFAULT_SUCCESS_HEIGHTS = (0.180, 0.185, 0.190)


def learning_curve(run_dir: str | Path) -> dict[str, np.ndarray]:
    """``env_steps``, ``wall_s`` and ``success`` (the evaluation success rate) of a training run folder; empty
    arrays where the run has no ``eval/evaluations.npz``. Wall times come from ``checkpoints/progress.json`` (either
    ``{steps: seconds}`` or ``{steps: {"wall_time_s": seconds, ...}}``) and ``training_summary.json``'s
    ``num_timesteps`` / ``wall_time_s``, linearly interpolated at the evaluation steps (NaN without any)."""
    run = Path(run_dir)
    ev = run / "eval" / "evaluations.npz"
    if not ev.is_file():
        return {k: np.zeros(0) for k in ("env_steps", "wall_s", "success")}
    data = np.load(ev)
    steps = np.asarray(data["timesteps"], dtype=float)
    if "successes" in data and np.asarray(data["successes"]).size:
        success = np.asarray(data["successes"], dtype=float).mean(axis=1)
    else:
        success = np.full(len(steps), np.nan)
    known: dict[float, float] = {0.0: 0.0}
    for prog in (run / "checkpoints" / "progress.json", run / "progress.json"):
        if prog.is_file():
            for k, v in json.loads(prog.read_text()).items():
                w = v.get("wall_time_s") if isinstance(v, Mapping) else v
                if w is not None:
                    known[float(k)] = float(w)
    summary = run / "training_summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text())
        if s.get("num_timesteps") and s.get("wall_time_s"):
            known[float(s["num_timesteps"])] = float(s["wall_time_s"])
    xs = np.array(sorted(known))
    wall = np.interp(steps, xs, [known[x] for x in xs]) if len(xs) > 1 else np.full(len(steps), np.nan)
    return {"env_steps": steps, "wall_s": wall, "success": success}


def evaluate_run(
    policy: Any,
    heights: Sequence[float],
    gaps: np.ndarray,
    success_heights: Sequence[float],
    env_id: str = DEFAULT_ENV_ID,
    num_envs: int = DEFAULT_NUM_ENVS,
    bar: Any = None,
) -> dict[str, Any]:
    """Metrics of one policy on the gap grid: ``height_50_m`` (logistic fit, None if not bracketed) with its fit,
    ``success_<mm>`` per success height, and the per-height success rates."""
    hs = sorted({round(float(h), 9) for h in (*heights, *success_heights)})
    scen = [Scenario(h, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g)) for h in hs for g in gaps]
    res = run_episodes(policy, scen, num_envs=num_envs, env_id=env_id, progress=bar)
    ok = res["success"].reshape(len(hs), len(gaps))
    fit = fit_height_50(np.repeat(hs, len(gaps)), res["success"])
    out: dict[str, Any] = {"height_50_m": fit.height_50_m if fit.bracketed else None, "height_50": fit.to_dict()}
    rate = dict(zip(hs, ok.mean(axis=1).tolist(), strict=True))
    for h in success_heights:
        out[f"success_{h * 1e3:g}mm"] = rate[round(float(h), 9)]
    out["success_by_height"] = {f"{h:g}": r for h, r in rate.items()}
    return out


def aggregate(values: Sequence[float | None], reps: int = BOOTSTRAP_REPS, seed: int = 0) -> dict[str, Any]:
    """IQM and 95 % stratified bootstrap interval over the runs that have a value (one task)."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if len(v) == 0:
        return {"runs": len(values), "runs_used": 0, "iqm": None, "ci_low": None, "ci_high": None}
    iq, lo, hi = iqm_interval(v[:, None], reps=reps, seed=seed)
    return {"runs": len(values), "runs_used": int(len(v)), "iqm": iq, "ci_low": lo, "ci_high": hi}


def _parse_groups(specs: Sequence[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for spec in specs:
        name, sep, runs = spec.partition("=")
        if not sep or not name.strip() or not runs.strip():
            raise ValueError(f"--group must be NAME=RUN[,RUN...], got {spec!r}")
        if name in groups:
            raise ValueError(f"--group {name} given twice")
        groups[name.strip()] = [r.strip() for r in runs.split(",") if r.strip()]
    return groups


def build_parser() -> ArgumentParser:
    """The parser of ``crawler-gym evaluate seeds``."""
    ap = ArgumentParser(prog="crawler-gym evaluate seeds", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--group",
        action="append",
        required=True,
        metavar="NAME=RUN[,RUN...]",
        help="a recipe and its runs (run folders or model zips, one per seed); repeatable",
    )
    ap.add_argument(
        "--heights", default=DEFAULT_HEIGHTS, metavar="LO:HI:STEP", help="step heights [m] of the 50 %%-height fit"
    )
    ap.add_argument(
        "--success-heights",
        default=",".join(f"{h:g}" for h in DEFAULT_SUCCESS_HEIGHTS),
        metavar="H1,H2,...",
        help="step heights [m] whose success is reported",
    )
    ap.add_argument("--gaps", default=GAP_GRID_SPEC, metavar="LO:HI:STEP", help="start-gap grid [m]")
    ap.add_argument("--reps", type=positive_int("--reps"), default=BOOTSTRAP_REPS, help="bootstrap replicates")
    ap.add_argument(
        "--num-envs", type=positive_int("--num-envs"), default=DEFAULT_NUM_ENVS, help="crawlers simulated at once"
    )
    ap.add_argument("--out", default="results/seeds", help="output folder")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (tqdm) on stderr")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    import crawler_gym

    from ..envs.crawler_step import START_GAP_LIMITS, STEP_HEIGHT_LIMITS
    from .plots import plot_learning_curves

    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        groups = _parse_groups(args.group)
        heights = parse_range(args.heights, "--heights", STEP_HEIGHT_LIMITS, example=DEFAULT_HEIGHTS).tolist()
        try:
            success_heights = [float(h) for h in args.success_heights.split(",") if h.strip()]
        except ValueError:
            raise ValueError(
                f"--success-heights must be a comma list of heights [m], got {args.success_heights!r}"
            ) from None
        lo, hi = STEP_HEIGHT_LIMITS
        if not success_heights or not all(lo < h <= hi for h in success_heights):
            raise ValueError(f"--success-heights must be within ({lo:g}, {hi:g}] m, got {args.success_heights}")
        gaps = parse_range(args.gaps, "--gaps", START_GAP_LIMITS, low_open=False, example=GAP_GRID_SPEC)
        loaded = {name: load_policies(runs) for name, runs in groups.items()}
    except (ValueError, OSError) as exc:
        ap.error(str(exc))

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    per_run: dict[str, dict[str, dict[str, Any]]] = {}
    curves: dict[str, list[dict[str, np.ndarray]]] = {}
    seed_rows, agg_rows = [], []
    n_eps = len(set(heights) | set(success_heights)) * len(gaps)
    for name, pols in loaded.items():
        per_run[name] = {}
        curves[name] = []
        for run, pol in zip(groups[name], pols, strict=True):
            with progress_bar(n_eps, f"{name}: {Path(run).name}", not args.no_progress) as bar:
                m = evaluate_run(pol.policy, heights, gaps, success_heights, num_envs=args.num_envs, bar=bar)
            per_run[name][run] = m
            for key, value in m.items():
                if key == "height_50_m" or key.startswith("success_") and key != "success_by_height":
                    seed_rows.append({"group": name, "run": run, "metric": key, "value": value})
            folder = Path(run) if Path(run).is_dir() else Path(run).parent
            curves[name].append(learning_curve(folder))
            h50 = m["height_50"]
            h50_txt = f"{h50['height_50_m'] * 1e3:.1f} mm" if m["height_50_m"] is not None else "not bracketed"
            print(
                f"  {name} {run}: 50 % height {h50_txt}, "
                + ", ".join(
                    f"{k} {100 * v:.0f} %"
                    for k, v in m.items()
                    if k.startswith("success_") and k != "success_by_height"
                )
            )
        metrics = [
            k
            for k in per_run[name][groups[name][0]]
            if k == "height_50_m" or (k.startswith("success_") and k != "success_by_height")
        ]
        for key in metrics:
            a = aggregate([per_run[name][r][key] for r in groups[name]], reps=args.reps)
            agg_rows.append({"group": name, "metric": key, **a})
            if a["iqm"] is not None:
                scale, unit = (1e3, " mm") if key == "height_50_m" else (100, " %")
                print(
                    f"{name} {key}: IQM {a['iqm'] * scale:.1f}{unit} (95 % CI {a['ci_low'] * scale:.1f}-"
                    f"{a['ci_high'] * scale:.1f}{unit}) over {a['runs_used']} of {a['runs']} runs"
                )
    write_csv(out / "seeds.csv", seed_rows, SEED_COLUMNS)
    write_csv(out / "aggregate.csv", agg_rows, AGGREGATE_COLUMNS)
    if any(len(c["env_steps"]) for cs in curves.values() for c in cs):
        plot_learning_curves(curves, out / "learning_curves.png")
    summary = {
        "crawler_gym_version": crawler_gym.__version__,
        "settings": {
            "heights_m": heights,
            "success_heights_m": success_heights,
            "gaps_m": gaps.tolist(),
            "bootstrap_reps": args.reps,
            "statistic": "IQM over runs, 95 % stratified bootstrap percentile interval (rliable)",
        },
        "runs": per_run,
        "aggregate": agg_rows,
        "wall_time_s": time.perf_counter() - t0,
    }
    (out / "seeds.json").write_text(json.dumps(summary, indent=2, default=float))
    print(f"written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary
