"""Issue 7 items 3, 4 and 6: training recipes at a wall-clock budget, their evaluation on the fixed start-gap grid,
multi-seed aggregates and learning curves.

    # train until a wall-clock budget (the run then ends evaluated and saved, as every training.train run), optionally
    # starting from a trained policy's weights and VecNormalize statistics (fine-tuning):
    python benchmarks/recipes.py train --config configs/ppo_tall.yaml --out /work/runs/ppo_tall_s0 --minutes 13 \\
        [--seed S] [--init crawler_gym/models/ppo_crawler_step] [--set KEY=VALUE ...]
    # success on the 26 start gaps 0.10-0.35 m (1 cm apart) x step heights, at the paper's friction:
    python benchmarks/recipes.py grid --run /work/runs/ppo_tall_s0 [--model model.zip] --out docs/results/x.json \\
        [--heights 0.175:0.195:0.0025] [--env-id CrawlerStep-v0] [--env-kwargs JSON]
    # model selection: the best checkpoint of one seed's runs on a validation set (random gaps, not the grid's):
    python benchmarks/recipes.py select --run /work/runs/a_s0 [--run /work/runs/a_more_s0] --out /work/runs/a_sel_s0
        [--heights 0.185,0.19,0.195] [--gaps 32] [--seed 20261213]
    # per-seed tables, IQM with 95 % stratified bootstrap intervals, learning curves (PNG):
    python benchmarks/recipes.py aggregate --grid docs/results/a.json ... --out docs/results/seeds

Why a script beside ``training.train`` / ``training.evaluate``: ``training.train`` stops at ``total_timesteps``, not
at a wall-clock budget, and cannot start from another run's weights; the evaluation CLI draws its start gaps at
random, while the issue's goal is stated on the fixed 26-gap grid. Everything else is the library's: ``train()``
(with an SB3 callback), ``evaluation.runner.run_episodes``, ``evaluation.statistics`` (Wilson, logistic 50 %
height, IQM / stratified bootstrap).
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from crawler_gym.physics.parameters import CONCRETE, TILE

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The issue's evaluation grid: 26 start gaps 0.10-0.35 m, 1 cm apart; the paper's concrete step on tile.
GRID_GAPS = np.round(np.arange(0.10, 0.35 + 1e-9, 0.01), 4)
PAPER_STEP_FRICTION = (CONCRETE.mu_s, CONCRETE.mu_d)  # Table 2
PAPER_GROUND_FRICTION = (TILE.mu_s, TILE.mu_d)  # Table 2
CURVE_FILE = "curve.json"


# ------------------------------------------------------------------------------------------------------- train
def _budget_callback(minutes: float, t0: float):
    from stable_baselines3.common.callbacks import BaseCallback

    class WallClockBudget(BaseCallback):
        """Stops learn() once ``minutes`` of wall time have passed since the run was started (setup included)."""

        def _on_step(self) -> bool:
            return time.perf_counter() - t0 < 60.0 * minutes

    return WallClockBudget()


def load_weights(model, zip_path: Path) -> str:
    """Load the weights of the SB3 model saved at ``zip_path`` into ``model`` (same algorithm); returns what was
    loaded. Same observation size: weights and optimizer state, exactly. A ``model`` on a k-frame stack of the
    saved model's observation: the first layer of each network gets the saved weights on the newest frame
    (``VecFrameStack`` puts it last) and zeros on the k - 1 older ones, the rest is copied, the optimizer starts
    fresh; the new policy then acts (and values) exactly as the saved one. Anything else: ValueError."""
    n_new = int(np.prod(model.observation_space.shape))
    src_model = type(model).load(str(zip_path), device=model.device)
    n_old = int(np.prod(src_model.observation_space.shape))
    if n_new == n_old:
        model.set_parameters(str(zip_path), exact_match=True, device=model.device)
        return "weights, optimizer"
    if n_new % n_old:
        raise ValueError(f"--init {zip_path}: its observation has {n_old} values, the new policy's {n_new} "
                         "(neither equal nor a frame stack of it)")  # fmt: skip
    state = model.policy.state_dict()
    for key, value in src_model.policy.state_dict().items():
        if state[key].shape == value.shape:
            state[key] = value.clone()
        elif value.ndim == 2 and tuple(state[key].shape) == (value.shape[0], n_new) and value.shape[1] == n_old:
            w = state[key].new_zeros(state[key].shape)
            w[:, -n_old:] = value  # the newest frame
            state[key] = w
        else:
            raise ValueError(f"--init {zip_path}: parameter {key} has shape {tuple(value.shape)}, the new "
                             f"policy's {tuple(state[key].shape)}")  # fmt: skip
    model.policy.load_state_dict(state)
    return f"weights onto the newest of {n_new // n_old} frames, a fresh optimizer"


def _init_callback(init: Path):
    """Loads a trained policy's weights (``load_weights``) and VecNormalize statistics at the start of learn().
    ``VecNormalize`` normalizes each frame before any ``VecFrameStack``, so its statistics carry over as they are."""
    from stable_baselines3.common.callbacks import BaseCallback

    class InitFrom(BaseCallback):
        def _on_training_start(self) -> None:
            zip_path = init / "model.zip" if init.is_dir() else init
            what = load_weights(self.model, zip_path)
            with open(zip_path.parent / "vecnormalize.pkl", "rb") as fh:
                src = pickle.load(fh)
            vn = self.model.get_vec_normalize_env()
            vn.obs_rms = src.obs_rms
            vn.ret_rms = src.ret_rms
            print(f"initialised from {zip_path} ({what}, VecNormalize statistics)", flush=True)

        def _on_step(self) -> bool:
            return True

    return InitFrom()


def chain_totals(init: str | Path | None) -> tuple[int, float]:
    """Env steps and wall seconds of the policy a run started from (``--init``) and of everything that policy was
    itself started from: each link's ``training_summary.json`` counts its own session, its ``recipe_summary.json``
    names the link before it."""
    steps, wall, seen = 0, 0.0, set()
    while init:
        link = Path(init)
        if link in seen or not (link / "training_summary.json").is_file():
            break
        seen.add(link)
        src = json.loads((link / "training_summary.json").read_text())
        steps, wall = steps + int(src["num_timesteps"]), wall + float(src["wall_time_s"])
        rec = link / "recipe_summary.json"
        init = json.loads(rec.read_text()).get("init_from") if rec.is_file() else None
    return steps, wall


def cmd_train(args) -> None:
    from crawler_gym.training.config import load_config
    from crawler_gym.training.train import train

    t0 = time.perf_counter()
    overrides = {}
    for item in args.set:
        k, _, v = item.partition("=")
        overrides[k] = yaml.safe_load(v)
    if args.seed is not None:
        overrides["seed"] = args.seed
    cfg = load_config(args.config, overrides)
    out = Path(args.out)
    records: list[dict] = []

    def report(rec: dict) -> None:  # every evaluation: steps, wall time, success (the learning curve)
        rec["cpu_s"] = time.process_time()  # this process's CPU time: the budget a shared machine really gave
        records.append(rec)
        (out / CURVE_FILE).write_text(json.dumps(records, indent=1))
        print(f"eval {rec['num_timesteps']} steps {rec['wall_time_s'] / 60:.1f} min: success "
              f"{rec['eval_success_rate']}", flush=True)  # fmt: skip

    cbs = [report, _budget_callback(args.minutes, t0)]
    if args.init:
        cbs.append(_init_callback(Path(args.init)))
    summary = train(cfg, out, callbacks=cbs)
    summary["budget_minutes"] = args.minutes
    summary["process_cpu_s"] = time.process_time()
    summary["init_from"] = str(args.init) if args.init else None
    summary["config_file"] = str(args.config)
    (out / "recipe_summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({k: summary[k] for k in ("num_timesteps", "wall_time_s", "fps", "last_eval")}))


# -------------------------------------------------------------------------------------------------------- grid
def load_run_policy(run: Path, model_name: str = "model.zip"):
    """The policy of a run folder (or shipped model folder) and its config: ``crawler_gym.policies.load_policy``
    reads the config's ``algo`` and ``frame_stack``."""
    from crawler_gym.policies import load_policy

    cfg = yaml.safe_load((run / "config.yaml").read_text())
    return load_policy(run / model_name), cfg


def _heights(text: str) -> np.ndarray:
    lo, hi, step = (float(x) for x in text.split(":"))
    return np.round(np.arange(lo, hi + step / 2, step), 6)


def grid_eval(policy, heights: np.ndarray, env_id: str = "CrawlerStep-v0", env_kwargs: dict | None = None,
              seed: int = 0, extra: dict | None = None, repeats: int = 1) -> dict:  # fmt: skip
    """Success on GRID_GAPS x heights at the paper's friction: per height (Wilson 95 %) and the logistic 50 %
    height (profile-likelihood 95 %) over every episode. ``repeats`` > 1 runs the grid that many times (each
    episode its own reset seed: other sensor-noise / randomization draws), for randomized envs."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes
    from crawler_gym.evaluation.statistics import fit_height_50, wilson_interval

    scen = [Scenario(float(h), PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g), dict(extra or {}))
            for h in heights for _ in range(repeats) for g in GRID_GAPS]  # fmt: skip
    t0 = time.perf_counter()
    res = run_episodes(policy, scen, num_envs=len(scen), env_id=env_id, env_kwargs=env_kwargs, seed=seed)
    succ = res["success"].reshape(len(heights), repeats * len(GRID_GAPS))
    rows = []
    for h, s in zip(heights, succ, strict=True):
        lo, hi = wilson_interval(int(s.sum()), s.size)
        outc = res["outcome"].reshape(len(heights), repeats * len(GRID_GAPS))[list(heights).index(h)]
        rows.append({"step_height_m": float(h), "episodes": int(s.size), "successes": int(s.sum()),
                     "success_rate": float(s.mean()), "ci_low": lo, "ci_high": hi,
                     "outcomes": {o: int((outc == o).sum()) for o in sorted(set(outc))}})  # fmt: skip
    fit = fit_height_50(np.repeat(heights, repeats * len(GRID_GAPS)), res["success"])
    return {"rows": rows, "height_50": fit.to_dict(), "height_50_text": fit.describe(),
            "gaps_m": GRID_GAPS.tolist(), "repeats": repeats, "eval_seed": seed, "step_friction": PAPER_STEP_FRICTION,
            "ground_friction": PAPER_GROUND_FRICTION, "env_id": env_id, "env_kwargs": env_kwargs or {},
            "eval_wall_s": time.perf_counter() - t0}  # fmt: skip


def cmd_grid(args) -> None:
    run = Path(args.run)
    policy, cfg = load_run_policy(run, args.model)
    heights = _heights(args.heights)
    kw = json.loads(args.env_kwargs) if args.env_kwargs else None
    out = grid_eval(policy, heights, env_id=args.env_id, env_kwargs=kw, repeats=args.repeats)
    summ = {}
    for name in ("recipe_summary.json", "training_summary.json"):
        if (run / name).is_file():
            summ = json.loads((run / name).read_text())
            break
    out.update({"run": str(run), "model": args.model, "label": args.label or run.name, "algo": cfg.get("algo"),
                "frame_stack": cfg.get("frame_stack"), "seed": cfg.get("seed"),
                "num_timesteps": summ.get("num_timesteps"), "wall_time_s": summ.get("wall_time_s"),
                "init_from": summ.get("init_from"), "process_cpu_s": summ.get("process_cpu_s")})  # fmt: skip
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"{out['label']}: {out['num_timesteps']} steps, 50 % height {out['height_50_text']}")
    for r in out["rows"]:
        print(f"  {r['step_height_m'] * 1e3:6.1f} mm  {100 * r['success_rate']:5.1f} %  "
              f"[{100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f}]  {r['outcomes']}")  # fmt: skip


# ------------------------------------------------------------------------------------------------------ select
def _checkpoint_policy(cfg: dict, zip_path: Path, vn_path: Path):
    from crawler_gym.policies import SB3Policy
    from crawler_gym.training.config import algo_class

    model = algo_class(cfg.get("algo") or "PPO").load(str(zip_path), device="cpu")
    with open(vn_path, "rb") as fh:
        vn = pickle.load(fh)
    vn.training = False
    return SB3Policy(model, vn, frame_stack=cfg.get("frame_stack"))


def validation_gaps(n: int, seed: int) -> np.ndarray:
    """``n`` start gaps drawn uniformly from the grid's range [0.10, 0.35] m: the same distribution as the test grid,
    other gaps (a float draw misses the grid's 1 cm points), so choosing a checkpoint on them does not choose it on
    the test grid."""
    return np.random.default_rng(seed).uniform(GRID_GAPS[0], GRID_GAPS[-1], n)


def cmd_select(args) -> None:
    """Model selection on a validation set: every checkpoint of the given runs (one seed's chain of stages) on
    ``--heights`` x ``--gaps`` random start gaps at the paper's friction on each ``--env-id`` (a randomized env draws
    its worlds from ``--seed`` too, not from the grid's evaluation seed 0; several ids: the episodes of all count,
    e.g. a robust policy must also climb the world without noise); the best (most successes; the later one on
    a tie) is copied into ``--out`` as a run folder (model, statistics, config, a recipe summary whose steps and
    wall time are those of that checkpoint) for ``grid`` to measure on the test grid."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes
    from crawler_gym.training.train import find_checkpoints

    heights = [float(h) for h in args.heights.split(",")]
    gaps = validation_gaps(args.gaps, args.seed)
    scen = [Scenario(h, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g)) for h in heights for g in gaps]
    env_ids = args.env_id or ["CrawlerStep-v0"]
    scores, best = [], None
    for run in (Path(r) for r in args.run):
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        # A run still training has no recipe summary yet (its selection then names no --init chain).
        rs = run / "recipe_summary.json"
        summ = json.loads(rs.read_text()) if rs.is_file() else {}
        prog = json.loads((run / "checkpoints" / "progress.json").read_text())
        for steps, zip_path, vn_path in find_checkpoints(run):
            pol = _checkpoint_policy(cfg, zip_path, vn_path)
            per_env = {e: int(run_episodes(pol, scen, num_envs=len(scen), env_id=e, seed=args.seed)["success"].sum())
                       for e in env_ids}  # fmt: skip
            k = sum(per_env.values())
            rec = prog.get(str(steps))
            wall = rec["wall_time_s"] if isinstance(rec, dict) else rec
            row = {"run": str(run), "steps": steps, "wall_time_s": wall, "successes": k,
                   "episodes": len(scen) * len(env_ids), "successes_by_env": per_env}  # fmt: skip
            scores.append(row)
            print(f"  {run.name} {steps:>9d} steps: {k}/{row['episodes']} {per_env}", flush=True)
            if best is None or k >= best[0]["successes"]:
                best = (row, zip_path, vn_path, cfg, summ)
    assert best is not None, "no checkpoints in the given runs"
    row, zip_path, vn_path, cfg, summ = best
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "model.zip").write_bytes(zip_path.read_bytes())
    (out / "vecnormalize.pkl").write_bytes(vn_path.read_bytes())
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    sel = {"num_timesteps": row["steps"], "wall_time_s": row["wall_time_s"], "init_from": summ.get("init_from"),
           "config_file": summ.get("config_file"), "process_cpu_s": None, "selected_from": row,
           "validation": {"heights_m": heights, "gaps_m": gaps.tolist(), "seed": args.seed, "env_ids": env_ids,
                          "rule": "most successes, the later checkpoint on a tie"}, "scores": scores}  # fmt: skip
    (out / "recipe_summary.json").write_text(json.dumps(sel, indent=1))
    print(f"selected {row['run']} at {row['steps']} steps ({row['successes']}/{row['episodes']}) -> {out}")


# --------------------------------------------------------------------------------------------------- aggregate
def _rate_at(g: dict, h: float) -> float:
    for r in g["rows"]:
        if abs(r["step_height_m"] - h) < 1e-6:
            return r["success_rate"]
    raise KeyError(h)


def _curve(run: Path) -> list[dict]:
    """(steps, wall s, success) of every evaluation of a run: curve.json (wall time per evaluation) or
    eval/evaluations.npz with checkpoints/progress.json (wall time per checkpoint)."""
    if (run / CURVE_FILE).is_file():
        recs = json.loads((run / CURVE_FILE).read_text())
        return [{"steps": r["num_timesteps"], "wall_s": r["wall_time_s"], "success": r["eval_success_rate"]}
                for r in recs]  # fmt: skip
    d = np.load(run / "eval" / "evaluations.npz")
    prog = json.loads((run / "checkpoints" / "progress.json").read_text())
    out = []
    for t, s in zip(d["timesteps"], d["successes"], strict=True):
        rec = prog.get(str(int(t)))
        wall = rec["wall_time_s"] if isinstance(rec, dict) else rec
        out.append({"steps": int(t), "wall_s": wall, "success": float(np.mean(s))})
    return out


def cmd_aggregate(args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from crawler_gym.evaluation.statistics import iqm_interval

    grids = [json.loads(Path(p).read_text()) for p in args.grid]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    per_seed = []
    for g in grids:
        h50 = g["height_50"]
        # A run started from another policy (--init) counts that policy's steps and wall time too, down its chain.
        init_steps, init_wall = chain_totals(g.get("init_from"))
        g = {**g, "num_timesteps": g["num_timesteps"] + init_steps, "wall_time_s": g["wall_time_s"] + init_wall}
        stack = f" + frame_stack {g['frame_stack']}" if g.get("frame_stack") else ""
        row = {"label": g["label"], "algo": (g["algo"] or "PPO") + stack,
               "seed": g["seed"], "init_from": g.get("init_from"), "num_timesteps": g["num_timesteps"],
               "wall_time_s": g["wall_time_s"], "process_cpu_s": g.get("process_cpu_s"),
               "height_50_m": h50["height_50_m"] if h50["bracketed"] else None,
               "height_50_ci": [h50["ci_low_m"], h50["ci_high_m"]], "height_50_text": g["height_50_text"]}
        for r in g["rows"]:
            key = f"{r['step_height_m'] * 1e3:.1f}"
            row[f"success_{key}"] = [r["success_rate"], r["ci_low"], r["ci_high"], r["successes"], r["episodes"]]
        per_seed.append(row)
    agg = {}
    if not args.no_aggregate:
        for key in ("height_50_m", "success_175.0", "success_180.0", "success_185.0", "success_190.0"):
            vals = [r[key] if key == "height_50_m" else r[key][0] for r in per_seed if r.get(key) is not None]
            if len(vals) == len(per_seed):
                m, lo, hi = iqm_interval(np.array(vals, dtype=float)[:, None])
                agg[key] = {"iqm": m, "ci_low": lo, "ci_high": hi, "runs": len(vals), "method": "IQM, 95 % "
                            "percentile interval of a 50,000-replicate stratified bootstrap (rliable's defaults)"}
            else:
                agg[key] = {"iqm": None, "note": f"{len(per_seed) - len(vals)} runs' 50 % height is not bracketed"}
    result = {"per_run": per_seed, "aggregate": agg}
    out.with_suffix(".json").write_text(json.dumps(result, indent=1))
    hs = ("175.0", "180.0", "185.0", "190.0")
    lines = ["| run | algorithm | seed | env steps (incl. init) | wall min (incl. init) | CPU min (last stage) | "
             "50 % height (95 % CI) | "
             + " | ".join(f"{h} mm" for h in hs) + " |", "|---" * (7 + len(hs)) + "|"]

    def cell(v):
        return f"{100 * v[0]:.0f} % [{100 * v[1]:.0f}, {100 * v[2]:.0f}]" if v else "n/a"

    for r in per_seed:
        cpu = f"{r['process_cpu_s'] / 60:.1f}" if r.get("process_cpu_s") else "n/a"
        lines.append(f"| {r['label']} | {r['algo']} | {r['seed']} | {r['num_timesteps'] / 1e6:.2f}M | "
                     f"{r['wall_time_s'] / 60:.1f} | {cpu} | {r['height_50_text']} | "
                     + " | ".join(cell(r.get(f"success_{h}")) for h in hs) + " |")
    if agg:
        def fmt(k, s=100, u=" %"):
            a = agg.get(k)
            if not a or a["iqm"] is None:
                return "n/a"
            return f"{s * a['iqm']:.1f}{u} [{s * a['ci_low']:.1f}, {s * a['ci_high']:.1f}]"

        lines.append(f"| **IQM [95 % CI]** | | {len(per_seed)} seeds | | | | {fmt('height_50_m', 1e3, ' mm')} | "
                     + " | ".join(fmt(f"success_{h}") for h in hs) + " |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    # Learning curves: eval success (175-195 mm, paper friction, random gaps) vs env steps and vs wall time.
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for g in grids:
        try:
            c = _curve(Path(g["run"]))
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
    fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(out.with_suffix(".png"), dpi=110)


def cmd_curve(args) -> None:
    """Every checkpoint of a run on the gap grid at a few heights: the learning curve in the issue's own measure.
    A run started from another (``--init``) is shifted by that policy's steps and wall time."""
    from crawler_gym.training.train import find_checkpoints

    run = Path(args.run)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    prog = json.loads((run / "checkpoints" / "progress.json").read_text())
    summ_path = run / "recipe_summary.json"
    init = json.loads(summ_path.read_text()).get("init_from") if summ_path.is_file() else None
    off_steps, off_wall = chain_totals(init)
    heights = np.array([float(h) for h in args.heights.split(",")])
    points = []
    for steps, zip_path, vn_path in find_checkpoints(run):
        g = grid_eval(_checkpoint_policy(cfg, zip_path, vn_path), heights)
        rec = prog.get(str(steps))
        wall = rec["wall_time_s"] if isinstance(rec, dict) else rec
        points.append({"steps": off_steps + steps, "wall_s": off_wall + wall,
                       "success": {f"{r['step_height_m'] * 1e3:.1f}": r["success_rate"] for r in g["rows"]}})
        print(points[-1], flush=True)
    out = {"run": str(run), "label": args.label or run.name, "init_from": init, "offset_steps": off_steps,
           "offset_wall_s": off_wall, "heights_m": heights.tolist(), "gaps_m": GRID_GAPS.tolist(), "points": points}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))


def cmd_plot_curves(args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = [json.loads(Path(p).read_text()) for p in args.curve]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    styles = {"175.0": "-", "180.0": "--", "185.0": ":", "190.0": "-."}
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
    axes[1].axvline(15, color="grey", lw=0.8)
    axes[1].axhline(80, color="grey", lw=0.8)
    axes[0].axhline(80, color="grey", lw=0.8)
    for ax in axes:
        ax.set_ylabel("success on the 26 start gaps [%]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    fig.suptitle(args.title, fontsize=10)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)


#: Worlds whose physics and commands are the nominal ones for a constant-speed crawler: it ignores the observation
#: (sensor noise) and a 60 ms delay only postpones its start, so their reference is the nominal world's.
SAME_REFERENCE_AS_NONE = ("obs_noise_0.01", "obs_noise_0.03", "latency_60ms", "rand_sensor_noise", "rand_latency")


def _world_json(w) -> str:
    """A world's definition as canonical JSON (to tell whether an earlier run's reference is for the same world)."""
    return json.dumps(w.to_dict(), sort_keys=True, default=str)


# ------------------------------------------------------------------------------------------------- attribution
def cmd_attribution(args) -> None:
    """Which randomization draws a policy fails on: ``--episodes`` episodes on ``--env-id`` (a randomized env) at
    one step height, random start gaps in the grid's range, the paper's friction; success per quartile of every
    drawn parameter (and per value of the latency), as JSON and a Markdown table."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes
    from crawler_gym.evaluation.statistics import wilson_interval

    policy, _ = load_run_policy(Path(args.run), args.model)
    batch = 256
    # Start gaps: one generator per batch of 256 (seed + batch index), reset seeds as run_episodes numbers them.
    gaps = np.concatenate([np.random.default_rng(args.seed + b).uniform(GRID_GAPS[0], GRID_GAPS[-1], batch)
                           for b in range(-(-args.episodes // batch))])[: args.episodes]  # fmt: skip
    scen = [Scenario(args.height, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g)) for g in gaps]
    res = run_episodes(policy, scen, num_envs=batch, env_id=args.env_id, seed=args.seed, draws=True)
    if not res["draws"]:
        raise SystemExit(f"--env-id {args.env_id} draws no randomization (no rand_* infos)")
    rows = [{**{k: float(v[j]) for k, v in res["draws"].items()}, "start_gap": float(gaps[j]),
             "outcome": res["outcome"][j]} for j in range(len(scen))]  # fmt: skip
    succ = np.array([r["outcome"] == "success" for r in rows])
    table = []
    for name in (k for k in rows[0] if k != "outcome"):
        v = np.array([r[name] for r in rows])
        if np.ptp(v) == 0:
            continue
        if np.all(v == np.round(v)) and len(np.unique(v)) <= 8:  # integer draws (latency): one bin per value
            bins = [(float(u), float(u), v == u) for u in np.unique(v)]
        else:
            q = np.quantile(v, [0.0, 0.25, 0.5, 0.75, 1.0])
            idx = np.clip(np.searchsorted(q[1:-1], v, side="right"), 0, 3)
            bins = [(float(q[i]), float(q[i + 1]), idx == i) for i in range(4)]
        for lo, hi, m in bins:
            k = int(succ[m].sum())
            ci = wilson_interval(k, int(m.sum()))
            table.append({"parameter": name, "low": lo, "high": hi, "episodes": int(m.sum()), "successes": k,
                          "success_rate": k / int(m.sum()), "ci_low": ci[0], "ci_high": ci[1]})  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    total = {"episodes": len(rows), "successes": int(succ.sum()), "success_rate": float(succ.mean()),
             "outcomes": {o: sum(r["outcome"] == o for r in rows) for o in sorted({r["outcome"] for r in rows})}}
    doc = {"run": args.run, "env_id": args.env_id, "step_height_m": args.height, "seed": args.seed, "total": total,
           "bins": table, "episodes": rows}  # fmt: skip
    out.with_suffix(".json").write_text(json.dumps(doc, indent=1))
    lines = [f"{args.run} on {args.env_id} at {args.height * 1e3:.1f} mm: {100 * total['success_rate']:.1f} % of "
             f"{total['episodes']} episodes {total['outcomes']}", "",
             "| parameter | bin | episodes | success [95 % CI] |", "|---|---|---|---|"]  # fmt: skip
    for t in table:
        b = f"{t['low']:.4g}" if t["low"] == t["high"] else f"{t['low']:.4g} - {t['high']:.4g}"
        lines.append(f"| {t['parameter']} | {b} | {t['episodes']} | {100 * t['success_rate']:.0f} % "
                     f"[{100 * t['ci_low']:.0f}, {100 * t['ci_high']:.0f}] |")  # fmt: skip
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def cmd_robust(args) -> None:
    """The robustness suite (crawler_gym.evaluation.robustness.run_suite) for several policies, the constant-speed
    reference searched once per distinct physics (over the gap grid, seed 0: those worlds are deterministic for a
    constant speed; the randomized world over every seed) or read from an earlier run (--reference-from)."""
    from crawler_gym.evaluation.plots import plot_robustness
    from crawler_gym.evaluation.robustness import (
        REFERENCE_COLUMNS,
        ROBUSTNESS_COLUMNS,
        _has_random_draws,
        constant_speed_reference,
        default_suite,
        run_suite,
        select,
    )
    from crawler_gym.evaluation.runner import NamedPolicy
    from crawler_gym.evaluation.sweeps import write_csv

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # The suite's worlds (its all_together is CrawlerStepRandomized-v0's ranges); an unknown name: ValueError.
    worlds = select(default_suite(), args.worlds)
    heights = [float(h) for h in args.heights.split(",")]
    seeds = [int(x) for x in args.seeds.split(",")]
    policies = []
    for spec in args.policy:
        label, _, path = spec.partition("=")
        pol, _ = load_run_policy(Path(path))
        policies.append(NamedPolicy(label, path, pol))
    t0 = time.perf_counter()
    refs: dict[str, dict] = {}
    if args.reference_from:
        # Reuse an earlier run's reference only for a world defined exactly as now (a name can change meaning).
        earlier = json.loads(Path(args.reference_from).read_text())
        defined = {d.get("name"): json.dumps(d, sort_keys=True, default=str) for d in earlier.get("worlds", [])}
        for w in worlds:
            if w.name in earlier["reference_by_world"] and defined.get(w.name) == _world_json(w):
                refs[w.name] = earlier["reference_by_world"][w.name]
            elif w.name in earlier["reference_by_world"]:
                print(f"reference {w.name}: defined differently in {args.reference_from}, measured again", flush=True)
    speeds = np.round(np.arange(0.1, 0.6 + 1e-9, 0.05), 4)
    for w in worlds:
        if w.name in refs or w.name in SAME_REFERENCE_AS_NONE:
            continue
        t1 = time.perf_counter()
        # A constant speed meets other physics with each seed only in a world that draws its physics or latency.
        ref_seeds = seeds if _has_random_draws(w) else seeds[:1]
        per = constant_speed_reference(w, speeds, GRID_GAPS, ref_seeds)
        climbed = {v: h for v, h in per.items() if h is not None}
        best = max(climbed, key=lambda v: (climbed[v], -v)) if climbed else None
        refs[w.name] = {"per_speed": {str(v): h for v, h in per.items()}, "best_speed_m_s": best,
                        "height_m": climbed.get(best), "seeds": ref_seeds}
        print(f"reference {w.name}: {refs[w.name]['height_m']} m at {best} m/s ({time.perf_counter() - t1:.0f} s)",
              flush=True)
    for name in SAME_REFERENCE_AS_NONE:
        if name not in refs and "none" in refs:
            refs[name] = {**refs["none"], "note": "the nominal world's (a constant speed ignores the observation; "
                          "a delay only postpones its start)"}
    rows, _ = run_suite(policies, worlds, heights, GRID_GAPS, seeds, None)
    for r in rows:
        ref = refs.get(r["perturbation"], {})
        r["reference_height_m"], r["reference_speed_m_s"] = ref.get("height_m"), ref.get("best_speed_m_s")
    write_csv(out / "robustness.csv", rows, ROBUSTNESS_COLUMNS)
    write_csv(out / "reference.csv", [{"perturbation": k, "speed_m_s": v, "height_m": h,
                                       "episodes_per_height": len(GRID_GAPS) * len(ref["seeds"])}
                                      for k, ref in refs.items() for v, h in ref["per_speed"].items()],
              REFERENCE_COLUMNS)  # fmt: skip
    plot_robustness(rows, out / "robustness.png", f"success under perturbations ({len(GRID_GAPS)} gaps x "
                    f"{len(seeds)} seeds a cell; Wilson 95 % CI)")  # fmt: skip
    (out / "robustness.json").write_text(json.dumps({
        "worlds": [json.loads(_world_json(w)) for w in worlds],
        "policies": {p.label: p.source for p in policies}, "heights_m": heights, "gaps_m": GRID_GAPS.tolist(),
        "seeds": seeds, "table": [{k: r[k] for k in ROBUSTNESS_COLUMNS} for r in rows],
        "reference_by_world": refs, "wall_time_s": time.perf_counter() - t0}, indent=1, default=str))
    for r in rows:
        print(f"{r['perturbation']:15s} {r['policy']:12s} {r['step_height_m'] * 1e3:.1f} mm "
              f"{100 * r['success_rate']:5.1f} % [{100 * r['ci_low']:.0f}, {100 * r['ci_high']:.0f}]  ref "
              f"{r['reference_height_m']}")  # fmt: skip


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--config", required=True)
    t.add_argument("--out", required=True)
    t.add_argument("--minutes", type=float, required=True)
    t.add_argument("--seed", type=int)
    t.add_argument("--init")
    t.add_argument("--set", action="append", default=[])
    g = sub.add_parser("grid")
    g.add_argument("--run", required=True)
    g.add_argument("--model", default="model.zip")
    g.add_argument("--out", required=True)
    g.add_argument("--label")
    g.add_argument("--heights", default="0.175:0.195:0.0025")
    g.add_argument("--env-id", default="CrawlerStep-v0")
    g.add_argument("--env-kwargs")
    g.add_argument("--repeats", type=int, default=1, help="runs of the gap grid (randomized envs: other draws)")
    sl = sub.add_parser("select", help="the best checkpoint of a seed's runs on a validation set")
    sl.add_argument("--run", action="append", required=True)
    sl.add_argument("--out", required=True)
    sl.add_argument("--heights", default="0.185,0.19,0.195")
    sl.add_argument("--gaps", type=int, default=32)
    sl.add_argument("--seed", type=int, default=20261213)
    sl.add_argument("--env-id", action="append", help="an env the validation episodes run on (repeatable; "
                    "default CrawlerStep-v0)")
    a = sub.add_parser("aggregate")
    a.add_argument("--grid", nargs="+", required=True)
    a.add_argument("--out", required=True)
    a.add_argument("--title", default="")
    a.add_argument("--no-aggregate", action="store_true", help="a comparison of recipes: no IQM row")
    c = sub.add_parser("curve")
    c.add_argument("--run", required=True)
    c.add_argument("--out", required=True)
    c.add_argument("--label")
    c.add_argument("--heights", default="0.175,0.18,0.185,0.19")
    p = sub.add_parser("plot-curves")
    p.add_argument("--curve", nargs="+", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--title", default="")
    r = sub.add_parser("robust")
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
    args = ap.parse_args(argv)
    {"attribution": cmd_attribution, "robust": cmd_robust, "train": cmd_train, "grid": cmd_grid, "select": cmd_select,
     "aggregate": cmd_aggregate, "curve": cmd_curve,
     "plot-curves": cmd_plot_curves}[args.cmd](args)


if __name__ == "__main__":
    main()
