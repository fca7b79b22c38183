"""``crawler-gym`` command line: paper reproduction, rendering, and the main job.

    crawler-gym reproduce --out DIR       160/165 mm runs (CSV + PNG, the paper's Figs. 13-14), threshold bisection
    crawler-gym render --step-height 0.16 --policy baseline --out DIR
    crawler-gym all --out results/        reproduction + evaluation of the baseline and the shipped policy
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from . import __version__
from .physics import DEFAULT_PARAMS, climb_threshold, geometric_step_limit, simulate
from .physics.geometry import geometric_limit_pitch
from .physics.parameters import PAPER_CLIMBED_HEIGHT, PAPER_FAILED_HEIGHT, PAPER_STATIC_LIMIT
from .policies import shipped_model


def reproduce(out: Path, dt: float = 0.001) -> dict:
    """Paper Sec. 4 at the baseline constant speed: trajectories at 160 and 165 mm and the climb threshold."""
    from .plotting import plot_trajectory

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for h, fig in ((PAPER_CLIMBED_HEIGHT, "fig13"), (PAPER_FAILED_HEIGHT, "fig14")):
        tr = simulate(h, dt=dt)
        stem = f"{fig}_trajectory_{h * 1e3:.0f}mm"
        tr.to_csv(out / f"{stem}.csv")
        plot_trajectory(tr, out / f"{stem}.png")
        rows.append({"step_height_m": h, "climbed": tr.climbed, "climb_time_s": tr.climb_time,
                     "max_pitch_deg": math.degrees(tr.max_pitch), "csv": f"{stem}.csv",
                     "png": f"{stem}.png"})  # fmt: skip
    t0 = time.perf_counter()
    thr = climb_threshold(dt=dt)
    thr_half = climb_threshold(dt=dt / 2)
    summary = {
        "crawler_gym_version": __version__,
        "baseline_speed_m_s": DEFAULT_PARAMS.baseline_speed,
        "dt_s": dt,
        "paper_static_limit_m": PAPER_STATIC_LIMIT,
        "rigid_static_limit_m": geometric_step_limit(),
        "rigid_static_limit_pitch_deg": math.degrees(geometric_limit_pitch()),
        "runs": rows,
        "threshold_m": thr,
        "threshold_half_dt_m": thr_half,
        "bisection_wall_s": time.perf_counter() - t0,
    }
    (out / "reproduction.json").write_text(json.dumps(summary, indent=2))
    print(f"crawler_gym {__version__}: paper reproduction at constant belt speed "
          f"{DEFAULT_PARAMS.baseline_speed} m/s")
    print(f"{'step [mm]':>10} {'paper':>10} {'simulated':>10} {'max pitch':>10} {'time to climb':>14}")
    for r, paper in zip(rows, ("climbs", "fails"), strict=True):
        got = "climbs" if r["climbed"] else "fails"
        ct = f"{r['climb_time_s']:.1f} s" if r["climb_time_s"] else "-"
        print(f"{r['step_height_m'] * 1e3:>10.0f} {paper:>10} {got:>10} {r['max_pitch_deg']:>9.1f}° {ct:>14}")
    print(f"constant-speed climb threshold: {thr * 1e3:.2f} mm at dt = {dt * 1e3:g} ms, "
          f"{thr_half * 1e3:.2f} mm at dt = {dt * 5e2:g} ms (paper: in [160, 165) mm)")  # fmt: skip
    print(f"static limits: paper {PAPER_STATIC_LIMIT * 1e3:.0f} mm; rigid CG-over-edge limit of this geometry "
          f"{summary['rigid_static_limit_m'] * 1e3:.1f} mm "
          f"at {summary['rigid_static_limit_pitch_deg']:.1f}°")  # fmt: skip
    print(f"written to {out}/")
    return summary


def _render(args: argparse.Namespace) -> None:
    from .envs.rendering import render_episode

    path = render_episode(args.step_height, policy=args.policy, out_dir=args.out, fmt=args.format, seed=args.seed)
    print(f"wrote {path}")


def _all(args: argparse.Namespace) -> None:
    out = Path(args.out)
    reproduce(out / "reproduction")
    from crawler_gym.training import evaluate

    policies = ["baseline"]
    if shipped_model().exists():
        policies.append(str(shipped_model()))
    else:
        print(f"no shipped model at {shipped_model()}: evaluating the baseline only", file=sys.stderr)
    ev = ["--out", str(out / "evaluation"), "--episodes", str(args.episodes)]
    for pol in policies:
        ev += ["--policy", pol]
    evaluate.main(ev)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="crawler-gym", description="crawler_gym command line")
    ap.add_argument("--version", action="version", version=f"crawler_gym {__version__}")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reproduce", help="paper Sec. 4: 160/165 mm at constant speed, threshold bisection")
    r.add_argument("--out", default="results/reproduction")
    r.add_argument("--dt", type=float, default=0.001)
    v = sub.add_parser("render", help="render one episode to a GIF or MP4")
    v.add_argument("--step-height", type=float, default=0.16)
    v.add_argument("--policy", default="baseline", help="'baseline' or the path of an SB3 model zip")
    v.add_argument("--out", default="results/render")
    v.add_argument("--format", choices=("gif", "mp4"), default="gif")
    v.add_argument("--seed", type=int, default=0)
    a = sub.add_parser("all", help="the main job: reproduction and evaluation, every figure and table")
    a.add_argument("--out", default="results")
    a.add_argument("--episodes", type=int, default=100)
    args = ap.parse_args(argv)
    if args.cmd == "reproduce":
        reproduce(Path(args.out), dt=args.dt)
    elif args.cmd == "render":
        _render(args)
    else:
        _all(args)


if __name__ == "__main__":
    main()
