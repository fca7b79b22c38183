"""Which policy a recipe ships: the test measure on the fixed start-gap grid, and checkpoint selection on a
validation set of other gaps.

- :func:`grid_eval`: success on every start gap of ``protocol.GAP_GRID`` x step heights at the paper's friction, per
  height (Wilson 95 %) and the logistic 50 % height (profile-likelihood 95 %) over all episodes.
- :func:`select_checkpoint`: every checkpoint of one seed's chain of runs on ``protocol.validation_gaps()`` (drawn
  from the grid's range, off its points, so choosing on them does not choose on the test grid); the best is copied
  out as a run folder for :func:`grid_eval` to measure.

The command lines are ``python -m training.recipes grid`` and ``... select`` (``crawler_gym.training.recipes_cli``).
"""

from __future__ import annotations

import json
import pickle
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import yaml

from ..protocol import (
    DEFAULT_ENV_ID,
    GAP_GRID,
    PAPER_GROUND_FRICTION,
    PAPER_STEP_FRICTION,
    VALIDATION_GAPS,
    VALIDATION_SEED,
    validation_gaps,
)
from .recipes import RECIPE_SUMMARY_FILE
from .run_folder import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    MODEL_FILE,
    PROGRESS_FILE,
    SUMMARY_FILE,
    VECNORMALIZE_FILE,
    checkpoint_wall_time,
    find_checkpoints,
)

#: How a checkpoint is chosen on the validation episodes (recorded in the selection's summary).
SELECTION_RULE = "most successes, the later checkpoint on a tie"
#: Validation step heights [m] unless told otherwise: those of the 190 mm goal, where the recipe's checkpoints
#: differ (lower steps every checkpoint climbs, higher ones none).
VALIDATION_HEIGHTS: tuple[float, ...] = (0.185, 0.19, 0.195)


class CheckpointScore(TypedDict):
    """One checkpoint's validation score (``select_checkpoint``'s ``scores`` rows)."""

    run: str
    steps: int
    wall_time_s: float | None
    successes: int
    episodes: int
    successes_by_env: dict[str, int]


# ----------------------------------------------------------------------------------------------------- policies
def load_run_policy(run: Path, model_name: str = MODEL_FILE) -> tuple[Any, dict[str, Any]]:
    """The policy of a run folder (or shipped model folder) and its config: ``crawler_gym.policies.load_policy``
    reads the config's ``algo`` and ``frame_stack``."""
    from crawler_gym.policies import load_policy

    cfg = yaml.safe_load((run / CONFIG_FILE).read_text())
    return load_policy(run / model_name), cfg


def checkpoint_policy(cfg: Mapping[str, Any], zip_path: Path, vn_path: Path) -> Any:
    """The policy of one checkpoint (model zip and its VecNormalize statistics) of a run with config ``cfg``."""
    from crawler_gym.policies import SB3Policy

    from .config import algo_class

    model = algo_class(cfg.get("algo") or "PPO").load(str(zip_path), device="cpu")
    with open(vn_path, "rb") as fh:
        vn = pickle.load(fh)
    vn.training = False
    return SB3Policy(model, vn, frame_stack=cfg.get("frame_stack"))


def read_run_summary(run: Path) -> dict[str, Any]:
    """The run's recipe summary, else its training summary, else {}."""
    for name in (RECIPE_SUMMARY_FILE, SUMMARY_FILE):
        if (run / name).is_file():
            return json.loads((run / name).read_text())
    return {}


# --------------------------------------------------------------------------------------------------------- grid
def grid_eval(
    policy: Any,
    heights: np.ndarray,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    extra: dict[str, Any] | None = None,
    repeats: int = 1,
) -> dict[str, Any]:
    """Success on GAP_GRID x heights at the paper's friction: per height (Wilson 95 %) and the logistic 50 %
    height (profile-likelihood 95 %) over every episode. ``repeats`` > 1 runs the grid that many times (each
    episode its own reset seed: other sensor-noise / randomization draws), for randomized envs."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes
    from crawler_gym.evaluation.statistics import fit_height_50, wilson_interval

    scen = [
        Scenario(float(h), PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g), dict(extra or {}))
        for h in heights
        for _ in range(repeats)
        for g in GAP_GRID
    ]
    t0 = time.perf_counter()
    res = run_episodes(policy, scen, num_envs=len(scen), env_id=env_id, env_kwargs=env_kwargs, seed=seed)
    per_height = repeats * len(GAP_GRID)
    succ = res["success"].reshape(len(heights), per_height)
    rows = []
    for h, s in zip(heights, succ, strict=True):
        lo, hi = wilson_interval(int(s.sum()), s.size)
        outc = res["outcome"].reshape(len(heights), per_height)[list(heights).index(h)]
        rows.append(
            {
                "step_height_m": float(h),
                "episodes": int(s.size),
                "successes": int(s.sum()),
                "success_rate": float(s.mean()),
                "ci_low": lo,
                "ci_high": hi,
                "outcomes": {o: int((outc == o).sum()) for o in sorted(set(outc))},
            }
        )
    fit = fit_height_50(np.repeat(heights, per_height), res["success"])
    return {
        "rows": rows,
        "height_50": fit.to_dict(),
        "height_50_text": fit.describe(),
        "gaps_m": GAP_GRID.tolist(),
        "repeats": repeats,
        "eval_seed": seed,
        "step_friction": PAPER_STEP_FRICTION,
        "ground_friction": PAPER_GROUND_FRICTION,
        "env_id": env_id,
        "env_kwargs": env_kwargs or {},
        "eval_wall_s": time.perf_counter() - t0,
    }


def grid_report(
    run: Path,
    heights: np.ndarray,
    model: str = MODEL_FILE,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
    repeats: int = 1,
    label: str | None = None,
) -> dict[str, Any]:
    """:func:`grid_eval` of a run folder's policy, with what the run's summary says about it (label, algorithm,
    frame stack, seed, steps, wall time, the policy it started from)."""
    policy, cfg = load_run_policy(run, model)
    out = grid_eval(policy, heights, env_id=env_id, env_kwargs=env_kwargs, repeats=repeats)
    summ = read_run_summary(run)
    out.update(
        {
            "run": str(run),
            "model": model,
            "label": label or run.name,
            "algo": cfg.get("algo"),
            "frame_stack": cfg.get("frame_stack"),
            "seed": cfg.get("seed"),
            "num_timesteps": summ.get("num_timesteps"),
            "wall_time_s": summ.get("wall_time_s"),
            "init_from": summ.get("init_from"),
            "process_cpu_s": summ.get("process_cpu_s"),
        }
    )
    return out


# ------------------------------------------------------------------------------------------------------- select
def select_checkpoint(
    runs: Sequence[str | Path],
    out: str | Path,
    heights: Sequence[float],
    n_gaps: int = VALIDATION_GAPS,
    seed: int = VALIDATION_SEED,
    env_ids: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Model selection on a validation set: every checkpoint of ``runs`` (one seed's chain of stages) on
    ``heights`` x ``n_gaps`` validation start gaps at the paper's friction on each of ``env_ids`` (a randomized env
    draws its worlds from ``seed`` too, not from the grid's evaluation seed 0; several ids: the episodes of all
    count, e.g. a robust policy must also climb the world without noise). The best (:data:`SELECTION_RULE`) is
    copied into ``out`` as a run folder (model, statistics, config, a recipe summary whose steps and wall time are
    those of that checkpoint); returns that summary. ValueError if the runs have no checkpoint."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes

    heights = [float(h) for h in heights]
    gaps = validation_gaps(n_gaps, seed)
    scen = [Scenario(h, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g)) for h in heights for g in gaps]
    env_ids = list(env_ids or [DEFAULT_ENV_ID])
    scores: list[CheckpointScore] = []
    best: tuple[CheckpointScore, Path, Path, dict[str, Any], dict[str, Any]] | None = None
    for run in (Path(r) for r in runs):
        cfg = yaml.safe_load((run / CONFIG_FILE).read_text())
        # A run still training has no recipe summary yet (its selection then names no --init chain).
        rs = run / RECIPE_SUMMARY_FILE
        summ = json.loads(rs.read_text()) if rs.is_file() else {}
        prog = json.loads((run / CHECKPOINT_DIR / PROGRESS_FILE).read_text())
        for steps, zip_path, vn_path in find_checkpoints(run):
            pol = checkpoint_policy(cfg, zip_path, vn_path)
            per_env = {
                e: int(run_episodes(pol, scen, num_envs=len(scen), env_id=e, seed=seed)["success"].sum())
                for e in env_ids
            }
            k = sum(per_env.values())
            row: CheckpointScore = {
                "run": str(run),
                "steps": steps,
                "wall_time_s": checkpoint_wall_time(prog, steps),
                "successes": k,
                "episodes": len(scen) * len(env_ids),
                "successes_by_env": per_env,
            }
            scores.append(row)
            print(f"  {run.name} {steps:>9d} steps: {k}/{row['episodes']} {per_env}", flush=True)
            if best is None or k >= best[0]["successes"]:
                best = (row, zip_path, vn_path, cfg, summ)
    if best is None:
        raise ValueError("no checkpoints in the given runs")
    row, zip_path, vn_path, cfg, summ = best
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MODEL_FILE).write_bytes(zip_path.read_bytes())
    (out / VECNORMALIZE_FILE).write_bytes(vn_path.read_bytes())
    (out / CONFIG_FILE).write_text(yaml.safe_dump(cfg, sort_keys=False))
    sel = {
        "num_timesteps": row["steps"],
        "wall_time_s": row["wall_time_s"],
        "init_from": summ.get("init_from"),
        "config_file": summ.get("config_file"),
        "process_cpu_s": None,
        "selected_from": row,
        "validation": {
            "heights_m": heights,
            "gaps_m": gaps.tolist(),
            "seed": seed,
            "env_ids": env_ids,
            "rule": SELECTION_RULE,
        },
        "scores": scores,
    }
    (out / RECIPE_SUMMARY_FILE).write_text(json.dumps(sel, indent=1))
    return sel
