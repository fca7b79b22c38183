"""The crawler-gym command line: paper reproduction, rendering, training, evaluation, and the main job.

    crawler-gym reproduce --out DIR       160/165 mm runs (CSV + PNG, the paper's Figs. 13-14), threshold bisection
    crawler-gym render --step-height 0.16 --policy baseline --out DIR
    crawler-gym train --config configs/ppo.yaml --out runs/ppo      (crawler_gym.training.cli, same options)
    crawler-gym evaluate --policy baseline --policy MODEL.zip       (crawler_gym.evaluation.cli, same options)
    crawler-gym evaluate robustness --policy MODEL.zip              (the robustness suite)
    crawler-gym ceiling --env CrawlerStep-v0 --step-height 0.19 --out DIR   (the privileged planner's ceiling)
    crawler-gym all --out results/        reproduction + evaluation of the baseline and the shipped policy

Every user error ends with one line on stderr naming the option and what it allows, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any, TypedDict

from . import __version__
from .cli_args import ArgumentParser, fail, float_in, positive_int
from .physics import DEFAULT_PARAMS, climb_threshold, geometric_step_limit, simulate
from .physics.geometry import geometric_limit_pitch
from .physics.parameters import PAPER_CLIMBED_HEIGHT, PAPER_FAILED_HEIGHT, PAPER_STATIC_LIMIT
from .policies import shipped_model
from .protocol import DEFAULT_EPISODES, DEFAULT_NUM_ENVS

PROG = "crawler-gym"
#: Subcommands whose arguments belong to another module's parser (forwarded as they are).
FORWARDED = {
    "train": "crawler_gym.training.cli",
    "evaluate": "crawler_gym.evaluation.cli",
    "ceiling": "crawler_gym.evaluation.ceiling",
}


class ReproductionRun(TypedDict):
    """One run of ``reproduce`` (a row of ``reproduction.json``'s ``runs``)."""

    step_height_m: float
    climbed: bool
    climb_time_s: float | None
    max_pitch_deg: float
    csv: str
    png: str


class _ProgressLines:
    """A stand-in for a tqdm bar where tqdm (optional) is not installed: a line on stderr as each stage starts
    (``set_postfix_str``) and when all are done, so a run of minutes still shows that it is alive."""

    def __init__(self, total: int, desc: str, unit: str) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, 0

    def _line(self, text: str) -> None:
        print(f"{self.desc}: {self.n}/{self.total} {self.unit}s done{text}", file=sys.stderr, flush=True)

    def set_postfix_str(self, text: str) -> None:
        self._line(f", now {text}")

    def update(self, n: int = 1) -> None:
        self.n += n

    def close(self) -> None:
        if self.n:
            self._line("")


@contextmanager
def _progress(total: int, desc: str, enabled: bool, unit: str) -> Iterator[Any]:
    """The evaluation's tqdm bar on stderr, or ``_ProgressLines`` where tqdm is not installed."""
    from .evaluation.runner import progress_bar

    if enabled:
        try:
            import tqdm  # noqa: F401
        except ImportError:
            lines = _ProgressLines(total, desc, unit)
            try:
                yield lines
            finally:
                lines.close()
            return
    with progress_bar(total, desc, enabled, unit=unit) as bar:
        yield bar


def reproduce(out: Path, dt: float = 0.001, progress: bool = True) -> dict:
    """Paper Sec. 4 at the baseline constant speed: trajectories at 160 and 165 mm and the climb threshold."""
    from .plotting import plot_paper_figures, plot_trajectory

    out.mkdir(parents=True, exist_ok=True)
    rows: list[ReproductionRun] = []
    trajs = []
    t_start = time.perf_counter()
    with _progress(4, "reproduction", progress, unit="run") as bar:
        for h, fig in ((PAPER_CLIMBED_HEIGHT, "fig13"), (PAPER_FAILED_HEIGHT, "fig14")):
            bar.set_postfix_str(f"{h * 1e3:.0f} mm run")
            tr = simulate(h, dt=dt)
            trajs.append(tr)
            stem = f"{fig}_trajectory_{h * 1e3:.0f}mm"
            tr.to_csv(out / f"{stem}.csv")
            plot_trajectory(tr, out / f"{stem}.png")
            rows.append(
                {
                    "step_height_m": h,
                    "climbed": tr.climbed,
                    "climb_time_s": tr.climb_time,
                    "max_pitch_deg": math.degrees(tr.max_pitch),
                    "csv": f"{stem}.csv",
                    "png": f"{stem}.png",
                }
            )
            bar.update(1)
        plot_paper_figures(trajs, out / "fig13_14_trajectories.png")
        t0 = time.perf_counter()
        bar.set_postfix_str(f"threshold bisection at dt = {dt * 1e3:g} ms")
        thr = climb_threshold(dt=dt)
        bar.update(1)
        bar.set_postfix_str(f"threshold bisection at dt = {dt * 5e2:g} ms")
        thr_half = climb_threshold(dt=dt / 2)
        bar.update(1)
    rigid_limit, rigid_pitch = geometric_step_limit(), math.degrees(geometric_limit_pitch())
    summary = {
        "crawler_gym_version": __version__,
        "baseline_speed_m_s": DEFAULT_PARAMS.baseline_speed,
        "dt_s": dt,
        "paper_static_limit_m": PAPER_STATIC_LIMIT,
        "rigid_static_limit_m": rigid_limit,
        "rigid_static_limit_pitch_deg": rigid_pitch,
        "runs": rows,
        "combined_figure": "fig13_14_trajectories.png",
        "threshold_m": thr,
        "threshold_half_dt_m": thr_half,
        "bisection_wall_s": time.perf_counter() - t0,
        "wall_s": time.perf_counter() - t_start,
    }
    (out / "reproduction.json").write_text(json.dumps(summary, indent=2))
    print(f"crawler_gym {__version__}: paper reproduction at constant belt speed {DEFAULT_PARAMS.baseline_speed} m/s")
    print(f"{'step [mm]':>10} {'paper':>10} {'simulated':>10} {'max pitch':>10} {'time to climb':>14}")
    for r, paper in zip(rows, ("climbs", "fails"), strict=True):
        got = "climbs" if r["climbed"] else "fails"
        ct = f"{r['climb_time_s']:.1f} s" if r["climb_time_s"] else "-"
        print(f"{r['step_height_m'] * 1e3:>10.0f} {paper:>10} {got:>10} {r['max_pitch_deg']:>9.1f}° {ct:>14}")
    print(
        f"constant-speed climb threshold: {thr * 1e3:.2f} mm at dt = {dt * 1e3:g} ms, "
        f"{thr_half * 1e3:.2f} mm at dt = {dt * 5e2:g} ms (paper: in [160, 165) mm)"
    )
    print(
        f"static limits: paper {PAPER_STATIC_LIMIT * 1e3:.0f} mm; rigid CG-over-edge limit of this geometry "
        f"{rigid_limit * 1e3:.1f} mm at {rigid_pitch:.1f}°"
    )
    print(f"written to {out}/ in {summary['wall_s']:.0f} s")
    return summary


# ----------------------------------------------------------------------------------------------- validation
def _check_dt(dt: float) -> None:
    """The physics' own range for ``dt`` (``CrawlerParams``), for dt and the half step of the convergence check."""
    try:
        replace(DEFAULT_PARAMS, dt=dt)
        replace(DEFAULT_PARAMS, dt=dt / 2)
    except ValueError as exc:
        raise ValueError(f"--dt [s] (the reproduction also runs dt / 2): {exc}") from None


def _check_policy(spec: str) -> None:
    if spec == "baseline":
        return
    p = Path(spec)
    if not (p.is_file() or p.is_dir() or p.with_suffix(".zip").is_file()):
        raise ValueError(f"--policy: {spec} not found (give 'baseline' or the path of an SB3 model .zip)")


def _step_height_type():
    from .envs.crawler_step import STEP_HEIGHT_LIMITS

    lo, hi = STEP_HEIGHT_LIMITS
    parse = float_in("--step-height", lo, hi, "m", low_open=True)

    def with_hint(text: str) -> float:
        try:
            return parse(text)
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"{exc} (metres: 0.16 is a 160 mm step)") from None

    return with_hint


# -------------------------------------------------------------------------------------------------- commands
def _render(args: argparse.Namespace) -> None:
    from .envs.rendering import render_episode

    try:
        path = render_episode(
            args.step_height,
            policy=args.policy,
            out_dir=args.out,
            fmt=args.format,
            seed=args.seed,
            max_steps=args.max_steps,
        )
    except ValueError as exc:
        if args.policy == "baseline":
            raise
        # The options are checked already: what is left is the model (not loadable here, e.g. SB3 missing and
        # no numpy export beside it).
        fail(f"{PROG} render", f"--policy {args.policy}: {exc}")
    print(f"wrote {path}")


def _all(args: argparse.Namespace) -> None:
    from .evaluation.evaluate import evaluate_policies
    from .evaluation.runner import load_policies

    specs = ["baseline"]
    if shipped_model().exists():
        specs.append(str(shipped_model()))
    else:
        print(f"no shipped model at {shipped_model()}: evaluating the baseline only", file=sys.stderr)
    reproduce(Path(args.out) / "reproduction", progress=not args.no_progress)
    try:
        policies = load_policies(specs)
    except (OSError, ValueError) as exc:
        fail(f"{PROG} all", f"--policy: {exc}")
    # Two refinement rounds: a fall inside one 5 mm cell gets 3 + 3 more heights (the 50 % height then comes from
    # the fit, not from the grid).
    evaluate_policies(
        policies,
        out=Path(args.out) / "evaluation",
        episodes=args.episodes,
        num_envs=args.num_envs,
        refine=2,
        progress=not args.no_progress,
    )


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("--version", action="version", version=f"crawler_gym {__version__}")
    sub = ap.add_subparsers(dest="cmd", metavar="COMMAND", parser_class=ArgumentParser)
    r = sub.add_parser(
        "reproduce",
        help="paper Sec. 4: 160/165 mm at constant speed, threshold bisection",
        description="Paper Sec. 4 at the constant 0.12 m/s: the 160 mm climb and the 165 mm failure "
        "(CSV, PNG, Figs. 13/14 together), the climb threshold at dt and dt / 2.",
    )
    r.add_argument("--out", default="results/reproduction", help="output folder")
    r.add_argument("--dt", type=float, default=DEFAULT_PARAMS.dt, help="physics time step [s]")
    r.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    v = sub.add_parser(
        "render",
        help="render one episode to a GIF or MP4",
        description="Render one CrawlerStep-v0 episode to a GIF (Pillow) or MP4 (moviepy).",
    )
    v.add_argument("--step-height", type=_step_height_type(), default=0.16, help="step height [m]")
    v.add_argument("--policy", default="baseline", help="'baseline' (constant 0.12 m/s) or the path of an SB3 zip")
    v.add_argument("--out", default="results/render", help="output folder")
    v.add_argument("--format", choices=("gif", "mp4"), default="gif", help="file format")
    v.add_argument("--seed", type=int, default=0, help="reset seed (draws the frictions and the start gap)")
    v.add_argument(
        "--max-steps",
        type=positive_int("--max-steps"),
        help="stop after this many control steps (default: the registered 1500, 30 s)",
    )
    sub.add_parser("train", add_help=False, help="train a policy (crawler-gym train --help for its options)")
    sub.add_parser(
        "evaluate",
        add_help=False,
        help="evaluate policies (crawler-gym evaluate --help; crawler-gym evaluate robustness --help)",
    )
    sub.add_parser(
        "ceiling",
        add_help=False,
        help="the privileged planner's success per step height, rise or difficulty (crawler-gym ceiling --help)",
    )
    a = sub.add_parser(
        "all",
        help="the main job: reproduction and evaluation, every figure and table",
        description="Reproduction and the evaluation of the baseline and the shipped policy.",
    )
    a.add_argument("--out", default="results", help="output folder (reproduction/ and evaluation/ inside)")
    a.add_argument("--episodes", type=positive_int("--episodes"), default=DEFAULT_EPISODES, help="episodes per height")
    a.add_argument(
        "--num-envs", type=positive_int("--num-envs"), default=DEFAULT_NUM_ENVS, help="crawlers simulated at once"
    )
    a.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    return ap


def _forward(cmd: str, argv: list[str]) -> int:
    import importlib

    try:
        mod = importlib.import_module(FORWARDED[cmd])
    except ImportError as exc:  # train and evaluate import SB3 (the ceiling needs no extra)
        fail(f"{PROG} {cmd}", f"needs the train extra ({exc.name} is missing): pip install 'crawler_gym[train]'")
    mod.main(argv)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in FORWARDED:
        return _forward(argv[0], argv[1:])
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.cmd is None:
        ap.print_help()
        sys.exit(2)
    prog = f"{PROG} {args.cmd}"
    try:
        if args.cmd == "reproduce":
            _check_dt(args.dt)
        elif args.cmd == "render":
            _check_policy(args.policy)
    except ValueError as exc:
        fail(prog, str(exc))
    try:
        if args.cmd == "reproduce":
            reproduce(Path(args.out), dt=args.dt, progress=not args.no_progress)
        elif args.cmd == "render":
            _render(args)
        else:
            _all(args)
    except (zipfile.BadZipFile, ImportError) as exc:  # a file that is no SB3 model, a missing extra
        # A MissingExtraError's message already says what is missing and which extra installs it.
        fail(prog, str(exc) if getattr(exc, "extra", None) else f"{type(exc).__name__}: {exc}")
    except KeyboardInterrupt:
        sys.exit(130)
    return 0


if __name__ == "__main__":
    sys.exit(main())
