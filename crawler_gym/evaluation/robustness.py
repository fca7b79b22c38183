"""Robustness suite: success at chosen step heights under each perturbation alone and all together, each
perturbed world with its own best constant-speed height as the reference.

    crawler-gym evaluate robustness --policy crawler_gym/models/ppo_crawler_step/model.zip \\
        [--heights 0.165,0.17,0.175] [--gaps 0.10:0.35:0.01] [--seeds 0,1] [--perturbations all] \\
        [--speeds 0.1:0.6:0.05] [--out results/robustness]

A perturbation is a world (``evaluation.worlds``: env kwargs and an optional evaluation-side action delay). For
every world:

- the policies meet every start gap of ``--gaps`` (a grid over the env's 0.10-0.35 m) at every ``--heights``
  value, once per ``--seeds`` entry (the seed drives the sensor noise and any randomization draws), at the
  paper's concrete step on tile; success with its Wilson 95 % interval;
- the constant-speed reference: for each speed of ``--speeds`` the highest step height climbed in >= 50 % of the
  same gap x seed grid (a batched bisection to ``--tolerance`` in 100-250 mm, all speeds at once; one seed
  where the world has no random draws, since a constant command ignores the sensors), and the best of them.

Outputs in ``--out``: ``robustness.csv`` (``ROBUSTNESS_COLUMNS``, one row per world x policy x height),
``reference.csv`` (``REFERENCE_COLUMNS``, one row per world x speed), ``robustness.json`` (settings, worlds,
both tables) and ``robustness.png`` (a heat map with the intervals and each world's reference height).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..cli_args import ArgumentParser, parse_list, parse_range, positive_int
from ..physics import DEFAULT_PARAMS
from ..protocol import DEFAULT_ENV_ID, DEFAULT_NUM_ENVS, PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION
from .runner import GAP_GRID_SPEC, NamedPolicy, Scenario, env_config, load_policies, progress_bar, run_episodes
from .sweeps import HEIGHT_COLUMNS, table_row, write_csv
from .worlds import Perturbation, control_steps, default_suite, has_random_draws, scaled_params, select

#: The name the training recipes import (``worlds.has_random_draws``).
_has_random_draws = has_random_draws
# The worlds live in .worlds; the suite's callers import their names from here too.
__all__ = [
    "DEFAULT_GAPS",
    "DEFAULT_HEIGHTS",
    "DEFAULT_SPEEDS",
    "REFERENCE_BRACKET",
    "REFERENCE_COLUMNS",
    "REFERENCE_TOLERANCE",
    "ROBUSTNESS_COLUMNS",
    "Perturbation",
    "build_parser",
    "constant_speed_reference",
    "control_steps",
    "default_suite",
    "format_table",
    "has_random_draws",
    "main",
    "run_suite",
    "scaled_params",
    "select",
]

ROBUSTNESS_COLUMNS = ("perturbation", *HEIGHT_COLUMNS, "reference_height_m", "reference_speed_m_s")
REFERENCE_COLUMNS = ("perturbation", "speed_m_s", "height_m", "episodes_per_height")
DEFAULT_HEIGHTS = (0.165, 0.170, 0.175)
DEFAULT_GAPS = GAP_GRID_SPEC
DEFAULT_SPEEDS = "0.1:0.6:0.05"
#: The ``LO:HI:STEP`` form of ``--heights`` in its error message.
HEIGHTS_RANGE_EXAMPLE = "0.165:0.175:0.005"
#: Bracket of the constant-speed reference search [m] and its resolution.
REFERENCE_BRACKET = (0.10, 0.25)
REFERENCE_TOLERANCE = 0.0025


# ---------------------------------------------------------------------------------------------- policies
class _SpeedPerScenario:
    """A constant belt speed per scenario (``bind_batch`` tells which scenario each sub-env runs)."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions = np.asarray(actions, dtype=np.float32)
        self._batch = self.actions[:1]

    def bind_batch(self, ids: np.ndarray) -> None:
        self._batch = self.actions[ids].reshape(-1, 1)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self._batch.copy(), state


def _delayed(policy: Any, steps: int) -> Any:
    if steps <= 0:
        return policy
    from ..policies import DelayedActionPolicy

    inner = DelayedActionPolicy(policy, steps)
    # The runner's hooks reach the wrapped policy (a planner plans from the env's state; its rollouts do not see
    # this delay, which acts outside the env).
    for hook in ("bind_batch", "bind_env", "set_active"):
        if hasattr(policy, hook):
            setattr(inner, hook, getattr(policy, hook))
    return inner


# -------------------------------------------------------------------------------------------------- suite
def _scenarios(heights: Sequence[float], gaps: np.ndarray, seeds: Sequence[int]) -> list[tuple[float, float, int]]:
    return [(float(h), float(g), int(s)) for h in heights for s in seeds for g in gaps]


def _run(
    policy,
    cells: list[tuple[float, float, int]],
    world: Perturbation,
    env_id: str,
    num_envs: int,
    step_friction,
    ground_friction,
    bar,
) -> np.ndarray:
    """Success of ``policy`` on (height, gap, seed) cells in ``world``; one runner call per seed (the seed is the
    vector env's reset seed, so each seed's episodes get their own noise and draws)."""
    success = np.zeros(len(cells), dtype=bool)
    kwargs = dict(world.env_kwargs)
    for seed in sorted({c[2] for c in cells}):
        idx = [i for i, c in enumerate(cells) if c[2] == seed]
        scen = [Scenario(cells[i][0], step_friction, ground_friction, cells[i][1]) for i in idx]
        pol = policy
        if isinstance(policy, _SpeedPerScenario):
            pol = _SpeedPerScenario(policy.actions[idx])
        res = run_episodes(
            _delayed(pol, world.action_delay_steps),
            scen,
            num_envs=num_envs,
            env_id=env_id,
            env_kwargs=kwargs,
            seed=1_000_003 * seed,
            progress=bar,
        )
        success[idx] = res["success"]
    return success


def constant_speed_reference(
    world: Perturbation,
    speeds: np.ndarray,
    gaps: np.ndarray,
    seeds: Sequence[int],
    env_id: str = DEFAULT_ENV_ID,
    num_envs: int = DEFAULT_NUM_ENVS,
    step_friction: tuple[float, float] = PAPER_STEP_FRICTION,
    ground_friction: tuple[float, float] = PAPER_GROUND_FRICTION,
    bracket: tuple[float, float] = REFERENCE_BRACKET,
    tolerance: float = REFERENCE_TOLERANCE,
    bar: Any = None,
) -> dict[float, float | None]:
    """For each constant speed [m/s]: the highest step height [m] climbed in at least half of the gap x seed
    grid, bisected to ``tolerance`` in ``bracket`` (None if even the bracket's low end fails; its high end if
    that is climbed). All speeds advance together, 3 heights each per round (the bracket shrinks 4-fold)."""
    cfg = env_config(env_id, world.env_kwargs)
    umax = cfg.params.motor.max_speed
    if not has_random_draws(world):
        # A constant command ignores the observations, and without randomization nothing else differs between
        # seeds: one seed gives the same episodes as all of them.
        seeds = list(seeds)[:1]
    lo = np.full(len(speeds), bracket[0])
    hi = np.full(len(speeds), bracket[1])
    n_cell = len(gaps) * len(seeds)

    def rates(ids: np.ndarray, hs: np.ndarray) -> np.ndarray:
        """Success rates (len(ids), m) of speeds ``ids`` at their heights ``hs`` (len(ids), m)."""
        cells, acts = [], []
        for i, row in zip(ids, hs, strict=True):
            cells += _scenarios(row, gaps, seeds)
            acts += [speeds[i] / umax] * (len(row) * n_cell)
        ok = _run(
            _SpeedPerScenario(np.array(acts)), cells, world, env_id, num_envs, step_friction, ground_friction, bar
        )
        return ok.reshape(len(ids), hs.shape[1], n_cell).mean(axis=2)

    every = np.arange(len(speeds))
    r = rates(every, np.stack([lo, hi], axis=1))
    result: dict[float, float | None] = {}
    open_ = np.ones(len(speeds), dtype=bool)
    for i, v in enumerate(speeds):
        if r[i, 0] < 0.5:
            result[float(v)], open_[i] = None, False
        elif r[i, 1] >= 0.5:
            result[float(v)], open_[i] = float(hi[i]), False
    while open_.any():
        ids = np.flatnonzero(open_)
        hs = np.stack([np.linspace(lo[i], hi[i], 5)[1:-1] for i in ids])
        rr = rates(ids, hs)
        for row, i in enumerate(ids.tolist()):
            # The first height (going up) below 50 % closes the bracket, as climb_threshold does.
            fail = np.flatnonzero(rr[row] < 0.5)
            j = int(fail[0]) if len(fail) else hs.shape[1]
            lo[i] = hs[row, j - 1] if j > 0 else lo[i]
            hi[i] = hs[row, j] if j < hs.shape[1] else hi[i]
            if hi[i] - lo[i] <= tolerance:
                open_[i] = False
    for i, v in enumerate(speeds):
        result.setdefault(float(v), float(np.round(lo[i], 6)))
    return result


def run_suite(
    policies: Sequence[NamedPolicy],
    worlds: Sequence[Perturbation],
    heights: Sequence[float],
    gaps: np.ndarray,
    seeds: Sequence[int],
    speeds: np.ndarray | None,
    env_id: str = DEFAULT_ENV_ID,
    num_envs: int = DEFAULT_NUM_ENVS,
    step_friction: tuple[float, float] = PAPER_STEP_FRICTION,
    ground_friction: tuple[float, float] = PAPER_GROUND_FRICTION,
    tolerance: float = REFERENCE_TOLERANCE,
    progress: bool = False,
    log=print,
) -> tuple[list[dict], list[dict]]:
    """(robustness rows, reference rows) of every world; ``speeds`` None: no reference search."""
    rows, refs = [], []
    cells = _scenarios(heights, gaps, seeds)
    n_cell = len(gaps) * len(seeds)
    for world in worlds:
        t0 = time.perf_counter()
        ref_h, ref_v = None, None
        if speeds is not None:
            with progress_bar(None, f"{world.name}: constant-speed reference", progress) as bar:
                per_speed = constant_speed_reference(
                    world,
                    speeds,
                    gaps,
                    seeds,
                    env_id,
                    num_envs,
                    step_friction,
                    ground_friction,
                    tolerance=tolerance,
                    bar=bar,
                )
            for v, h in per_speed.items():
                n_ref = len(gaps) * (len(seeds) if has_random_draws(world) else 1)
                refs.append({"perturbation": world.name, "speed_m_s": v, "height_m": h, "episodes_per_height": n_ref})
            climbed = {v: h for v, h in per_speed.items() if h is not None}
            if climbed:
                ref_v = max(climbed, key=lambda v: (climbed[v], -v))
                ref_h = climbed[ref_v]
        with progress_bar(len(cells) * len(policies), f"{world.name}: policies", progress) as bar:
            for pol in policies:
                ok = _run(pol.policy, cells, world, env_id, num_envs, step_friction, ground_friction, bar)
                for j, h in enumerate(heights):
                    row = table_row(pol.label, "step_height_m", float(h), ok[j * n_cell : (j + 1) * n_cell])
                    row.update(perturbation=world.name, reference_height_m=ref_h, reference_speed_m_s=ref_v)
                    rows.append(row)
        cells_txt = ", ".join(
            f"{r['policy']} {r['step_height_m'] * 1e3:.1f} mm {100 * r['success_rate']:.0f} %"
            for r in rows
            if r["perturbation"] == world.name
        )
        ref_txt = f"{ref_h * 1e3:.1f} mm at {ref_v:g} m/s" if ref_h is not None else "none climbs"
        log(f"  {world.name}: {cells_txt}; constant-speed reference {ref_txt} ({time.perf_counter() - t0:.0f} s)")
    return rows, refs


# ---------------------------------------------------------------------------------------------------- CLI
def build_parser() -> ArgumentParser:
    """The parser of ``crawler-gym evaluate robustness``."""
    ap = ArgumentParser(prog="crawler-gym evaluate robustness", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--policy",
        action="append",
        dest="policies",
        metavar="baseline|PATH",
        help="'baseline' (constant 0.12 m/s) or an SB3 model zip; repeatable (default: the shipped policy)",
    )
    ap.add_argument(
        "--heights",
        default=",".join(f"{h:g}" for h in DEFAULT_HEIGHTS),
        metavar="H1,H2,...|LO:HI:STEP",
        help="step heights [m] of the policy cells",
    )
    ap.add_argument("--gaps", default=DEFAULT_GAPS, metavar="LO:HI:STEP", help="start-gap grid [m]")
    ap.add_argument("--seeds", default="0,1", metavar="S1,S2,...", help="seeds (sensor noise, draws) per gap")
    ap.add_argument(
        "--perturbations",
        default="all",
        metavar="all|NAME,...",
        help=f"worlds to evaluate: {', '.join(p.name for p in default_suite())}",
    )
    ap.add_argument(
        "--speeds",
        default=DEFAULT_SPEEDS,
        metavar="LO:HI:STEP",
        help="constant belt speeds [m/s] of the reference search",
    )
    ap.add_argument("--tolerance", type=float, default=REFERENCE_TOLERANCE, help="reference height resolution [m]")
    ap.add_argument("--no-reference", action="store_true", help="skip the constant-speed reference search")
    ap.add_argument(
        "--num-envs", type=positive_int("--num-envs"), default=DEFAULT_NUM_ENVS, help="crawlers simulated at once"
    )
    ap.add_argument("--out", default="results/robustness", help="output folder")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars (tqdm) on stderr")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    import crawler_gym

    from ..envs.crawler_step import START_GAP_LIMITS, STEP_HEIGHT_LIMITS
    from ..policies import shipped_model
    from .plots import plot_robustness

    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        if ":" in args.heights:
            heights = parse_range(args.heights, "--heights", STEP_HEIGHT_LIMITS, example=HEIGHTS_RANGE_EXAMPLE).tolist()
        else:
            heights = parse_list(args.heights, "--heights")
            lo, hi = STEP_HEIGHT_LIMITS
            if not all(math.isfinite(h) and lo < h <= hi for h in heights):
                raise ValueError(f"--heights must be within ({lo:g}, {hi:g}] m, got {args.heights}")
        gaps = parse_range(args.gaps, "--gaps", START_GAP_LIMITS, low_open=False, example=DEFAULT_GAPS)
        seeds = parse_list(args.seeds, "--seeds", int)
        if len(set(seeds)) != len(seeds) or min(seeds) < 0:
            raise ValueError(f"--seeds must be distinct ints >= 0, got {args.seeds}")
        speeds = None
        if not args.no_reference:
            umax = DEFAULT_PARAMS.motor.max_speed
            speeds = parse_range(args.speeds, "--speeds", (0.0, umax), low_open=True, example=DEFAULT_SPEEDS)
        if not 1e-5 <= args.tolerance <= 0.05:
            raise ValueError(f"--tolerance must be in [1e-05, 0.05] m, got {args.tolerance}")
        worlds = select(default_suite(), args.perturbations)
    except ValueError as exc:
        ap.error(str(exc))
    specs = args.policies or [str(shipped_model())]
    try:
        policies = load_policies(specs)
    except (OSError, ValueError) as exc:
        ap.error(f"--policy: {exc}")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(
        f"robustness: {len(worlds)} worlds x {len(policies)} policies x {len(heights)} heights x {len(gaps)} gaps "
        f"x {len(seeds)} seeds" + ("" if speeds is None else f"; reference over {len(speeds)} constant speeds")
    )
    rows, refs = run_suite(
        policies,
        worlds,
        heights,
        gaps,
        seeds,
        speeds,
        num_envs=args.num_envs,
        tolerance=args.tolerance,
        progress=not args.no_progress,
    )
    write_csv(out / "robustness.csv", rows, ROBUSTNESS_COLUMNS)
    write_csv(out / "reference.csv", refs, REFERENCE_COLUMNS)
    title = f"success under perturbations\n({len(gaps)} gaps x {len(seeds)} seeds a cell; Wilson 95 % CI in brackets)"
    plot_robustness(rows, out / "robustness.png", title)
    summary = {
        "crawler_gym_version": crawler_gym.__version__,
        "settings": {
            "heights_m": heights,
            "gaps_m": gaps.tolist(),
            "seeds": seeds,
            "speeds_m_s": None if speeds is None else speeds.tolist(),
            "tolerance_m": args.tolerance,
            "step_friction": PAPER_STEP_FRICTION,
            "ground_friction": PAPER_GROUND_FRICTION,
            "policies": {p.label: p.source for p in policies},
        },
        "worlds": [w.to_dict() for w in worlds],
        "table": [{k: r[k] for k in ROBUSTNESS_COLUMNS} for r in rows],
        "reference": refs,
        "wall_time_s": time.perf_counter() - t0,
    }
    (out / "robustness.json").write_text(json.dumps(summary, indent=2))
    print(format_table(rows))
    print(f"written to {out}/ in {summary['wall_time_s']:.0f} s")
    return summary


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table: one line per world, a column per policy x height (rate and Wilson interval), the
    world's constant-speed reference last."""
    worlds = list(dict.fromkeys(r["perturbation"] for r in rows))
    cols = list(dict.fromkeys((r["policy"], float(r["step_height_m"])) for r in rows))
    by = {(r["perturbation"], r["policy"], float(r["step_height_m"])): r for r in rows}
    head = ["perturbation", *(f"{p} {h * 1e3:g} mm" for p, h in cols), "constant-speed reference"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for w in worlds:
        cells = []
        for p, h in cols:
            r = by.get((w, p, h))
            cells.append(
                ""
                if r is None
                else f"{100 * r['success_rate']:.0f} % ({100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f})"
            )
        any_row = next(r for r in rows if r["perturbation"] == w)
        rh, rv = any_row.get("reference_height_m"), any_row.get("reference_speed_m_s")
        cells.append("-" if rh is None else f"{rh * 1e3:.1f} mm at {rv:g} m/s")
        lines.append(f"| {w} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
