"""The evaluation of policies on the step, as one function every command calls: success vs step height (with
the 50 %-success height and its optional refinement), success vs step friction, the belt-speed profiles, and
the files and summary they make.

Every policy meets the same scenarios (common random numbers): for each step height, ``episodes`` start gaps
drawn uniformly from the evaluated env's ``start_gap_range`` with ``seed`` (or the fixed grid ``gaps``), at fixed
step and ground frictions (default the paper's concrete step on tile). Files written to ``out``:

    success_vs_height.csv / .png   policy, step_height_m, episodes, successes, success_rate, ci_low, ci_high
                                   (Wilson 95 % intervals), the paper's 163 mm static limit marked
    episodes.csv                   one row per episode: policy, step_height_m, start_gap_m, success, outcome, steps
    success_vs_friction.csv / .png success vs the step's mu_d (mu_s = 1.2 mu_d) at one height
    speed_profile.csv / .png       commanded and actual belt speed and pitch over time: one climb above 163 mm by
                                   the (first) learned policy beside the baseline's attempt at the same height
    summary.json                   each policy's 50 %-success height (logistic fit on every episode, with its 95 %
                                   profile-likelihood interval, or "not bracketed") and its tables, the settings
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..cli_args import parse_range
from ..physics.parameters import PAPER_FAILED_HEIGHT, PAPER_STATIC_LIMIT
from ..protocol import DEFAULT_ENV_ID, DEFAULT_EPISODES, DEFAULT_NUM_ENVS, PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION
from .runner import NamedPolicy
from .sweeps import (
    EPISODE_COLUMNS,
    FRICTION_COLUMNS,
    HEIGHT_COLUMNS,
    format_table,
    friction_sweep,
    height_50,
    height_sweep,
    speed_profiles,
    write_csv,
)

#: Step heights [m] of the height sweep (``LO:HI:STEP``, HI included): 5 mm steps around the paper's 160-165 mm.
DEFAULT_HEIGHTS = "0.10:0.22:0.005"
#: Step mu_d values of the friction sweep (mu_s = 1.2 mu_d).
DEFAULT_FRICTION_MU_D = "0.2:1.6:0.1"
#: Most refinement rounds (each adds 3 heights per unresolved policy).
MAX_REFINE = 10


def default_heights() -> np.ndarray:
    """The heights of :data:`DEFAULT_HEIGHTS` [m]."""
    return parse_range(DEFAULT_HEIGHTS, "--heights")


def default_friction_mu_d() -> np.ndarray:
    """The step mu_d values of :data:`DEFAULT_FRICTION_MU_D`."""
    return parse_range(DEFAULT_FRICTION_MU_D, "--friction-mu-d", low_open=False)


def refine_height_50(
    policies: Sequence[NamedPolicy],
    rows: list[dict],
    ep_rows: list[dict],
    rounds: int,
    episodes: int,
    step_friction: tuple[float, float],
    ground_friction: tuple[float, float],
    seed: int,
    num_envs: int,
    progress: bool,
    gaps: np.ndarray | None,
    env: Mapping[str, Any],
) -> tuple[list[dict], list[dict]]:
    """Up to ``rounds`` rounds: where a policy's 50 % fall lies inside one grid cell (``Height50.resolved``
    False), evaluate three more heights evenly inside its interval, with the same start gaps, and fit again.
    The fit cannot place a fall inside a cell, so only more heights there narrow it."""
    for _ in range(rounds):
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
            r2, e2 = height_sweep(
                [pol],
                np.array(new),
                episodes,
                step_friction,
                ground_friction,
                seed,
                num_envs,
                progress=progress,
                gaps=gaps,
                log=lambda _: None,
                **env,
            )
            rows, ep_rows, added = rows + r2, ep_rows + e2, True
        if not added:
            break
    order = {p.label: i for i, p in enumerate(policies)}
    rows = sorted(rows, key=lambda r: (order[r["policy"]], r["step_height_m"]))
    return rows, ep_rows


def evaluate_policies(
    policies: Sequence[NamedPolicy],
    heights: np.ndarray | None = None,
    out: str | Path = "results/evaluation",
    *,
    episodes: int = DEFAULT_EPISODES,
    gaps: np.ndarray | None = None,
    step_friction: tuple[float, float] = PAPER_STEP_FRICTION,
    ground_friction: tuple[float, float] = PAPER_GROUND_FRICTION,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    num_envs: int = DEFAULT_NUM_ENVS,
    refine: int = 0,
    sweep_friction: bool = True,
    friction_mu_d: np.ndarray | None = None,
    friction_height: float = PAPER_FAILED_HEIGHT,
    friction_episodes: int | None = None,
    profile: bool = True,
    profile_height: float | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Evaluate ``policies`` (see the module docstring) and write the files to ``out``; returns the summary (also
    written as summary.json).

    Args:
        policies: the policies (``runner.load_policies``).
        heights: step heights [m] (None: :data:`DEFAULT_HEIGHTS`).
        out: output folder (created).
        episodes: start gaps drawn per height and friction value (ignored with ``gaps``).
        gaps: a fixed start-gap grid [m] instead of ``episodes`` draws.
        step_friction, ground_friction: (mu_s, mu_d) of the step and the ground.
        env_id, env_kwargs: the evaluated env (validated by the caller).
        seed: seed of the start-gap draws.
        num_envs: crawlers simulated at once.
        refine: rounds of :func:`refine_height_50`.
        sweep_friction: run the friction sweep at ``friction_height`` over ``friction_mu_d`` (None: the
            default grid) with ``friction_episodes`` per value (None: ``episodes``).
        profile: run the speed-profile episodes at ``profile_height`` (None: ``sweeps.profile_height``).
        progress: tqdm bars on stderr.
        log: where the progress lines and tables go.
    """
    import crawler_gym

    from .plots import plot_success

    heights = default_heights() if heights is None else np.asarray(heights, dtype=float)
    if gaps is not None:
        episodes = len(gaps)
    env_kwargs = dict(env_kwargs or {})
    env: dict[str, Any] = {"env_id": env_id, "env_kwargs": env_kwargs}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log(
        f"success vs step height: {len(heights)} heights x {episodes} episodes, step friction "
        f"{step_friction}, ground friction {ground_friction}, {env_id}"
        + (f" {json.dumps(env_kwargs)}" if env_kwargs else "")
    )
    rows, ep_rows = height_sweep(
        list(policies),
        heights,
        episodes,
        step_friction,
        ground_friction,
        seed,
        num_envs,
        log=log,
        progress=progress,
        gaps=gaps,
        **env,
    )
    rows, ep_rows = refine_height_50(
        policies, rows, ep_rows, refine, episodes, step_friction, ground_friction, seed, num_envs, progress, gaps, env
    )
    write_csv(out / "success_vs_height.csv", rows, HEIGHT_COLUMNS)
    write_csv(out / "episodes.csv", ep_rows, EPISODE_COLUMNS)
    plot_success(
        rows,
        "step_height_m",
        out / "success_vs_height.png",
        "step height [mm]",
        f"success vs step height ({episodes} episodes each; step mu {step_friction[0]:g}/"
        f"{step_friction[1]:g}, ground mu {ground_friction[0]:g}/{ground_friction[1]:g})",
        xscale=1e3,
        vline=PAPER_STATIC_LIMIT,
        vlabel=f"paper's static limit ({PAPER_STATIC_LIMIT * 1e3:.0f} mm)",
    )
    labels = [p.label for p in policies]
    log(f"\nsuccess vs step height ({episodes} episodes per height):")
    log(format_table(rows, labels, "step_height_m", "step [mm]", scale=1e3, fmt="9.2f"))

    summary: dict[str, Any] = {
        "crawler_gym_version": crawler_gym.__version__,
        "paper_static_limit_m": PAPER_STATIC_LIMIT,
        "settings": {
            "heights": heights.tolist(),
            "episodes": episodes,
            "step_friction": step_friction,
            "ground_friction": ground_friction,
            "seed": seed,
            "num_envs": num_envs,
            "env_id": env_id,
            "env_kwargs": env_kwargs,
            "start_gap": "uniform over the evaluated env's start_gap_range, same draws for every policy"
            if gaps is None
            else {"grid_m": gaps.tolist()},
        },
        "policies": {},
    }
    log("\n50 %-success height (logistic fit on every episode, 95 % profile-likelihood interval):")
    for pol in policies:
        table = [{k: r[k] for k in HEIGHT_COLUMNS[1:]} for r in rows if r["policy"] == pol.label]
        h50 = height_50(ep_rows, pol.label)
        summary["policies"][pol.label] = {
            "source": pol.source,
            "height_50_m": h50.height_50_m,
            "height_50": h50.to_dict(),
            "table": table,
        }
        log(f"  {pol.label}: {h50.describe()}")

    if sweep_friction:
        mu_d = default_friction_mu_d() if friction_mu_d is None else friction_mu_d
        fe = len(gaps) if gaps is not None else friction_episodes or episodes
        log(f"\nsuccess vs step friction at {friction_height * 1e3:.0f} mm: {len(mu_d)} values x {fe} episodes")
        frows = friction_sweep(
            list(policies),
            mu_d,
            friction_height,
            fe,
            ground_friction,
            seed,
            num_envs,
            progress=progress,
            gaps=gaps,
            **env,
        )
        write_csv(out / "success_vs_friction.csv", frows, FRICTION_COLUMNS)
        plot_success(
            frows,
            "step_mu_d",
            out / "success_vs_friction.png",
            "step dynamic friction mu_d (mu_s = 1.2 mu_d)",
            f"success vs step friction at {friction_height * 1e3:.0f} mm ({fe} episodes each; ground mu "
            f"{ground_friction[0]:g}/{ground_friction[1]:g})",
            vline=PAPER_STEP_FRICTION[1],
            vlabel=f"paper's concrete step (mu_d = {PAPER_STEP_FRICTION[1]:g})",
        )
        log(format_table(frows, labels, "step_mu_d", "step mu_d", fmt="9.2f"))
        summary["friction_sweep"] = {"step_height_m": friction_height, "episodes": fe, "table": frows}

    if profile:
        prof = speed_profiles(list(policies), rows, ep_rows, profile_height, step_friction, ground_friction, out, **env)
        if prof is not None:
            summary["speed_profile"] = prof
    summary["wall_time_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    log(f"written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary
