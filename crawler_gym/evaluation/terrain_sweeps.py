"""Terrain sweeps: success vs stair rise (CrawlerStairs-v0) and vs course difficulty (CrawlerTerrain-v0),
constant-speed baselines beside policies, CSV + PNG.

    python -m crawler_gym.evaluation.terrain_sweeps --env stairs --policy constant:0.12 --policy constant:0.45 \\
        [--policy runs/ppo_stairs/best_model] [--episodes 50] [--values 0.10 0.12 ...] [--seed 0] --out DIR

Every policy meets the same scenarios (common random numbers): episode ``j`` of every grid value is the sub-env
seeded ``seed + j`` with only the swept value fixed by a reset option (stairs: ``rise``; the number of steps, the
run and the start gap are what seed ``seed + j`` draws. Courses: ``difficulty`` and ``course_seed = seed + j``, so
one course layout per episode index, scaled by the difficulty). All episodes of a policy run as one native vector
env (``gym.make_vec``, one physics batch); an episode's outcome is its first end (success, tipped, backed_off,
diverged, or time_limit at the registered limit). Rates carry 95 % Wilson intervals
(``crawler_gym.evaluation.statistics.wilson_interval``).

Writes ``<out>/success_vs_rise.csv`` / ``success_vs_difficulty.csv`` (columns ``SWEEP_COLUMNS``) and the PNG of the
same name. Policies: ``baseline`` (the paper's 0.12 m/s), ``constant:<speed m/s>``, or an SB3 model zip / run folder
(``crawler_gym.policies.load_policy``; feed-forward policies).
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import crawler_gym  # noqa: F401  (registers the ids)

from ..cli_args import ArgumentParser
from .runner import OUTCOMES, NamedPolicy, load_policies
from .statistics import wilson_interval

#: Sweep of each env: id, the swept reset option, its CSV column, the default grid, file stem, plot label.
SWEEPS = {
    "stairs": (
        "CrawlerStairs-v0",
        "rise",
        "rise_m",
        (0.10, 0.12, 0.14, 0.16, 0.18, 0.20),
        "success_vs_rise",
        "stair rise [m]",
    ),
    "course": (
        "CrawlerTerrain-v0",
        "difficulty",
        "difficulty",
        (0.0, 0.2, 0.4, 0.6, 0.8, 1.0),
        "success_vs_difficulty",
        "course difficulty",
    ),
    "course_v1": (
        "CrawlerTerrain-v1",
        "difficulty",
        "difficulty",
        (0.0, 0.25, 0.5, 0.75, 0.875, 1.0),
        "v1_success_vs_difficulty",
        "course difficulty (extended scale)",
    ),
}
#: Episodes per grid value and policy of a terrain sweep (its own count, not the step protocol's DEFAULT_EPISODES).
TERRAIN_EPISODES = 50
SWEEP_COLUMNS = (
    "policy",
    "value",
    "episodes",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
    "tipped",
    "backed_off",
    "diverged",
    "time_limit",
)


def parse_policies(specs: Sequence[str]) -> list[NamedPolicy]:
    """``constant:<speed>`` specs as constant-speed policies, the rest through ``runner.load_policies``."""
    from crawler_gym.policies import ConstantSpeedPolicy

    out: list[NamedPolicy] = []
    for spec in specs:
        if spec.startswith("constant:"):
            try:
                speed = float(spec.split(":", 1)[1])
            except ValueError:
                msg = f"policy {spec!r}: constant:<speed> needs a speed in m/s, e.g. constant:0.12"
                raise ValueError(msg) from None
            out.append(NamedPolicy(f"constant {speed:g} m/s", spec, ConstantSpeedPolicy(speed)))
        else:
            out.extend(load_policies([spec]))
    return out


def run_sweep(
    kind: str,
    policy: Any,
    values: Sequence[float],
    episodes: int,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Outcome counts of ``episodes`` episodes per swept value for ``policy`` (one vector env for all)."""
    if kind not in SWEEPS:
        raise ValueError(f"kind must be one of {sorted(SWEEPS)}, got {kind!r}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    env_id, option, _col, _grid, _stem, _label = SWEEPS[kind]
    vals = [float(v) for v in values]
    lo, hi = (0.001, 0.5) if kind == "stairs" else (0.0, 1.0)
    for v in vals:
        if not (np.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"sweep values ({option}) must be in [{lo:g}, {hi:g}], got {v!r}")
    n = len(vals) * episodes
    # A crawler terrain vector env (BatchedVectorEnv): its reset takes a list of seeds and one of options.
    env: Any = gym.make_vec(env_id, num_envs=n, **(env_kwargs or {}))
    options, seeds = [], []
    for v in vals:
        for j in range(episodes):
            o: dict[str, Any] = {option: v}
            if option == "difficulty":  # the course seeds are the episode seeds, on both scales
                o["course_seed"] = seed + j
            options.append(o)
            seeds.append(seed + j)
    obs, _ = env.reset(seed=seeds, options=options)
    outcome = np.full(n, "", dtype=object)
    if hasattr(policy, "bind_env"):  # a privileged policy (the planner) plans from the env's true state
        policy.bind_env(env)
    starts = np.ones(n, dtype=bool)
    while (outcome == "").any():
        if hasattr(policy, "set_active"):
            policy.set_active(outcome == "")
        act, _ = policy.predict(obs, episode_start=starts, deterministic=True)
        starts[:] = False
        obs, _, term, trunc, infos = env.step(np.asarray(act, dtype=np.float32).reshape(n, 1))
        done = (term | trunc) & (outcome == "")
        if done.any():
            fi = infos["final_info"]
            for i in np.flatnonzero(done):
                if fi["is_success"][i]:
                    outcome[i] = "success"
                else:
                    outcome[i] = next((k for k in OUTCOMES[1:4] if fi[k][i]), "time_limit")
    env.close()
    rows = []
    for a, v in enumerate(vals):
        got = outcome[a * episodes : (a + 1) * episodes]
        k = int((got == "success").sum())
        ci = wilson_interval(k, episodes)
        row = {
            "value": v,
            "episodes": episodes,
            "successes": k,
            "success_rate": k / episodes,
            "ci_low": ci[0],
            "ci_high": ci[1],
        }
        row.update({name: int((got == name).sum()) for name in OUTCOMES[1:]})
        rows.append(row)
    return rows


def write_csv(rows: Sequence[dict[str, Any]], path: Path, value_column: str) -> Path:
    """The sweep rows as CSV (``value`` renamed ``value_column``), written to a temporary name and renamed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([value_column if c == "value" else c for c in SWEEP_COLUMNS])
        for r in rows:
            w.writerow([f"{r[c]:.6g}" if isinstance(r[c], float) else r[c] for c in SWEEP_COLUMNS])
    tmp.replace(path)
    return path


def plot_sweep(rows: Sequence[dict[str, Any]], path: Path, xlabel: str, title: str) -> Path:
    """Success rate vs the swept value per policy, with the Wilson intervals as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name in dict.fromkeys(r["policy"] for r in rows):
        sel = [r for r in rows if r["policy"] == name]
        x = np.array([r["value"] for r in sel])
        y = np.array([r["success_rate"] for r in sel])
        err = np.array(
            [[r["success_rate"] - r["ci_low"] for r in sel], [r["ci_high"] - r["success_rate"] for r in sel]]
        )
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (95 % Wilson CI)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
    return path


def sweep(
    kind: str,
    policies: Sequence[NamedPolicy],
    out: str | Path,
    values: Sequence[float] | None = None,
    episodes: int = TERRAIN_EPISODES,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Run every policy over the grid; write the CSV and the PNG into ``out``; return the rows."""
    env_id, _option, col, grid, stem, label = SWEEPS[kind]
    values = grid if values is None else values
    rows = []
    for p in policies:
        for r in run_sweep(kind, p.policy, values, episodes, seed, env_kwargs):
            rows.append({"policy": p.label, **r})
    out = Path(out)
    write_csv(rows, out / f"{stem}.csv", col)
    plot_sweep(rows, out / f"{stem}.png", label, f"{env_id}: {episodes} episodes per point")
    return rows


def format_table(rows: Sequence[dict[str, Any]], value_name: str) -> str:
    lines = [f"{'policy':24s} {value_name:>10s} {'success':>9s} {'95% CI':>15s}  tipped backed time_limit"]
    for r in rows:
        lines.append(
            f"{r['policy']:24s} {r['value']:10.3g} {r['successes']:4d}/{r['episodes']:<4d} "
            f"[{r['ci_low']:.2f}, {r['ci_high']:.2f}]  {r['tipped']:6d} {r['backed_off']:6d} "
            f"{r['time_limit']:10d}"
        )
    return "\n".join(lines)


def build_parser() -> ArgumentParser:
    """The parser of ``python -m crawler_gym.evaluation.terrain_sweeps``."""
    ap = ArgumentParser(prog="python -m crawler_gym.evaluation.terrain_sweeps", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--env",
        choices=sorted(SWEEPS),
        required=True,
        help="stairs (success vs rise), course or course_v1 (success vs difficulty)",
    )
    ap.add_argument(
        "--policy",
        action="append",
        default=None,
        help="baseline, constant:<m/s> or an SB3 model (repeatable; default constant:0.12 and 0.45)",
    )
    ap.add_argument("--episodes", type=int, default=TERRAIN_EPISODES, help="episodes per grid value and policy")
    ap.add_argument("--values", type=float, nargs="+", default=None, help="the grid (rises [m] or difficulties)")
    ap.add_argument("--seed", type=int, default=0, help="seed of episode 0 (episode j: seed + j)")
    ap.add_argument("--out", required=True, help="folder for the CSV and PNG")
    return ap


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        policies = parse_policies(args.policy or ["constant:0.12", "constant:0.45"])
        rows = sweep(args.env, policies, args.out, args.values, args.episodes, args.seed)
    except (ValueError, FileNotFoundError) as exc:
        ap.error(str(exc).splitlines()[0])
    print(format_table(rows, SWEEPS[args.env][2]))
    print(f"wrote {Path(args.out) / SWEEPS[args.env][4]}.csv and .png")
    return rows


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
