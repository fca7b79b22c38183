"""Ceilings: what the privileged planner (``crawler_gym.planning``) achieves on an env, episode by episode.

    crawler-gym ceiling --env CrawlerStep-v0 --step-height 0.18:0.21:0.0025 --out DIR
    crawler-gym ceiling --env CrawlerStairs-v0 --rise 0.15:0.21:0.01 --seeds 100 --out DIR
    crawler-gym ceiling --env CrawlerStepRandomized-v0 --step-height 0.175 --start-gaps random --seeds 256 --out DIR
    crawler-gym ceiling --env CrawlerTerrain-v0 --difficulty 0:1:0.25 --seeds 50 --out DIR

Episodes are the product of the swept values (``--step-height`` for the step envs, ``--rise`` for the stairs,
``--difficulty`` for the course), the start gaps (step envs: the protocol's 26-gap grid unless given; ``random``: the
episode's seed draws it, as for the terrain envs) and ``--seeds`` reset seeds (``seed``, ``seed + 1``, ...): episode
``j`` of every value and gap has the same seed, so a randomized crawler, a stair flight or a course layout is the same
at every value (common random numbers). The step envs run on the paper's frictions (concrete step, tile ground).
``--planner`` also takes any other policy spec (``baseline``, ``constant:<m/s>``, a model path): the same episodes
for the comparison rows of a ceiling table.

Writes ``DIR/ceiling.csv`` (one row per episode, ``CEILING_COLUMNS``), appended batch by batch, so a killed run
started again with the same arguments resumes where it stopped; ``DIR/ceiling_config.json`` (the settings; another
run's settings in the same folder are refused) and ``DIR/summary.json`` / ``summary.md`` (success per value with
95 % Wilson intervals, the 50 % value, the planner's cost: simulated candidate steps and wall time per planned
second). Progress goes to stderr.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ..cli_args import ArgumentParser, fail, parse_range, positive_int
from ..protocol import DEFAULT_ENV_ID, GAP_GRID, PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION
from .runner import OUTCOMES, progress_bar
from .statistics import height_at_rate, wilson_interval

PROG = "crawler-gym ceiling"
#: Columns of ``ceiling.csv``; ``value`` is the swept quantity (``value_name`` in the config: step_height, rise or
#: difficulty) and ``start_gap`` is NaN where the seed draws it.
CEILING_COLUMNS = ("env_id", "value_name", "value", "start_gap", "seed", "success", "outcome", "steps")
#: Episodes simulated at once: each brings ``samples`` candidate rows to the planner's batch.
CEILING_NUM_ENVS = 64
#: The swept reset option of each kind of env (the step task has no ``kind``).
SWEPT = {"step": "step_height", "stairs": "rise", "course": "difficulty"}


def _kind(config: Any) -> str:
    return str(getattr(config, "kind", "step"))


def episode_table(kind: str, values: Sequence[float], gaps: Sequence[float] | None, seeds: Sequence[int]) -> list:
    """The episodes ``(value, start_gap or nan, seed)`` in run order: value-major, then gap, then seed."""
    gap_list = [math.nan] if gaps is None else [float(g) for g in gaps]
    return [(float(v), g, int(s)) for v in values for g in gap_list for s in seeds]


def episode_options(kind: str, value: float, gap: float) -> dict[str, Any]:
    """The reset options of one episode: the swept value, the gap if fixed, the paper's frictions on the step."""
    opts: dict[str, Any] = {SWEPT[kind]: value}
    if not math.isnan(gap):
        opts["start_gap"] = gap
    if kind == "step":
        opts["step_friction"], opts["ground_friction"] = PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION
    return opts


def _read_done(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _key(value: float, gap: float, seed: int) -> tuple[str, str, int]:
    return (f"{value:.6g}", "nan" if math.isnan(gap) else f"{gap:.6g}", int(seed))


def run_ceiling(
    env_id: str,
    values: Sequence[float],
    gaps: Sequence[float] | None,
    seeds: Sequence[int],
    out: Path,
    planner_spec: str = "planner",
    num_envs: int = CEILING_NUM_ENVS,
    progress: bool = True,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the planner on every episode of ``episode_table`` and write ``out``'s files; returns the
    summary. Raises ``ValueError`` (one line) for settings that do not fit the env or the folder."""
    import gymnasium as gym

    import crawler_gym  # noqa: F401  (registers the ids)
    from crawler_gym.planning import PlannerConfig, PlannerPolicy

    from .terrain_sweeps import parse_policies

    is_planner = planner_spec == "planner" or planner_spec.startswith("planner:")
    planner_config = PlannerConfig.from_spec(planner_spec) if is_planner else None
    # Any other policy spec runs the same episodes (a comparison row): its model is loaded once, here.
    other = None if is_planner else parse_policies([planner_spec])[0].policy
    probe: Any = gym.make(env_id, **dict(env_kwargs or {}))
    config, dt = probe.unwrapped.config, float(probe.unwrapped.dt)
    probe.close()
    kind = _kind(config)
    if kind != "step" and gaps is not None and kind != "stairs":
        raise ValueError(f"--start-gaps: {env_id} (a course) has no start gap option")
    settings = {
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs or {}),
        "value_name": SWEPT[kind],
        "values": [float(v) for v in values],
        "start_gaps": None if gaps is None else [float(g) for g in gaps],
        "seeds": [int(s) for s in seeds],
        "planner": asdict(planner_config) if planner_config else None,
        "planner_spec": planner_config.spec() if planner_config else planner_spec,
    }
    out.mkdir(parents=True, exist_ok=True)
    config_path, csv_path = out / "ceiling_config.json", out / "ceiling.csv"
    if config_path.is_file():
        old = json.loads(config_path.read_text())
        if old != settings:
            raise ValueError(f"--out {out} holds a ceiling of other settings (ceiling_config.json); give another --out")
    elif csv_path.exists():
        raise ValueError(f"--out {out} holds a ceiling.csv without its ceiling_config.json; give another --out")
    else:
        config_path.write_text(json.dumps(settings, indent=2) + "\n")
    table = episode_table(kind, values, gaps, seeds)
    place = {_key(*e): j for j, e in enumerate(table)}
    done = {_key(float(r["value"]), float(r["start_gap"]), int(r["seed"])) for r in _read_done(csv_path)}
    todo = [e for e in table if _key(*e) not in done]
    cost_path = out / "planner_cost.json"
    cost = json.loads(cost_path.read_text()) if cost_path.is_file() and done else {"wall_s": 0.0, "steps": 0}
    cost.setdefault("rollout_steps", 0)
    batch = max(1, min(int(num_envs), len(todo) or 1))
    new_file = not csv_path.is_file()
    with csv_path.open("a", newline="") as f, progress_bar(len(table), "ceiling", progress) as bar:
        writer = csv.writer(f)
        if new_file:
            writer.writerow(CEILING_COLUMNS)
        bar.update(len(table) - len(todo))
        env: Any = gym.make_vec(env_id, num_envs=batch, **dict(env_kwargs or {})) if todo else None
        policy: Any = PlannerPolicy(planner_config) if planner_config else other
        try:
            for start in range(0, len(todo), batch):
                chunk = todo[start : start + batch]
                k = len(chunk)
                padded = chunk + [chunk[-1]] * (batch - k)  # idle rows repeat the last episode (not planned)
                opts = [episode_options(kind, v, g) for v, g, _ in padded]
                t0 = time.perf_counter()
                obs, _ = env.reset(seed=[s for _, _, s in padded], options=opts)
                if planner_config:
                    policy.bind_env(env)
                    # The key of an episode's planner stream: its place in the full table (not of resuming).
                    policy.bind_batch(np.array([place[_key(*e)] for e in padded]))
                outcome, steps = _run_batch(env, policy, obs, k)
                cost["wall_s"] += time.perf_counter() - t0
                cost["steps"] += int(steps.sum())
                cost["rollout_steps"] += int(policy.planner.rollout_steps) if planner_config else 0
                for (v, g, s), o, n in zip(chunk, outcome[:k], steps[:k], strict=True):
                    writer.writerow([env_id, SWEPT[kind], v, g, s, int(o == "success"), o, int(n)])
                f.flush()
                cost_path.write_text(json.dumps(cost) + "\n")
                bar.update(k)
        finally:
            if env is not None:
                env.close()
    rows = _read_done(csv_path)
    summary = summarize(rows, settings, cost, dt)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.md").write_text(format_summary(summary) + "\n")
    return summary


def _run_batch(env: Any, policy: Any, obs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Step ``env`` with ``policy`` until the first ``k`` sub-envs' episodes end; their outcomes and step counts."""
    n = env.num_envs
    outcome = np.full(n, "", dtype=object)
    outcome[k:] = "idle"
    steps = np.zeros(n, dtype=np.int64)
    starts = np.ones(n, dtype=bool)
    t = 0
    while (outcome == "").any():
        if hasattr(policy, "set_active"):
            policy.set_active(outcome == "")
        act, _ = policy.predict(obs, episode_start=starts, deterministic=True)
        starts[:] = False
        obs, _, term, trunc, infos = env.step(np.asarray(act, dtype=np.float32).reshape(n, 1))
        t += 1
        ended = (term | trunc) & (outcome == "")
        if ended.any():
            fi = infos["final_info"]
            for i in np.flatnonzero(ended):
                outcome[i] = (
                    "success"
                    if fi["is_success"][i]
                    else next((name for name in OUTCOMES[1:4] if name in fi and fi[name][i]), "time_limit")
                )
                steps[i] = t
    return outcome, steps


def summarize(rows: Sequence[dict[str, Any]], settings: dict[str, Any], cost: dict[str, Any], dt: float) -> dict:
    """Success per swept value (Wilson 95 %), the value where it falls through 50 %, and the planner's cost."""
    per_value = []
    for v in settings["values"]:
        got = [r for r in rows if math.isclose(float(r["value"]), v, abs_tol=1e-9)]
        k, n = sum(int(r["success"]) for r in got), len(got)
        lo, hi = wilson_interval(k, n) if n else (math.nan, math.nan)
        counts = {o: sum(r["outcome"] == o for r in got) for o in OUTCOMES}
        per_value.append(
            {
                "value": v,
                "episodes": n,
                "successes": k,
                "rate": k / n if n else math.nan,
                "ci_low": lo,
                "ci_high": hi,
                **counts,
            }
        )
    vals = np.array([p["value"] for p in per_value])
    rates = np.array([p["rate"] for p in per_value])
    ok = np.isfinite(rates)
    fifty = height_at_rate(vals[ok], rates[ok]) if ok.sum() >= 2 else None
    planned_s = cost["steps"] * dt
    return {
        "env_id": settings["env_id"],
        "value_name": settings["value_name"],
        "planner": settings["planner_spec"],
        "per_value": per_value,
        "value_at_50": fifty,
        "episodes": len(rows),
        "cost": {
            "wall_s": cost["wall_s"],
            "planned_s": planned_s,
            "wall_per_planned_s": cost["wall_s"] / planned_s if planned_s else math.nan,
            "rollout_steps": cost["rollout_steps"],
            "rollout_steps_per_control_step": cost["rollout_steps"] / cost["steps"] if cost["steps"] else math.nan,
        },
    }


def format_summary(summary: dict[str, Any]) -> str:
    """A Markdown table of ``summarize``'s result."""
    name = summary["value_name"]
    lines = [
        f"{summary['env_id']}, {summary['planner']}: success by {name}",
        "",
        f"| {name} | episodes | success | 95 % interval |",
        "|---|---|---|---|",
    ]
    for p in summary["per_value"]:
        lines.append(f"| {p['value']:g} | {p['episodes']} | {p['rate']:.1%} | {p['ci_low']:.1%}-{p['ci_high']:.1%} |")
    fifty = summary["value_at_50"]
    c = summary["cost"]
    planner_cost = (
        f"planner cost: {c['rollout_steps_per_control_step']:.0f} simulated candidate steps per control step, "
        f"{c['wall_per_planned_s']:.2f} s wall per planned second"
        if c["rollout_steps"]
        else f"{c['wall_per_planned_s']:.3f} s wall per simulated second"
    )
    lines += ["", f"50 % {name}: {'not crossed' if fifty is None else f'{fifty:.4g}'}; {planner_cost}"]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------------- CLI
def _values(tokens: Sequence[str], option: str, limits: tuple[float, float]) -> list[float]:
    out: list[float] = []
    for tok in tokens:
        if ":" in tok:
            out.extend(parse_range(tok, option, limits=limits, low_open=False).tolist())
        else:
            try:
                v = float(tok)
            except ValueError:
                raise ValueError(f"{option} takes numbers or LO:HI:STEP, got {tok!r}") from None
            if not (math.isfinite(v) and limits[0] <= v <= limits[1]):
                raise ValueError(f"{option} must be in [{limits[0]:g}, {limits[1]:g}], got {tok}")
            out.append(v)
    return out


def build_parser() -> ArgumentParser:
    p = ArgumentParser(
        prog=PROG,
        description="\n\n".join(__doc__.split("\n\n")[:2]).replace("``", ""),
    )
    p.add_argument("--env", default=DEFAULT_ENV_ID, help="registered env id")
    p.add_argument("--step-height", nargs="+", metavar="H", help="step heights [m] or LO:HI:STEP (step envs)")
    p.add_argument("--rise", nargs="+", metavar="R", help="stair rises [m] or LO:HI:STEP (stairs envs)")
    p.add_argument("--difficulty", nargs="+", metavar="D", help="course difficulties in [0, 1] or LO:HI:STEP")
    p.add_argument(
        "--start-gaps",
        nargs="+",
        metavar="G",
        help="start gaps [m], or 'random' (the seed draws it) (default: the protocol's 26-gap grid, 0.10-0.35 m, "
        "for the step envs; random for the terrain envs)",
    )
    p.add_argument("--seeds", type=positive_int("--seeds"), default=1, help="reset seeds per value and gap")
    p.add_argument("--seed", type=int, default=0, help="the first reset seed (>= 0)")
    p.add_argument(
        "--planner",
        default="planner",
        help="planner spec, e.g. planner:samples=64,prior=ppo_crawler_step (keys: crawler_gym.planning.PlannerConfig's "
        "fields); any other policy spec (baseline, constant:<m/s>, a model path) runs the same episodes for comparison",
    )
    p.add_argument("--num-envs", type=positive_int("--num-envs"), default=CEILING_NUM_ENVS, help="episodes at once")
    p.add_argument(
        "--env-kwargs",
        metavar="JSON",
        help="env constructor kwargs as a JSON object, e.g. '{\"privileged_obs\": true}' for a teacher policy",
    )
    p.add_argument("--out", type=Path, required=True, help="output folder (an unfinished run in it resumes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    return p


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    import gymnasium as gym

    import crawler_gym  # noqa: F401

    try:
        spec = gym.spec(args.env)
    except Exception:
        fail(PROG, f"--env: {args.env!r} is not a registered env id")
    env_kwargs: dict[str, Any] = {}
    if args.env_kwargs:
        try:
            env_kwargs = json.loads(args.env_kwargs)
        except json.JSONDecodeError as exc:
            fail(PROG, f"--env-kwargs must be a JSON object, e.g. '{{\"privileged_obs\": true}}': {exc}")
        if not isinstance(env_kwargs, dict):
            fail(PROG, f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    try:
        probe: Any = gym.make(spec.id, **env_kwargs)
    except (TypeError, ValueError) as exc:  # an unknown keyword argument or an out-of-range value
        fail(PROG, f"--env-kwargs: {exc}")
    try:
        kind = _kind(probe.unwrapped.config)
        probe.close()
    except Exception as exc:  # an env that is not a crawler env
        fail(PROG, f"--env: {args.env!r} is not a crawler_gym env ({exc})")
    given = {"step": args.step_height, "stairs": args.rise, "course": args.difficulty}
    option = {"step": "--step-height", "stairs": "--rise", "course": "--difficulty"}
    for other, tokens in given.items():
        if other != kind and tokens:
            fail(PROG, f"{option[other]} does not apply to {args.env} (it takes {option[kind]})")
    if not given[kind]:
        fail(PROG, f"{option[kind]} is required for {args.env}")
    limits = {"step": (0.0, 0.4), "stairs": (0.001, 0.5), "course": (0.0, 1.0)}[kind]
    if args.seed < 0:
        fail(PROG, f"--seed must be an int >= 0, got {args.seed}")
    try:
        values = _values(given[kind], option[kind], limits)
        if args.start_gaps in (None, ["random"]):
            gaps = list(GAP_GRID) if kind == "step" and args.start_gaps is None else None
        elif kind == "course":
            raise ValueError(f"--start-gaps does not apply to {args.env} (a course)")
        else:
            gaps = _values(args.start_gaps, "--start-gaps", (0.0, 1.0))
        seeds = list(range(args.seed, args.seed + args.seeds))
        summary = run_ceiling(
            spec.id,
            values,
            gaps,
            seeds,
            args.out,
            args.planner,
            args.num_envs,
            env_kwargs=env_kwargs,
            progress=not args.no_progress,
        )
    except (ValueError, FileNotFoundError) as exc:  # a bad value, or a policy spec naming no file
        fail(PROG, str(exc))
    print(format_summary(summary))
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
