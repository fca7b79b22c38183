"""Issue 7 items 3, 4 and 6: training recipes at a wall-clock budget, their evaluation on the fixed start-gap grid,
multi-seed aggregates and learning curves.

    # train until a wall-clock budget (the run then ends evaluated and saved, as every training.train run), optionally
    # starting from a trained policy's weights and VecNormalize statistics (fine-tuning):
    python benchmarks/recipes.py train --config configs/ppo_tall.yaml --out /work/runs/ppo_tall_s0 --minutes 13 \\
        [--seed S] [--init crawler_gym/models/ppo_crawler_step] [--set KEY=VALUE ...]
    # success on the 26 start gaps 0.10-0.35 m (1 cm apart) x step heights, at the paper's friction:
    python benchmarks/recipes.py grid --run /work/runs/ppo_tall_s0 [--model model.zip] --out docs/results/x.json \\
        [--heights 0.175:0.195:0.0025] [--env-id CrawlerStep-v0] [--env-kwargs JSON]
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

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The issue's evaluation grid: 26 start gaps 0.10-0.35 m, 1 cm apart; the paper's concrete step on tile.
GRID_GAPS = np.round(np.arange(0.10, 0.35 + 1e-9, 0.01), 4)
PAPER_STEP_FRICTION = (1.44, 1.2)
PAPER_GROUND_FRICTION = (0.6, 0.5)
CURVE_FILE = "curve.json"


# ------------------------------------------------------------------------------------------------------- train
def _budget_callback(minutes: float, t0: float):
    from stable_baselines3.common.callbacks import BaseCallback

    class WallClockBudget(BaseCallback):
        """Stops learn() once ``minutes`` of wall time have passed since the run was started (setup included)."""

        def _on_step(self) -> bool:
            return time.perf_counter() - t0 < 60.0 * minutes

    return WallClockBudget()


def _init_callback(init: Path):
    """Loads a trained policy's weights (and optimizer state) and VecNormalize statistics at the start of learn()."""
    from stable_baselines3.common.callbacks import BaseCallback

    class InitFrom(BaseCallback):
        def _on_training_start(self) -> None:
            zip_path = init / "model.zip" if init.is_dir() else init
            self.model.set_parameters(str(zip_path), exact_match=True, device=self.model.device)
            with open(zip_path.parent / "vecnormalize.pkl", "rb") as fh:
                src = pickle.load(fh)
            vn = self.model.get_vec_normalize_env()
            vn.obs_rms = src.obs_rms
            vn.ret_rms = src.ret_rms
            print(f"initialised from {zip_path} (weights, optimizer, VecNormalize statistics)", flush=True)

        def _on_step(self) -> bool:
            return True

    return InitFrom()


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
class FrameStackPolicy:
    """A model trained under VecNormalize + VecFrameStack(n): normalises each observation, stacks the last n (zeros
    before the first, as VecFrameStack after a reset) and predicts. The stack restarts where episode_start is True."""

    def __init__(self, model, vecnormalize, n_stack: int) -> None:
        self.model, self.vn, self.n = model, vecnormalize, int(n_stack)
        self.stack: np.ndarray | None = None

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        o = np.asarray(self.vn.normalize_obs(np.asarray(obs, dtype=np.float32)), dtype=np.float32)
        b, d = o.shape
        if self.stack is None or self.stack.shape[0] != b:
            self.stack = np.zeros((b, self.n * d), dtype=np.float32)
        if episode_start is not None:
            self.stack[np.asarray(episode_start, dtype=bool)] = 0.0
        self.stack = np.roll(self.stack, -d, axis=1)
        self.stack[:, -d:] = o
        return self.model.predict(self.stack, state=state, episode_start=episode_start, deterministic=deterministic)


def load_run_policy(run: Path, model_name: str = "model.zip"):
    """The policy of a run folder (or shipped model folder) by its config's algo and frame_stack."""
    from crawler_gym.policies import SB3Policy
    from crawler_gym.training.config import algo_class

    cfg = yaml.safe_load((run / "config.yaml").read_text())
    zip_path = run / model_name
    model = algo_class(cfg.get("algo", "PPO")).load(str(zip_path), device="cpu")
    with open(zip_path.parent / "vecnormalize.pkl", "rb") as fh:
        vn = pickle.load(fh)
    vn.training = False
    if cfg.get("frame_stack"):
        return FrameStackPolicy(model, vn, cfg["frame_stack"]), cfg
    return SB3Policy(model, vn), cfg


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
                "init_from": summ.get("init_from")})  # fmt: skip
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"{out['label']}: {out['num_timesteps']} steps, 50 % height {out['height_50_text']}")
    for r in out["rows"]:
        print(f"  {r['step_height_m'] * 1e3:6.1f} mm  {100 * r['success_rate']:5.1f} %  "
              f"[{100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f}]  {r['outcomes']}")  # fmt: skip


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
        per_seed.append({"label": g["label"], "seed": g["seed"], "num_timesteps": g["num_timesteps"],
                         "wall_time_s": g["wall_time_s"], "height_50_m": h50["height_50_m"],
                         "height_50_ci": [h50["ci_low_m"], h50["ci_high_m"]], "height_50_text": g["height_50_text"],
                         **{f"success_{round(h * 1e3)}": _rate_at(g, h) for h in (0.175, 0.18, 0.185, 0.19)}})
    agg = {}
    for key in ("height_50_m", "success_175", "success_180", "success_185", "success_190"):
        vals = np.array([[r[key]] for r in per_seed if r[key] is not None], dtype=float)
        if len(vals):
            m, lo, hi = iqm_interval(vals)
            agg[key] = {"iqm": m, "ci_low": lo, "ci_high": hi, "runs": int(len(vals)), "method": "IQM, 95 % "
                        "percentile interval of a 50,000-replicate stratified bootstrap (rliable's defaults)"}
    result = {"per_seed": per_seed, "aggregate": agg}
    out.with_suffix(".json").write_text(json.dumps(result, indent=1))
    lines = ["| run | seed | env steps | wall min | 50 % height [mm] (95 % CI) | 175 mm | 180 mm | 185 mm | 190 mm |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in per_seed:
        lines.append(f"| {r['label']} | {r['seed']} | {r['num_timesteps'] / 1e6:.1f}M | {r['wall_time_s'] / 60:.1f} | "
                     f"{r['height_50_text']} | " + " | ".join(f"{100 * r[f'success_{h}']:.0f} %"
                                                             for h in (175, 180, 185, 190)) + " |")  # fmt: skip
    if agg:
        def fmt(k, s=100, u=" %"):
            a = agg.get(k)
            return f"{s * a['iqm']:.1f}{u} [{s * a['ci_low']:.1f}, {s * a['ci_high']:.1f}]" if a else "n/a"

        lines.append(f"| IQM [95 % CI] | {len(per_seed)} seeds | | | {fmt('height_50_m', 1e3, ' mm')} | "
                     f"{fmt('success_175')} | {fmt('success_180')} | {fmt('success_185')} | {fmt('success_190')} |")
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
    a = sub.add_parser("aggregate")
    a.add_argument("--grid", nargs="+", required=True)
    a.add_argument("--out", required=True)
    a.add_argument("--title", default="")
    args = ap.parse_args(argv)
    {"train": cmd_train, "grid": cmd_grid, "aggregate": cmd_aggregate}[args.cmd](args)


if __name__ == "__main__":
    main()
