"""Evaluate CrawlerStep-v0 policies: success rate vs step height (and vs step friction), belt-speed profiles.

    python -m training.evaluate --policy baseline --policy crawler_gym/models/ppo_crawler_step/model.zip \\
        [--heights 0.10:0.22:0.005] [--episodes 100] [--step-friction 1.44,1.2] [--ground-friction 0.6,0.5] \\
        [--out results/evaluation] [--seed 0] [--num-envs 256]

Every policy meets the same scenarios (common random numbers): for each step height, ``--episodes`` start gaps
drawn uniformly from the env's ``start_gap_range`` with ``--seed``, at fixed step and ground frictions (default the
paper's concrete step (1.44, 1.2) on tile (0.6, 0.5)). Episodes run on the native batched env, ``--num-envs`` at a
time, with one batched ``predict`` per control step. Outputs in ``--out``:

    success_vs_height.csv / .png   policy, step_height_m, episodes, successes, success_rate, ci_low, ci_high
                                   (Wilson 95 % intervals), the paper's 163 mm static limit marked
    episodes.csv                   one row per episode: policy, step_height_m, start_gap_m, success, outcome, steps
    success_vs_friction.csv / .png success vs the step's mu_d (mu_s = 1.2 mu_d) at one height (--friction-height)
    speed_profile.csv / .png       commanded and actual belt speed and pitch over time: one climb above 163 mm by
                                   the (first) learned policy beside the baseline's attempt at the same height
    summary.json                   each policy's 50 %-success height (interpolated) and its table, the settings
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: The paper's static step limit [m] (marked on the plots).
PAPER_STATIC_LIMIT = 0.163
#: Columns of success_vs_height.csv (and of success_vs_friction.csv, with step_mu_d first after policy).
HEIGHT_COLUMNS = ("policy", "step_height_m", "episodes", "successes", "success_rate", "ci_low", "ci_high")
FRICTION_COLUMNS = (
    "policy",
    "step_mu_d",
    "step_mu_s",
    "step_height_m",
    "episodes",
    "successes",
    "success_rate",
    "ci_low",
    "ci_high",
)
EPISODE_COLUMNS = ("policy", "step_height_m", "step_mu_s", "step_mu_d", "start_gap_m", "success", "outcome", "steps")
PROFILE_COLUMNS = (
    "policy",
    "step_height_m",
    "start_gap_m",
    "time_s",
    "belt_command_m_s",
    "belt_speed_m_s",
    "pitch_deg",
    "cg_x_m",
    "cg_z_m",
    "step_distance_m",
)
DEFAULT_HEIGHTS = "0.10:0.22:0.005"
DEFAULT_STEP_FRICTION = (1.44, 1.2)  # Table 2: concrete
DEFAULT_GROUND_FRICTION = (0.6, 0.5)  # Table 2: plastic tile
DEFAULT_FRICTION_MU_D = "0.2:1.6:0.1"


# ------------------------------------------------------------------------------------------------ statistics
def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (default 95 %); (0, 1) for n = 0."""
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def height_at_rate(heights: np.ndarray, rates: np.ndarray, level: float = 0.5) -> float | None:
    """The step height where the success rate falls through ``level``, linearly interpolated between the last
    height at or above it and the next one below it (the first such fall going up); None if it never falls below
    ``level`` or is below it from the first height on."""
    h = np.asarray(heights, dtype=float)
    r = np.asarray(rates, dtype=float)
    order = np.argsort(h)
    h, r = h[order], r[order]
    if len(h) == 0 or r[0] < level:
        return None
    for i in range(1, len(h)):
        if r[i] < level <= r[i - 1]:
            return float(h[i - 1] + (r[i - 1] - level) / (r[i - 1] - r[i]) * (h[i] - h[i - 1]))
    return None


# ------------------------------------------------------------------------------------------------- arguments
def _valid_height_range() -> tuple[float, float]:
    from crawler_gym.envs.crawler_step import STEP_HEIGHT_LIMITS

    return STEP_HEIGHT_LIMITS


def parse_range(
    spec: str, option: str = "--heights", limits: tuple[float, float] | None = None, low_open: bool = True
) -> np.ndarray:
    """``LO:HI:STEP`` as the values LO, LO + STEP, ... up to HI inclusive (within 1e-9).

    Raises ``ValueError`` naming ``option`` and the expected form for a non-numeric spec, LO > HI, STEP <= 0,
    too many values, or values outside ``limits`` (open at the low end if ``low_open``)."""
    form = f"{option} must be LO:HI:STEP (e.g. {DEFAULT_HEIGHTS if option == '--heights' else DEFAULT_FRICTION_MU_D})"
    parts = str(spec).split(":")
    if len(parts) != 3:
        raise ValueError(f"{form}, got {spec!r}")
    try:
        lo, hi, step = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{form}, got {spec!r}: not numbers") from None
    if not all(math.isfinite(v) for v in (lo, hi, step)):
        raise ValueError(f"{form}, got {spec!r}: values must be finite")
    if step <= 0:
        raise ValueError(f"{form}, got {spec!r}: STEP must be > 0")
    if lo > hi:
        raise ValueError(f"{form}, got {spec!r}: LO must be <= HI")
    count = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if count > 10_000:
        raise ValueError(f"{form}, got {spec!r}: {count} values, at most 10000")
    values = np.round(lo + step * np.arange(count), 12)
    if limits is not None:
        a, b = limits
        bad = values[(values <= a) | (values > b)] if low_open else values[(values < a) | (values > b)]
        if len(bad):
            rng = f"({a:g}, {b:g}]" if low_open else f"[{a:g}, {b:g}]"
            raise ValueError(f"{form}, got {spec!r}: values must be within the env's valid range {rng}")
    return values


def parse_heights(spec: str) -> np.ndarray:
    """The ``--heights`` spec ``LO:HI:STEP`` [m] as an array, validated against the env's step-height range
    (a step of height 0 is no step: the range is open at 0)."""
    return parse_range(spec, "--heights", _valid_height_range(), low_open=True)


def parse_friction(spec: str, option: str) -> tuple[float, float]:
    """``MU_S,MU_D`` with 0 <= mu_d <= mu_s <= 5."""
    form = f"{option} must be MU_S,MU_D with 0 <= MU_D <= MU_S <= 5 (e.g. 1.44,1.2)"
    try:
        mu_s, mu_d = (float(p) for p in str(spec).split(","))
    except ValueError:
        raise ValueError(f"{form}, got {spec!r}") from None
    if not (math.isfinite(mu_s) and math.isfinite(mu_d) and 0 <= mu_d <= mu_s <= 5):
        raise ValueError(f"{form}, got {spec!r}")
    return mu_s, mu_d


# -------------------------------------------------------------------------------------------------- policies
@dataclass
class NamedPolicy:
    label: str
    source: str  # "baseline" or the model path
    policy: Any

    @property
    def is_baseline(self) -> bool:
        return self.source == "baseline"


def load_policies(specs: list[str]) -> list[NamedPolicy]:
    """``baseline`` (the paper's constant 0.12 m/s) or the path of an SB3 model zip (VecNormalize beside it)."""
    from crawler_gym.policies import ConstantSpeedPolicy, load_policy

    out: list[NamedPolicy] = []
    for spec in specs:
        if spec == "baseline":
            label, pol = "baseline", ConstantSpeedPolicy()
        else:
            p = Path(spec)
            pol = load_policy(p)
            stem = p.stem if p.suffix == ".zip" else p.name
            label = p.parent.name if stem in ("model", "best_model") and p.parent.name else stem
        base, k = label, 2
        while any(o.label == label for o in out):
            label, k = f"{base}_{k}", k + 1
        out.append(NamedPolicy(label, "baseline" if spec == "baseline" else str(spec), pol))
    return out


# -------------------------------------------------------------------------------------------------- episodes
@dataclass
class Scenario:
    step_height: float
    step_friction: tuple[float, float]
    ground_friction: tuple[float, float]
    start_gap: float

    def options(self) -> dict[str, Any]:
        return {
            "step_height": float(self.step_height),
            "step_friction": tuple(self.step_friction),
            "ground_friction": tuple(self.ground_friction),
            "start_gap": float(self.start_gap),
        }


def start_gaps(n: int, seed: int, key: int = 0) -> np.ndarray:
    """``n`` start gaps drawn uniformly from the env's default ``start_gap_range`` (stream ``key`` of ``seed``)."""
    from crawler_gym.envs.crawler_step import CrawlerStepConfig

    lo, hi = CrawlerStepConfig().start_gap_range
    return np.random.default_rng([int(seed), int(key)]).uniform(lo, hi, size=n)


def run_episodes(
    policy: Any,
    scenarios: list[Scenario],
    num_envs: int = 256,
    record: int | None = None,
) -> dict[str, np.ndarray] | tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Run one episode per scenario on the native vector env, ``num_envs`` at a time (one batched ``predict`` per
    control step, deterministic), until each ends (success, failure or the 1500-step time limit).

    Returns per-scenario arrays ``success`` (bool), ``outcome`` (str: success, tipped, backed_off, diverged,
    time_limit) and ``steps``. With ``record = i`` also the time series of scenario ``i``'s episode."""
    import gymnasium as gym

    import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)

    n = len(scenarios)
    success = np.zeros(n, dtype=bool)
    outcome = np.empty(n, dtype=object)
    steps = np.zeros(n, dtype=np.int64)
    trace: dict[str, list] = {
        k: []
        for k in ("time_s", "belt_command_m_s", "belt_speed_m_s", "pitch_deg", "cg_x_m", "cg_z_m", "step_distance_m")
    }
    if n == 0:
        return {"success": success, "outcome": outcome, "steps": steps}
    batch = max(1, min(int(num_envs), n))
    env = gym.make_vec("CrawlerStep-v0", num_envs=batch)
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    umax = base.task.max_speed
    dt = base.dt
    try:
        for start in range(0, n, batch):
            ids = np.arange(start, min(start + batch, n))
            k = len(ids)
            opts = [scenarios[i].options() for i in ids] + [scenarios[ids[-1]].options()] * (batch - k)
            obs, _ = env.reset(seed=0, options=opts)
            active = np.zeros(batch, dtype=bool)
            active[:k] = True
            t = 0
            rec = None if record is None or not (start <= record < start + k) else record - start
            while active.any():
                act, _ = policy.predict(obs, deterministic=True)
                act = np.asarray(act, dtype=np.float32).reshape(batch, 1)
                act[~active] = 0.0
                if rec is not None and active[rec]:
                    st = base.sim.state[rec]
                    trace["time_s"].append(t * dt)
                    trace["belt_command_m_s"].append(float(np.clip(act[rec, 0], -1, 1)) * umax)
                    trace["belt_speed_m_s"].append(float(base.sim.belt[rec, 1]))
                    trace["pitch_deg"].append(math.degrees(float(st[2])))
                    trace["cg_x_m"].append(float(st[0]))
                    trace["cg_z_m"].append(float(st[1]))
                    trace["step_distance_m"].append(float(obs[rec, 6]))
                obs, _, term, trunc, infos = env.step(act)
                t += 1
                ended = (term | trunc) & active
                if ended.any():
                    fi = infos["final_info"]
                    for j in np.flatnonzero(ended):
                        i = ids[j]
                        success[i] = bool(fi["is_success"][j])
                        steps[i] = t
                        if success[i]:
                            outcome[i] = "success"
                        elif fi["tipped"][j]:
                            outcome[i] = "tipped"
                        elif fi["backed_off"][j]:
                            outcome[i] = "backed_off"
                        elif fi["diverged"][j]:
                            outcome[i] = "diverged"
                        else:
                            outcome[i] = "time_limit"
                    active &= ~ended
    finally:
        env.close()
    result = {"success": success, "outcome": outcome, "steps": steps}
    if record is not None:
        return result, {k: np.asarray(v) for k, v in trace.items()}
    return result


def _table_row(label: str, key: str, value: float, succ: np.ndarray, extra: dict | None = None) -> dict[str, Any]:
    k, n = int(succ.sum()), int(len(succ))
    lo, hi = wilson_interval(k, n)
    row = {
        "policy": label,
        key: float(value),
        **(extra or {}),
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else float("nan"),
        "ci_low": lo,
        "ci_high": hi,
    }
    return row


def height_sweep(
    policies: list[NamedPolicy],
    heights: np.ndarray,
    episodes: int,
    step_friction,
    ground_friction,
    seed: int,
    num_envs: int,
    log=print,
) -> tuple[list[dict], list[dict]]:
    """Success vs step height: (table rows, episode rows)."""
    gaps = start_gaps(episodes, seed, key=0)
    scen = [Scenario(float(h), step_friction, ground_friction, float(g)) for h in heights for g in gaps]
    rows, ep_rows = [], []
    for pol in policies:
        t0 = time.perf_counter()
        res = run_episodes(pol.policy, scen, num_envs=num_envs)
        for j, h in enumerate(heights):
            sl = slice(j * episodes, (j + 1) * episodes)
            rows.append(_table_row(pol.label, "step_height_m", float(h), res["success"][sl]))
        for s, ok, oc, st in zip(scen, res["success"], res["outcome"], res["steps"], strict=True):
            ep_rows.append(
                {
                    "policy": pol.label,
                    "step_height_m": s.step_height,
                    "step_mu_s": s.step_friction[0],
                    "step_mu_d": s.step_friction[1],
                    "start_gap_m": s.start_gap,
                    "success": bool(ok),
                    "outcome": oc,
                    "steps": int(st),
                }
            )
        log(f"  {pol.label}: {len(scen)} episodes in {time.perf_counter() - t0:.1f} s")
    return rows, ep_rows


def friction_sweep(
    policies: list[NamedPolicy],
    mu_d: np.ndarray,
    height: float,
    episodes: int,
    ground_friction,
    seed: int,
    num_envs: int,
) -> list[dict]:
    """Success vs the step's dynamic friction (mu_s = 1.2 mu_d) at one step height."""
    from crawler_gym.envs.crawler_step import MU_S_PER_MU_D

    gaps = start_gaps(episodes, seed, key=1)
    scen = [
        Scenario(height, (MU_S_PER_MU_D * float(m), float(m)), ground_friction, float(g)) for m in mu_d for g in gaps
    ]
    rows = []
    for pol in policies:
        res = run_episodes(pol.policy, scen, num_envs=num_envs)
        for j, m in enumerate(mu_d):
            sl = slice(j * episodes, (j + 1) * episodes)
            rows.append(
                _table_row(
                    pol.label,
                    "step_mu_d",
                    float(m),
                    res["success"][sl],
                    {"step_mu_s": MU_S_PER_MU_D * float(m), "step_height_m": height},
                )
            )
    return [{k: r[k] for k in FRICTION_COLUMNS} for r in rows]


# ------------------------------------------------------------------------------------------------------ files
def write_csv(path: Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success(
    rows: list[dict],
    key: str,
    path: Path,
    xlabel: str,
    title: str,
    xscale: float = 1.0,
    vline: float | None = None,
    vlabel: str = "",
) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=120)
    labels = list(dict.fromkeys(r["policy"] for r in rows))
    for i, label in enumerate(labels):
        rs = sorted((r for r in rows if r["policy"] == label), key=lambda r: r[key])
        x = np.array([r[key] for r in rs]) * xscale
        y = np.array([r["success_rate"] for r in rs])
        lo = np.array([r["ci_low"] for r in rs])
        hi = np.array([r["ci_high"] for r in rs])
        color = "0.35" if label == "baseline" else f"C{i}"
        name = "baseline (constant 0.12 m/s)" if label == "baseline" else label
        ax.plot(x, y, "o-", ms=3, color=color, label=name)
        ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
    if vline is not None:
        ax.axvline(vline * xscale, color="tab:red", ls="--", lw=1.2, label=vlabel)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (Wilson 95 % CI)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_profiles(traces: list[tuple[str, dict, bool]], height: float, path: Path) -> None:
    """Belt speed (commanded, actual) and pitch over time, one column per policy (shared axes)."""
    plt = _plt()
    fig, axes = plt.subplots(
        2, len(traces), figsize=(5.2 * len(traces), 5.4), dpi=120, sharex=True, sharey="row", squeeze=False
    )
    tmax = max(float(tr["time_s"][-1]) if len(tr["time_s"]) else 1.0 for _, tr, _ in traces)
    for c, (label, tr, ok) in enumerate(traces):
        a0, a1 = axes[0, c], axes[1, c]
        a0.plot(tr["time_s"], tr["belt_command_m_s"], color="tab:orange", lw=1.2, ls="--", label="commanded")
        a0.plot(tr["time_s"], tr["belt_speed_m_s"], color="tab:blue", lw=1.6, label="actual")
        a0.axhline(0.0, color="0.5", lw=0.8)
        a0.set_ylim(-0.65, 0.65)
        a0.grid(alpha=0.3)
        a0.legend(fontsize=8, loc="lower right")
        name = "baseline (0.12 m/s)" if label == "baseline" else label
        a0.set_title(f"{name}: {'climbed' if ok else 'failed'} {height * 1e3:.0f} mm", fontsize=10)
        a1.plot(tr["time_s"], tr["pitch_deg"], color="tab:green", lw=1.4)
        a1.axhline(80.0, color="tab:red", lw=0.8, ls=":", label="tip-over limit (80 deg)")
        a1.set_xlabel("time [s]")
        a1.grid(alpha=0.3)
        a1.set_xlim(0, tmax)
        a1.legend(fontsize=8, loc="upper right")
    axes[0, 0].set_ylabel("belt speed [m/s]")
    axes[1, 0].set_ylabel("pitch [deg] (nose up +)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m training.evaluate", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--policy",
        action="append",
        dest="policies",
        metavar="baseline|PATH",
        help="'baseline' (constant 0.12 m/s) or an SB3 model zip; repeatable (default: baseline)",
    )
    ap.add_argument("--heights", default=DEFAULT_HEIGHTS, metavar="LO:HI:STEP", help="step heights [m]")
    ap.add_argument("--episodes", type=int, default=100, help="episodes per height (and per friction value)")
    ap.add_argument("--step-friction", default="1.44,1.2", metavar="MU_S,MU_D")
    ap.add_argument("--ground-friction", default="0.6,0.5", metavar="MU_S,MU_D")
    ap.add_argument("--out", default="results/evaluation")
    ap.add_argument("--seed", type=int, default=0, help="seed of the start-gap draws")
    ap.add_argument("--num-envs", type=int, default=256, help="crawlers simulated at once")
    ap.add_argument("--friction-height", type=float, default=0.165, help="step height of the friction sweep [m]")
    ap.add_argument(
        "--friction-mu-d",
        default=DEFAULT_FRICTION_MU_D,
        metavar="LO:HI:STEP",
        help="step mu_d values of the friction sweep (mu_s = 1.2 mu_d)",
    )
    ap.add_argument("--friction-episodes", type=int, help="episodes per friction value (default: --episodes)")
    ap.add_argument(
        "--profile-height",
        type=float,
        help="step height of the speed-profile plot [m] (default: the highest height above 163 mm "
        "where the learned policy succeeds in at least half the episodes)",
    )
    ap.add_argument("--no-friction-sweep", action="store_true")
    ap.add_argument("--no-profile", action="store_true")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        heights = parse_heights(args.heights)
    except ValueError as exc:
        ap.error(str(exc))
    try:
        step_friction = parse_friction(args.step_friction, "--step-friction")
        ground_friction = parse_friction(args.ground_friction, "--ground-friction")
    except ValueError as exc:
        ap.error(str(exc))
    mu_d = None
    if not args.no_friction_sweep:
        from crawler_gym.envs.crawler_step import MU_D_LIMITS

        try:
            mu_d = parse_range(args.friction_mu_d, "--friction-mu-d", MU_D_LIMITS, low_open=False)
        except ValueError as exc:
            ap.error(str(exc))
        lo, hi = _valid_height_range()
        if not lo < args.friction_height <= hi:
            ap.error(f"--friction-height must be within ({lo:g}, {hi:g}] m, got {args.friction_height}")
    if args.profile_height is not None and not 0 < args.profile_height <= _valid_height_range()[1]:
        ap.error(f"--profile-height must be within (0, {_valid_height_range()[1]:g}] m, got {args.profile_height}")
    for name in ("episodes", "num_envs"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.friction_episodes is not None and args.friction_episodes < 1:
        ap.error(f"--friction-episodes must be >= 1, got {args.friction_episodes}")
    try:
        policies = load_policies(args.policies or ["baseline"])
    except (OSError, ValueError) as exc:
        ap.error(f"--policy: {exc}")

    import crawler_gym

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(
        f"success vs step height: {len(heights)} heights x {args.episodes} episodes, step friction "
        f"{step_friction}, ground friction {ground_friction}"
    )
    rows, ep_rows = height_sweep(
        policies, heights, args.episodes, step_friction, ground_friction, args.seed, args.num_envs
    )
    write_csv(out / "success_vs_height.csv", rows, HEIGHT_COLUMNS)
    write_csv(out / "episodes.csv", ep_rows, EPISODE_COLUMNS)
    plot_success(
        rows,
        "step_height_m",
        out / "success_vs_height.png",
        "step height [mm]",
        f"success vs step height ({args.episodes} episodes each; step mu {step_friction[0]:g}/"
        f"{step_friction[1]:g}, ground mu {ground_friction[0]:g}/{ground_friction[1]:g})",
        xscale=1e3,
        vline=PAPER_STATIC_LIMIT,
        vlabel="paper's static limit (163 mm)",
    )

    summary: dict[str, Any] = {
        "crawler_gym_version": crawler_gym.__version__,
        "paper_static_limit_m": PAPER_STATIC_LIMIT,
        "settings": {
            "heights": heights.tolist(),
            "episodes": args.episodes,
            "step_friction": step_friction,
            "ground_friction": ground_friction,
            "seed": args.seed,
            "num_envs": args.num_envs,
            "start_gap": "uniform over the env's start_gap_range, same draws for every policy",
        },
        "policies": {},
    }
    for pol in policies:
        table = [{k: r[k] for k in HEIGHT_COLUMNS[1:]} for r in rows if r["policy"] == pol.label]
        h50 = height_at_rate(
            np.array([r["step_height_m"] for r in table]), np.array([r["success_rate"] for r in table])
        )
        summary["policies"][pol.label] = {"source": pol.source, "height_50_m": h50, "table": table}
        h50s = f"{h50 * 1e3:.1f} mm" if h50 is not None else "not bracketed by the heights"
        print(f"  {pol.label}: 50 % success height {h50s}")

    if mu_d is not None:
        fe = args.friction_episodes or args.episodes
        print(f"success vs step friction at {args.friction_height * 1e3:.0f} mm: {len(mu_d)} values x {fe} episodes")
        frows = friction_sweep(policies, mu_d, args.friction_height, fe, ground_friction, args.seed, args.num_envs)
        write_csv(out / "success_vs_friction.csv", frows, FRICTION_COLUMNS)
        plot_success(
            frows,
            "step_mu_d",
            out / "success_vs_friction.png",
            "step dynamic friction mu_d (mu_s = 1.2 mu_d)",
            f"success vs step friction at {args.friction_height * 1e3:.0f} mm ({fe} episodes each; ground mu "
            f"{ground_friction[0]:g}/{ground_friction[1]:g})",
            vline=DEFAULT_STEP_FRICTION[1],
            vlabel=f"paper's concrete step (mu_d = {DEFAULT_STEP_FRICTION[1]:g})",
        )
        summary["friction_sweep"] = {"step_height_m": args.friction_height, "episodes": fe, "table": frows}

    if not args.no_profile:
        prof = speed_profiles(policies, rows, ep_rows, args.profile_height, step_friction, ground_friction, out)
        if prof is not None:
            summary["speed_profile"] = prof
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _print_table(rows, policies)
    print(f"written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary


def speed_profiles(
    policies: list[NamedPolicy],
    rows: list[dict],
    ep_rows: list[dict],
    height: float | None,
    step_friction,
    ground_friction,
    out: Path,
) -> dict | None:
    """One episode per policy at one height above 163 mm, the start gap of a climb by the learned policy."""
    learned = next((p for p in policies if not p.is_baseline), None)
    lead = learned or policies[0]
    if height is None:
        cands = [
            r
            for r in rows
            if r["policy"] == lead.label and r["step_height_m"] > PAPER_STATIC_LIMIT and r["success_rate"] >= 0.5
        ]
        above = [
            r["step_height_m"] for r in rows if r["policy"] == lead.label and r["step_height_m"] > PAPER_STATIC_LIMIT
        ]
        if cands:
            height = max(r["step_height_m"] for r in cands)
        elif above:
            height = min(above)
        else:
            height = 0.165
    wins = [
        e for e in ep_rows if e["policy"] == lead.label and abs(e["step_height_m"] - height) < 1e-9 and e["success"]
    ]
    gaps = [e["start_gap_m"] for e in ep_rows if e["policy"] == lead.label and abs(e["step_height_m"] - height) < 1e-9]
    if wins:
        gap = float(np.median([e["start_gap_m"] for e in wins]))
        gap = min((e["start_gap_m"] for e in wins), key=lambda g: abs(g - gap))
    elif gaps:
        gap = float(np.median(gaps))
    else:
        from crawler_gym.envs.crawler_step import CrawlerStepConfig

        gap = float(np.mean(CrawlerStepConfig().start_gap_range))
    show = ([learned] if learned else []) + [p for p in policies if p.is_baseline][:1]
    if not show:
        show = [policies[0]]
    scen = Scenario(float(height), step_friction, ground_friction, float(gap))
    traces, csv_rows, info = [], [], {"step_height_m": float(height), "start_gap_m": float(gap), "policies": {}}
    for pol in show:
        res, tr = run_episodes(pol.policy, [scen], num_envs=1, record=0)
        ok = bool(res["success"][0])
        traces.append((pol.label, tr, ok))
        info["policies"][pol.label] = {
            "success": ok,
            "outcome": str(res["outcome"][0]),
            "steps": int(res["steps"][0]),
            "max_pitch_deg": float(np.max(tr["pitch_deg"])) if len(tr["pitch_deg"]) else None,
        }
        for i in range(len(tr["time_s"])):
            csv_rows.append(
                {
                    "policy": pol.label,
                    "step_height_m": float(height),
                    "start_gap_m": float(gap),
                    **{k: float(tr[k][i]) for k in PROFILE_COLUMNS[3:]},
                }
            )
    write_csv(out / "speed_profile.csv", csv_rows, PROFILE_COLUMNS)
    plot_profiles(traces, float(height), out / "speed_profile.png")
    return info


def _print_table(rows: list[dict], policies: list[NamedPolicy]) -> None:
    heights = sorted({r["step_height_m"] for r in rows})
    by = {(r["policy"], r["step_height_m"]): r for r in rows}
    width = max(12, *(len(p.label) + 2 for p in policies))
    print("step [mm] " + "".join(f"{p.label:>{width}}" for p in policies))
    for h in heights:
        cells = []
        for p in policies:
            r = by.get((p.label, h))
            cells.append(f"{r['success_rate'] * 100:5.1f} % ({r['successes']:>3d})".rjust(width) if r else " " * width)
        print(f"{h * 1e3:9.1f} " + "".join(cells))


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
