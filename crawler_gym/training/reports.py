"""Reports on trained recipes: multi-seed tables with IQM intervals, learning curves, the robustness suite over
several policies, and which randomization draws a policy fails on.

- :func:`aggregate`: the grid results (``selection.grid_report``) of several runs as one table per run (steps and
  wall time counted down each run's warm-start chain), the IQM of each column with its 95 % stratified bootstrap
  interval, and the runs' training learning curves (PNG).
- :func:`checkpoint_curve` and :func:`plot_curves`: every checkpoint of a run on the gap grid (the learning curve
  in the test measure), and those curves plotted against env steps and wall time.
- :func:`robustness_report` and :func:`attribution`: evaluation only (they measure given policies, nothing is
  trained); they live here beside the recipes whose policies they report on.

The command lines are ``python -m training.recipes aggregate | curve | plot-curves | robust | attribution``
(``crawler_gym.training.recipes_cli``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import yaml

from ..protocol import (
    DEFAULT_NUM_ENVS,
    GAP_GRID,
    PAPER_GROUND_FRICTION,
    PAPER_STEP_FRICTION,
    START_GAP_RANGE,
)
from .recipes import CURVE_FILE, RECIPE_SUMMARY_FILE, chain_totals
from .run_folder import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    EVAL_DIR,
    EVALUATIONS_FILE,
    PROGRESS_FILE,
    checkpoint_wall_time,
    find_checkpoints,
)
from .selection import checkpoint_policy, grid_eval, load_run_policy

#: The step heights [mm] of the aggregate table's columns and of the curves' line styles.
REPORT_HEIGHTS_MM = ("175.0", "180.0", "185.0", "190.0")
#: The recipes' goals, drawn on the curves: 80 % success, within a 15 min budget.
GOAL_SUCCESS_PCT = 80
GOAL_MINUTES = 15
#: Constant belt speeds [m/s] searched for each world's reference height in :func:`robustness_report`.
REFERENCE_SPEEDS = np.round(np.arange(0.1, 0.6 + 1e-9, 0.05), 4)
#: Worlds whose physics and commands are the nominal ones for a constant-speed crawler: it ignores the observation
#: (sensor noise) and a 60 ms delay only postpones its start, so their reference is the nominal world's.
SAME_REFERENCE_AS_NONE = ("obs_noise_0.01", "obs_noise_0.03", "latency_60ms", "rand_sensor_noise", "rand_latency")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ---------------------------------------------------------------------------------------------------- aggregate
def training_curve(run: Path) -> list[dict[str, Any]]:
    """(steps, wall s, success) of every evaluation of a run: curve.json (wall time per evaluation) or
    eval/evaluations.npz with checkpoints/progress.json (wall time per checkpoint)."""
    if (run / CURVE_FILE).is_file():
        recs = json.loads((run / CURVE_FILE).read_text())
        return [
            {"steps": r["num_timesteps"], "wall_s": r["wall_time_s"], "success": r["eval_success_rate"]} for r in recs
        ]
    d = np.load(run / EVAL_DIR / EVALUATIONS_FILE)
    prog = json.loads((run / CHECKPOINT_DIR / PROGRESS_FILE).read_text())
    return [
        {"steps": int(t), "wall_s": checkpoint_wall_time(prog, int(t)), "success": float(np.mean(s))}
        for t, s in zip(d["timesteps"], d["successes"], strict=True)
    ]


def _per_run_row(g: dict[str, Any]) -> dict[str, Any]:
    h50 = g["height_50"]
    # A run started from another policy (--init) counts that policy's steps and wall time too, down its chain.
    init_steps, init_wall = chain_totals(g.get("init_from"))
    g = {**g, "num_timesteps": g["num_timesteps"] + init_steps, "wall_time_s": g["wall_time_s"] + init_wall}
    stack = f" + frame_stack {g['frame_stack']}" if g.get("frame_stack") else ""
    row = {
        "label": g["label"],
        "algo": (g["algo"] or "PPO") + stack,
        "seed": g["seed"],
        "init_from": g.get("init_from"),
        "num_timesteps": g["num_timesteps"],
        "wall_time_s": g["wall_time_s"],
        "process_cpu_s": g.get("process_cpu_s"),
        "height_50_m": h50["height_50_m"] if h50["bracketed"] else None,
        "height_50_ci": [h50["ci_low_m"], h50["ci_high_m"]],
        "height_50_text": g["height_50_text"],
    }
    for r in g["rows"]:
        key = f"{r['step_height_m'] * 1e3:.1f}"
        row[f"success_{key}"] = [r["success_rate"], r["ci_low"], r["ci_high"], r["successes"], r["episodes"]]
    return row


def _iqm_columns(per_run: list[dict[str, Any]]) -> dict[str, Any]:
    from crawler_gym.evaluation.statistics import iqm_interval

    agg = {}
    for key in ("height_50_m", *(f"success_{h}" for h in REPORT_HEIGHTS_MM)):
        vals = [r[key] if key == "height_50_m" else r[key][0] for r in per_run if r.get(key) is not None]
        if len(vals) == len(per_run):
            m, lo, hi = iqm_interval(np.array(vals, dtype=float)[:, None])
            agg[key] = {
                "iqm": m,
                "ci_low": lo,
                "ci_high": hi,
                "runs": len(vals),
                "method": "IQM, 95 % percentile interval of a 50,000-replicate stratified bootstrap "
                "(rliable's defaults)",
            }
        else:
            agg[key] = {"iqm": None, "note": f"{len(per_run) - len(vals)} runs' 50 % height is not bracketed"}
    return agg


def _aggregate_table(per_run: list[dict[str, Any]], agg: dict[str, Any]) -> list[str]:
    hs = REPORT_HEIGHTS_MM
    lines = [
        "| run | algorithm | seed | env steps (incl. init) | wall min (incl. init) | CPU min (last stage) | "
        "50 % height (95 % CI) | " + " | ".join(f"{h} mm" for h in hs) + " |",
        "|---" * (7 + len(hs)) + "|",
    ]

    def cell(v: Any) -> str:
        return f"{100 * v[0]:.0f} % [{100 * v[1]:.0f}, {100 * v[2]:.0f}]" if v else "n/a"

    for r in per_run:
        cpu = f"{r['process_cpu_s'] / 60:.1f}" if r.get("process_cpu_s") else "n/a"
        lines.append(
            f"| {r['label']} | {r['algo']} | {r['seed']} | {r['num_timesteps'] / 1e6:.2f}M | "
            f"{r['wall_time_s'] / 60:.1f} | {cpu} | {r['height_50_text']} | "
            + " | ".join(cell(r.get(f"success_{h}")) for h in hs)
            + " |"
        )
    if agg:

        def fmt(k: str, s: float = 100, u: str = " %") -> str:
            a = agg.get(k)
            if not a or a["iqm"] is None:
                return "n/a"
            return f"{s * a['iqm']:.1f}{u} [{s * a['ci_low']:.1f}, {s * a['ci_high']:.1f}]"

        lines.append(
            f"| **IQM [95 % CI]** | | {len(per_run)} seeds | | | | {fmt('height_50_m', 1e3, ' mm')} | "
            + " | ".join(fmt(f"success_{h}") for h in hs)
            + " |"
        )
    return lines


def aggregate(grid_files: Sequence[str | Path], out: str | Path, title: str = "", with_iqm: bool = True) -> str:
    """Per-run table and (``with_iqm``; off for a comparison of recipes) the IQM row of the grid results in
    ``grid_files``: ``out.json``, ``out.md`` and the training learning curves ``out.png``. Returns the Markdown."""
    plt = _pyplot()
    grids = [json.loads(Path(p).read_text()) for p in grid_files]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    per_run = [_per_run_row(g) for g in grids]
    agg = _iqm_columns(per_run) if with_iqm else {}
    out.with_suffix(".json").write_text(json.dumps({"per_run": per_run, "aggregate": agg}, indent=1))
    text = "\n".join(_aggregate_table(per_run, agg))
    out.with_suffix(".md").write_text(text + "\n")
    # Learning curves: eval success (175-195 mm, paper friction, random gaps) vs env steps and vs wall time.
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for g in grids:
        try:
            c = training_curve(Path(g["run"]))
        except OSError:
            continue
        st = [x["steps"] / 1e6 for x in c]
        wt = [x["wall_s"] / 60 for x in c if x["wall_s"] is not None]
        su = [100 * x["success"] for x in c]
        axes[0].plot(st, su, marker="o", ms=3, label=g["label"])
        axes[1].plot(wt, su[: len(wt)], marker="o", ms=3, label=g["label"])
    axes[0].set_xlabel("env steps [M]")
    axes[1].set_xlabel("wall time [min] (2 shared cores, nice 19)")
    for ax in axes:
        ax.set_ylabel("eval success, 175-195 mm [%]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out.with_suffix(".png"), dpi=110)
    return text


# ------------------------------------------------------------------------------------------------------- curves
def checkpoint_curve(run: Path, out: str | Path, heights: np.ndarray, label: str | None = None) -> dict[str, Any]:
    """Every checkpoint of a run on the gap grid at ``heights``: the learning curve in the test measure, written to
    ``out`` (JSON). A run started from another (``--init``) is shifted by that policy's steps and wall time."""
    cfg = yaml.safe_load((run / CONFIG_FILE).read_text())
    prog = json.loads((run / CHECKPOINT_DIR / PROGRESS_FILE).read_text())
    summ_path = run / RECIPE_SUMMARY_FILE
    init = json.loads(summ_path.read_text()).get("init_from") if summ_path.is_file() else None
    off_steps, off_wall = chain_totals(init)
    heights = np.asarray(heights, dtype=float)
    points = []
    for steps, zip_path, vn_path in find_checkpoints(run):
        wall = checkpoint_wall_time(prog, steps)
        if wall is None:
            raise ValueError(f"{run}: {PROGRESS_FILE} records no wall time for the checkpoint at {steps} steps")
        g = grid_eval(checkpoint_policy(cfg, zip_path, vn_path), heights)
        points.append(
            {
                "steps": off_steps + steps,
                "wall_s": off_wall + wall,
                "success": {f"{r['step_height_m'] * 1e3:.1f}": r["success_rate"] for r in g["rows"]},
            }
        )
        print(points[-1], flush=True)
    doc = {
        "run": str(run),
        "label": label or run.name,
        "init_from": init,
        "offset_steps": off_steps,
        "offset_wall_s": off_wall,
        "heights_m": heights.tolist(),
        "gaps_m": GAP_GRID.tolist(),
        "points": points,
    }
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps(doc, indent=1))
    return doc


def plot_curves(curve_files: Sequence[str | Path], out: str | Path, title: str = "") -> None:
    """The curves of :func:`checkpoint_curve` (one colour per run, one line style per height) against env steps
    and wall time, with the goal lines, as a PNG."""
    plt = _pyplot()
    curves = [json.loads(Path(p).read_text()) for p in curve_files]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    styles = dict(zip(REPORT_HEIGHTS_MM, ("-", "--", ":", "-."), strict=True))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, c in enumerate(curves):
        col = colors[i % len(colors)]
        pts = sorted(c["points"], key=lambda p: p["steps"])
        for h in c["points"][0]["success"] if pts else ():
            if h not in styles:
                continue
            y = [100 * p["success"][h] for p in pts]
            kw = {"color": col, "ls": styles[h], "marker": "o", "ms": 3}
            axes[0].plot([p["steps"] / 1e6 for p in pts], y, label=f"{c['label']} {h} mm", **kw)
            axes[1].plot([p["wall_s"] / 60 for p in pts], y, **kw)
    axes[0].set_xlabel("env steps [M]")
    axes[1].set_xlabel("wall time [min] (2 cores shared with other jobs, nice 19)")
    axes[1].axvline(GOAL_MINUTES, color="grey", lw=0.8)
    axes[1].axhline(GOAL_SUCCESS_PCT, color="grey", lw=0.8)
    axes[0].axhline(GOAL_SUCCESS_PCT, color="grey", lw=0.8)
    for ax in axes:
        ax.set_ylabel("success on the 26 start gaps [%]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


# -------------------------------------------------------------------------------------------------- attribution
class DrawBin(TypedDict):
    """Success of the episodes whose draw of ``parameter`` is in [low, high] (a row of ``attribution``'s bins)."""

    parameter: str
    low: float
    high: float
    episodes: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float


def _draw_bins(v: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
    """(low, high, mask) bins of one drawn parameter: one per value of an integer draw with few values (the
    latency), else its quartiles."""
    if np.all(v == np.round(v)) and len(np.unique(v)) <= 8:
        return [(float(u), float(u), v == u) for u in np.unique(v)]
    q = np.quantile(v, [0.0, 0.25, 0.5, 0.75, 1.0])
    idx = np.clip(np.searchsorted(q[1:-1], v, side="right"), 0, 3)
    return [(float(q[i]), float(q[i + 1]), idx == i) for i in range(4)]


def attribution(
    run: str, out: str | Path, height: float, episodes: int, env_id: str, seed: int, model: str = "model.zip"
) -> str:
    """Which randomization draws a policy fails on: ``episodes`` episodes on ``env_id`` (a randomized env) at one
    step height, random start gaps in the grid's range, the paper's friction; success per quartile of every drawn
    parameter (and per value of the latency), as ``out.json`` and a Markdown table ``out.md`` (returned).
    ValueError if ``env_id`` draws no randomization."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes
    from crawler_gym.evaluation.statistics import wilson_interval

    policy, _ = load_run_policy(Path(run), model)
    batch = DEFAULT_NUM_ENVS
    # Start gaps: one generator per batch (seed + batch index), reset seeds as run_episodes numbers them.
    gaps = np.concatenate(
        [np.random.default_rng(seed + b).uniform(*START_GAP_RANGE, batch) for b in range(-(-episodes // batch))]
    )[:episodes]
    scen = [Scenario(height, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g)) for g in gaps]
    res = run_episodes(policy, scen, num_envs=batch, env_id=env_id, seed=seed, draws=True)
    if not res["draws"]:
        raise ValueError(f"--env-id {env_id} draws no randomization (no rand_* infos)")
    rows = [
        {**{k: float(v[j]) for k, v in res["draws"].items()}, "start_gap": float(gaps[j]), "outcome": res["outcome"][j]}
        for j in range(len(scen))
    ]
    succ = np.array([r["outcome"] == "success" for r in rows])
    table: list[DrawBin] = []
    for name in (k for k in rows[0] if k != "outcome"):
        v = np.array([r[name] for r in rows])
        if np.ptp(v) == 0:
            continue
        for lo, hi, m in _draw_bins(v):
            k = int(succ[m].sum())
            ci = wilson_interval(k, int(m.sum()))
            table.append(
                {
                    "parameter": name,
                    "low": lo,
                    "high": hi,
                    "episodes": int(m.sum()),
                    "successes": k,
                    "success_rate": k / int(m.sum()),
                    "ci_low": ci[0],
                    "ci_high": ci[1],
                }
            )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rate = float(succ.mean())
    outcomes = {o: sum(r["outcome"] == o for r in rows) for o in sorted({r["outcome"] for r in rows})}
    total = {"episodes": len(rows), "successes": int(succ.sum()), "success_rate": rate, "outcomes": outcomes}
    doc = {
        "run": run,
        "env_id": env_id,
        "step_height_m": height,
        "seed": seed,
        "total": total,
        "bins": table,
        "episodes": rows,
    }
    out.with_suffix(".json").write_text(json.dumps(doc, indent=1))
    lines = [
        f"{run} on {env_id} at {height * 1e3:.1f} mm: {100 * rate:.1f} % of {len(rows)} episodes {outcomes}",
        "",
        "| parameter | bin | episodes | success [95 % CI] |",
        "|---|---|---|---|",
    ]
    for t in table:
        b = f"{t['low']:.4g}" if t["low"] == t["high"] else f"{t['low']:.4g} - {t['high']:.4g}"
        lines.append(
            f"| {t['parameter']} | {b} | {t['episodes']} | {100 * t['success_rate']:.0f} % "
            f"[{100 * t['ci_low']:.0f}, {100 * t['ci_high']:.0f}] |"
        )
    text = "\n".join(lines)
    out.with_suffix(".md").write_text(text + "\n")
    return text


# --------------------------------------------------------------------------------------------------- robustness
def _world_json(w: Any) -> str:
    """A world's definition as canonical JSON (to tell whether an earlier run's reference is for the same world)."""
    return json.dumps(w.to_dict(), sort_keys=True, default=str)


def _references(worlds: Sequence[Any], seeds: Sequence[int], reference_from: str | None) -> dict[str, dict]:
    """Each world's constant-speed reference: read from ``reference_from`` (an earlier ``robustness.json``) for a
    world defined exactly as now, else searched over :data:`REFERENCE_SPEEDS` on the gap grid (one seed unless the
    world draws its physics or latency); the worlds of :data:`SAME_REFERENCE_AS_NONE` take the nominal one's."""
    from crawler_gym.evaluation.robustness import _has_random_draws, constant_speed_reference

    refs: dict[str, dict] = {}
    if reference_from:
        # Reuse an earlier run's reference only for a world defined exactly as now (a name can change meaning).
        earlier = json.loads(Path(reference_from).read_text())
        defined = {d.get("name"): json.dumps(d, sort_keys=True, default=str) for d in earlier.get("worlds", [])}
        for w in worlds:
            if w.name in earlier["reference_by_world"] and defined.get(w.name) == _world_json(w):
                refs[w.name] = earlier["reference_by_world"][w.name]
            elif w.name in earlier["reference_by_world"]:
                print(f"reference {w.name}: defined differently in {reference_from}, measured again", flush=True)
    for w in worlds:
        if w.name in refs or w.name in SAME_REFERENCE_AS_NONE:
            continue
        t1 = time.perf_counter()
        # A constant speed meets other physics with each seed only in a world that draws its physics or latency.
        ref_seeds = list(seeds) if _has_random_draws(w) else list(seeds[:1])
        per = constant_speed_reference(w, REFERENCE_SPEEDS, GAP_GRID, ref_seeds)
        climbed = {v: h for v, h in per.items() if h is not None}
        best = max(climbed, key=lambda v: (climbed[v], -v)) if climbed else None
        refs[w.name] = {
            "per_speed": {str(v): h for v, h in per.items()},
            "best_speed_m_s": best,
            "height_m": climbed[best] if best is not None else None,
            "seeds": ref_seeds,
        }
        print(
            f"reference {w.name}: {refs[w.name]['height_m']} m at {best} m/s ({time.perf_counter() - t1:.0f} s)",
            flush=True,
        )
    for name in SAME_REFERENCE_AS_NONE:
        if name not in refs and "none" in refs:
            refs[name] = {
                **refs["none"],
                "note": "the nominal world's (a constant speed ignores the observation; "
                "a delay only postpones its start)",
            }
    return refs


def robustness_report(
    policy_specs: Sequence[str],
    out: str | Path,
    heights: Sequence[float],
    seeds: Sequence[int],
    worlds: str = "all",
    reference_from: str | None = None,
) -> list[dict[str, Any]]:
    """The robustness suite (``crawler_gym.evaluation.robustness.run_suite``) for the policies ``LABEL=RUN_DIR`` of
    ``policy_specs`` on the gap grid, the constant-speed reference searched once per distinct physics (seed 0: those
    worlds are deterministic for a constant speed; the randomized world over every seed) or read from an earlier run
    (``reference_from``). Writes ``robustness.csv``, ``reference.csv``, ``robustness.png`` and ``robustness.json``
    into ``out``; returns the table's rows. ``worlds``: ``all`` or a comma list (an unknown name: ValueError)."""
    from crawler_gym.evaluation.plots import plot_robustness
    from crawler_gym.evaluation.robustness import (
        REFERENCE_COLUMNS,
        ROBUSTNESS_COLUMNS,
        default_suite,
        run_suite,
        select,
    )
    from crawler_gym.evaluation.runner import NamedPolicy
    from crawler_gym.evaluation.sweeps import write_csv

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # The suite's worlds (its all_together is CrawlerStepRandomized-v0's ranges).
    suite = select(default_suite(), worlds)
    heights, seeds = [float(h) for h in heights], [int(s) for s in seeds]
    policies = []
    for spec in policy_specs:
        label, _, path = spec.partition("=")
        pol, _ = load_run_policy(Path(path))
        policies.append(NamedPolicy(label, path, pol))
    t0 = time.perf_counter()
    refs = _references(suite, seeds, reference_from)
    rows, _ = run_suite(policies, suite, heights, GAP_GRID, seeds, None)
    for r in rows:
        ref = refs.get(r["perturbation"], {})
        r["reference_height_m"], r["reference_speed_m_s"] = ref.get("height_m"), ref.get("best_speed_m_s")
    write_csv(out / "robustness.csv", rows, ROBUSTNESS_COLUMNS)
    ref_rows = [
        {"perturbation": k, "speed_m_s": v, "height_m": h, "episodes_per_height": len(GAP_GRID) * len(ref["seeds"])}
        for k, ref in refs.items()
        for v, h in ref["per_speed"].items()
    ]
    write_csv(out / "reference.csv", ref_rows, REFERENCE_COLUMNS)
    plot_robustness(
        rows,
        out / "robustness.png",
        f"success under perturbations ({len(GAP_GRID)} gaps x {len(seeds)} seeds a cell; Wilson 95 % CI)",
    )
    doc = {
        "worlds": [json.loads(_world_json(w)) for w in suite],
        "policies": {p.label: p.source for p in policies},
        "heights_m": heights,
        "gaps_m": GAP_GRID.tolist(),
        "seeds": seeds,
        "table": [{k: r[k] for k in ROBUSTNESS_COLUMNS} for r in rows],
        "reference_by_world": refs,
        "wall_time_s": time.perf_counter() - t0,
    }
    (out / "robustness.json").write_text(json.dumps(doc, indent=1, default=str))
    return rows
