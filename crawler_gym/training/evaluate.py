"""Evaluate crawler_gym policies: success rate vs step height (and vs step friction), belt-speed profiles, the
robustness suite and multi-seed aggregates.

    crawler-gym evaluate --policy baseline --policy crawler_gym/models/ppo_crawler_step/model.zip \\
        [--heights 0.10:0.22:0.005] [--episodes 100] [--step-friction 1.44,1.2] [--ground-friction 0.6,0.5] \\
        [--env-id CrawlerStep-v0] [--env-kwargs '{"obs_noise": 0.01}'] [--out results/evaluation] [--seed 0]
    crawler-gym evaluate robustness --policy ... [--heights 0.165,0.175] (see crawler-gym evaluate robustness -h)
    crawler-gym evaluate seeds --group ppo=runs/s0,runs/s1,... (multi-seed IQM, see crawler-gym evaluate seeds -h)

(``python -m training.evaluate`` in a clone, ``python -m crawler_gym.training.evaluate`` anywhere: the same.)

``--refine N``: up to N rounds of three more heights inside a policy's 50 % interval where its success falls
within one grid cell (the fit cannot place the fall inside a cell; ``crawler-gym all`` uses 2).

Every policy meets the same scenarios (common random numbers): for each step height, ``--episodes`` start gaps
drawn uniformly from the evaluated env's ``start_gap_range`` with ``--seed``, at fixed step and ground frictions
(default the paper's concrete step (1.44, 1.2) on tile (0.6, 0.5)). Episodes run on the env's native vector env
(``gym.make_vec``), ``--num-envs`` at a time, with one batched ``predict`` per control step. Outputs in ``--out``:

    success_vs_height.csv / .png   policy, step_height_m, episodes, successes, success_rate, ci_low, ci_high
                                   (Wilson 95 % intervals), the paper's 163 mm static limit marked
    episodes.csv                   one row per episode: policy, step_height_m, start_gap_m, success, outcome, steps
    success_vs_friction.csv / .png success vs the step's mu_d (mu_s = 1.2 mu_d) at one height (--friction-height)
    speed_profile.csv / .png       commanded and actual belt speed and pitch over time: one climb above 163 mm by
                                   the (first) learned policy beside the baseline's attempt at the same height
    summary.json                   each policy's 50 %-success height (logistic fit on every episode, with its 95 %
                                   profile-likelihood interval, or "not bracketed") and its tables, the settings

The code lives in ``crawler_gym.evaluation`` (runner, statistics, sweeps, robustness, plots); this module is its
command line.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from crawler_gym.cli_args import ArgumentParser, positive_int
from crawler_gym.evaluation.runner import DEFAULT_ENV_ID, NamedPolicy, Scenario, load_policies, run_episodes, start_gaps
from crawler_gym.evaluation.statistics import fit_height_50, height_at_rate, wilson_interval
from crawler_gym.evaluation.sweeps import (
    DEFAULT_GROUND_FRICTION,
    DEFAULT_STEP_FRICTION,
    EPISODE_COLUMNS,
    FRICTION_COLUMNS,
    HEIGHT_COLUMNS,
    PROFILE_COLUMNS,
    format_table,
    friction_sweep,
    height_sweep,
    speed_profiles,
    write_csv,
)
from crawler_gym.physics.parameters import PAPER_FAILED_HEIGHT, PAPER_STATIC_LIMIT

__all__ = [
    "DEFAULT_ENV_ID", "DEFAULT_GROUND_FRICTION", "DEFAULT_STEP_FRICTION", "EPISODE_COLUMNS", "FRICTION_COLUMNS",
    "HEIGHT_COLUMNS", "PAPER_STATIC_LIMIT", "PROFILE_COLUMNS", "NamedPolicy", "Scenario", "fit_height_50",
    "height_at_rate", "load_policies", "main", "parse_env_kwargs", "parse_friction", "parse_heights", "parse_range",
    "run_episodes", "start_gaps", "wilson_interval",
]  # fmt: skip

DEFAULT_HEIGHTS = "0.10:0.22:0.005"
DEFAULT_FRICTION_MU_D = "0.2:1.6:0.1"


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


def parse_env_kwargs(env_id: str, text: str | None) -> dict[str, Any]:
    """``--env-kwargs`` (a JSON object) checked by building the env once: a typo or an out-of-range value is a
    one-line ``ValueError`` (the env's own message)."""
    import gymnasium as gym

    import crawler_gym  # noqa: F401

    kwargs: dict[str, Any] = {}
    if text:
        try:
            kwargs = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--env-kwargs must be a JSON object, e.g. '{{\"obs_noise\": 0.01}}': {exc}") from None
        if not isinstance(kwargs, dict):
            raise ValueError(f"--env-kwargs must be a JSON object, got {text!r}")
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as exc:
        raise ValueError(f"--env-id: {exc}") from None
    not_ours = f"--env-id {env_id} is not a crawler_gym step env (needs a native vector env and a step config)"
    if spec.vector_entry_point is None:
        raise ValueError(not_ours)
    from crawler_gym.evaluation.runner import env_config

    try:
        cfg = env_config(env_id, kwargs)
    except (TypeError, ValueError) as exc:  # an unknown keyword argument or an out-of-range value
        raise ValueError(f"--env-kwargs: {exc}") from None
    except AttributeError:
        raise ValueError(not_ours) from None
    if not hasattr(cfg, "start_gap_range"):
        raise ValueError(not_ours)
    return kwargs


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(
        prog="crawler-gym evaluate",
        description=__doc__.split("\n\n")[0]
        + "\n\nSubcommands: 'robustness' and 'seeds' (crawler-gym evaluate robustness -h, ... seeds -h).",
    )
    ap.add_argument(
        "--policy",
        action="append",
        dest="policies",
        metavar="baseline|PATH",
        help="'baseline' (constant 0.12 m/s) or an SB3 model zip (vecnormalize.pkl beside it); repeatable "
        "(default: baseline)",
    )
    ap.add_argument("--heights", default=DEFAULT_HEIGHTS, metavar="LO:HI:STEP", help="step heights [m], HI included")
    ap.add_argument(
        "--episodes",
        type=positive_int("--episodes"),
        default=100,
        help="episodes (start gaps drawn uniformly from the env's range) per height and friction value",
    )
    ap.add_argument(
        "--gaps",
        metavar="LO:HI:STEP",
        help="a start-gap grid [m] instead of --episodes random gaps (e.g. 0.10:0.35:0.01, 26 gaps)",
    )
    ap.add_argument("--step-friction", default="{:g},{:g}".format(*DEFAULT_STEP_FRICTION), metavar="MU_S,MU_D",
                    help="step friction [-] (Table 2: concrete)")  # fmt: skip
    ap.add_argument("--ground-friction", default="{:g},{:g}".format(*DEFAULT_GROUND_FRICTION), metavar="MU_S,MU_D",
                    help="ground friction [-] (Table 2: plastic tile)")  # fmt: skip
    ap.add_argument("--env-id", default=DEFAULT_ENV_ID, help="registered env id (with a native vector env)")
    ap.add_argument("--env-kwargs", metavar="JSON", help="env constructor kwargs as a JSON object")
    ap.add_argument("--out", default="results/evaluation", help="output folder")
    ap.add_argument("--seed", type=int, default=0, help="seed of the start-gap draws")
    ap.add_argument("--num-envs", type=positive_int("--num-envs"), default=256, help="crawlers simulated at once")
    ap.add_argument("--friction-height", type=float, default=PAPER_FAILED_HEIGHT,
                    help="step height of the friction sweep [m] (the paper's failed height)")  # fmt: skip
    ap.add_argument(
        "--friction-mu-d",
        default=DEFAULT_FRICTION_MU_D,
        metavar="LO:HI:STEP",
        help="step mu_d values of the friction sweep [-] (mu_s = 1.2 mu_d)",
    )
    ap.add_argument("--friction-episodes", type=positive_int("--friction-episodes"),
                    help="episodes per friction value (default: --episodes)")  # fmt: skip
    ap.add_argument(
        "--profile-height",
        type=float,
        help="step height of the speed-profile plot [m] (default: the highest height above 163 mm "
        "where the learned policy succeeds in at least half the episodes)",
    )
    ap.add_argument(
        "--refine",
        type=int,
        default=0,
        metavar="ROUNDS",
        help="rounds of 3 extra heights inside the 50 %% interval where the fall lies within one grid cell",
    )
    ap.add_argument("--no-friction-sweep", action="store_true", help="skip the friction sweep")
    ap.add_argument("--no-profile", action="store_true", help="skip the speed-profile episodes")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (tqdm) on stderr")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """The command line (see the module docstring); ``argv[0] == "robustness"`` runs the robustness suite.
    Returns the summary (also written as summary.json)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "robustness":
        from crawler_gym.evaluation import robustness

        return robustness.main(argv[1:])
    if argv and argv[0] == "seeds":
        from crawler_gym.evaluation import seeds

        return seeds.main(argv[1:])
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        heights = parse_heights(args.heights)
        step_friction = parse_friction(args.step_friction, "--step-friction")
        ground_friction = parse_friction(args.ground_friction, "--ground-friction")
        mu_d = None
        if not args.no_friction_sweep:
            from crawler_gym.envs.crawler_step import MU_D_LIMITS

            mu_d = parse_range(args.friction_mu_d, "--friction-mu-d", MU_D_LIMITS, low_open=False)
            lo, hi = _valid_height_range()
            if not lo < args.friction_height <= hi:
                raise ValueError(f"--friction-height must be within ({lo:g}, {hi:g}] m, got {args.friction_height}")
        if not 0 <= args.refine <= 10:
            raise ValueError(f"--refine must be an int in [0, 10], got {args.refine}")
        if args.profile_height is not None and not 0 < args.profile_height <= _valid_height_range()[1]:
            raise ValueError(
                f"--profile-height must be within (0, {_valid_height_range()[1]:g}] m, got {args.profile_height}"
            )
        env_kwargs = parse_env_kwargs(args.env_id, args.env_kwargs)
        gaps = None
        if args.gaps is not None:
            from crawler_gym.envs.crawler_step import START_GAP_LIMITS

            gaps = parse_range(args.gaps, "--gaps", START_GAP_LIMITS, low_open=False)
            args.episodes = len(gaps)
    except ValueError as exc:
        ap.error(str(exc))
    try:
        policies = load_policies(args.policies or ["baseline"])
    except (OSError, ValueError) as exc:
        ap.error(f"--policy: {exc}")
    return run(args, policies, heights, step_friction, ground_friction, mu_d, env_kwargs, gaps)


def refine_height_50(args, policies, rows, ep_rows, step_friction, ground_friction, progress, gaps, env):
    """``--refine`` rounds: where a policy's 50 % fall lies inside one grid cell (``Height50.resolved`` False),
    evaluate three more heights evenly inside its interval, with the same start gaps, and fit again."""
    from crawler_gym.evaluation.sweeps import height_50

    for _ in range(args.refine):
        added = False
        for pol in policies:
            fit = height_50(ep_rows, pol.label)
            if fit.resolved or not fit.bracketed:
                continue
            have = {round(r["step_height_m"], 9) for r in rows if r["policy"] == pol.label}
            new = [h for h in np.round(np.linspace(fit.ci_low_m, fit.ci_high_m, 5)[1:-1], 6) if round(h, 9) not in have]
            if not new:
                continue
            print(f"  {pol.label}: refining the 50 % height at {', '.join(f'{h * 1e3:.2f}' for h in new)} mm")
            r2, e2 = height_sweep([pol], np.array(new), args.episodes, step_friction, ground_friction, args.seed,
                                  args.num_envs, progress=progress, gaps=gaps, log=lambda _: None, **env)  # fmt: skip
            rows, ep_rows, added = rows + r2, ep_rows + e2, True
        if not added:
            break
    order = {p.label: i for i, p in enumerate(policies)}
    rows = sorted(rows, key=lambda r: (order[r["policy"]], r["step_height_m"]))
    return rows, ep_rows


def run(args, policies, heights, step_friction, ground_friction, mu_d, env_kwargs, gaps=None) -> dict[str, Any]:
    import crawler_gym

    env = {"env_id": args.env_id, "env_kwargs": env_kwargs}
    progress = not args.no_progress
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(
        f"success vs step height: {len(heights)} heights x {args.episodes} episodes, step friction "
        f"{step_friction}, ground friction {ground_friction}, {args.env_id}"
        + (f" {json.dumps(env_kwargs)}" if env_kwargs else "")
    )
    rows, ep_rows = height_sweep(policies, heights, args.episodes, step_friction, ground_friction, args.seed,
                                 args.num_envs, progress=progress, gaps=gaps, **env)  # fmt: skip
    rows, ep_rows = refine_height_50(args, policies, rows, ep_rows, step_friction, ground_friction, progress, gaps,
                                     env)  # fmt: skip
    write_csv(out / "success_vs_height.csv", rows, HEIGHT_COLUMNS)
    write_csv(out / "episodes.csv", ep_rows, EPISODE_COLUMNS)
    from crawler_gym.evaluation.plots import plot_success

    plot_success(
        rows,
        "step_height_m",
        out / "success_vs_height.png",
        "step height [mm]",
        f"success vs step height ({args.episodes} episodes each; step mu {step_friction[0]:g}/"
        f"{step_friction[1]:g}, ground mu {ground_friction[0]:g}/{ground_friction[1]:g})",
        xscale=1e3,
        vline=PAPER_STATIC_LIMIT,
        vlabel=f"paper's static limit ({PAPER_STATIC_LIMIT * 1e3:.0f} mm)",
    )
    labels = [p.label for p in policies]
    print(f"\nsuccess vs step height ({args.episodes} episodes per height):")
    print(format_table(rows, labels, "step_height_m", "step [mm]", scale=1e3, fmt="9.2f"))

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
            "env_id": args.env_id,
            "env_kwargs": env_kwargs,
            "start_gap": "uniform over the evaluated env's start_gap_range, same draws for every policy"
            if gaps is None
            else {"grid_m": gaps.tolist()},
        },
        "policies": {},
    }
    from crawler_gym.evaluation.sweeps import height_50

    print("\n50 %-success height (logistic fit on every episode, 95 % profile-likelihood interval):")
    for pol in policies:
        table = [{k: r[k] for k in HEIGHT_COLUMNS[1:]} for r in rows if r["policy"] == pol.label]
        h50 = height_50(ep_rows, pol.label)
        summary["policies"][pol.label] = {
            "source": pol.source,
            "height_50_m": h50.height_50_m,
            "height_50": h50.to_dict(),
            "table": table,
        }
        print(f"  {pol.label}: {h50.describe()}")

    if mu_d is not None:
        fe = len(gaps) if gaps is not None else args.friction_episodes or args.episodes
        print(f"\nsuccess vs step friction at {args.friction_height * 1e3:.0f} mm: {len(mu_d)} values x {fe} episodes")
        frows = friction_sweep(policies, mu_d, args.friction_height, fe, ground_friction, args.seed, args.num_envs,
                               progress=progress, gaps=gaps, **env)  # fmt: skip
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
        print(format_table(frows, labels, "step_mu_d", "step mu_d", fmt="9.2f"))
        summary["friction_sweep"] = {"step_height_m": args.friction_height, "episodes": fe, "table": frows}

    if not args.no_profile:
        prof = speed_profiles(policies, rows, ep_rows, args.profile_height, step_friction, ground_friction, out,
                              **env)  # fmt: skip
        if prof is not None:
            summary["speed_profile"] = prof
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
