"""Training recipes as chains of stages: one stage is a ``train()`` run with an optional wall-clock budget,
optionally warm-started from another run's policy; a chain's totals add up every stage it was started from.

A stage's run folder is an ordinary ``training.train`` run folder (``crawler_gym.training.run_folder``) plus
``curve.json`` (every evaluation: steps, wall time, process CPU time, success) and ``recipe_summary.json`` (the
training summary with the budget, the policy it started from and the config file). ``init_from`` there names the
previous link of the chain, which :func:`chain_totals` follows.

A warm start loads the weights with ``weights.load_weights`` (re-exported here) and the VecNormalize statistics
(``callbacks.WarmStartCallback``). The command line is ``python -m training.recipes train``
(``crawler_gym.training.recipes_cli``). A whole chain written as one config (``stages:``, step budgets, selection,
resumable) is ``crawler_gym.training.stages`` (``crawler-gym train --config <recipe>``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .run_folder import SUMMARY_FILE
from .weights import init_model_path, load_weights

__all__ = ["CURVE_FILE", "RECIPE_SUMMARY_FILE", "chain_totals", "init_model_path", "load_weights", "train_stage"]

#: A stage's evaluations (a list of ``train(callbacks=...)`` records with ``cpu_s``), rewritten after each one.
CURVE_FILE = "curve.json"
#: A stage's training summary with the recipe's additions (``budget_minutes``, ``init_from``, ``config_file``, ...).
RECIPE_SUMMARY_FILE = "recipe_summary.json"


def chain_totals(init: str | Path | None) -> tuple[int, float]:
    """Env steps and wall seconds of the policy a run started from (``--init``) and of everything that policy was
    itself started from: each link's ``training_summary.json`` counts its own session, its ``recipe_summary.json``
    names the link before it."""
    steps, wall, seen = 0, 0.0, set()
    while init:
        link = Path(init)
        if link in seen or not (link / SUMMARY_FILE).is_file():
            break
        seen.add(link)
        src = json.loads((link / SUMMARY_FILE).read_text())
        steps, wall = steps + int(src["num_timesteps"]), wall + float(src["wall_time_s"])
        rec = link / RECIPE_SUMMARY_FILE
        init = json.loads(rec.read_text()).get("init_from") if rec.is_file() else None
    return steps, wall


def train_stage(
    config: str | Path,
    out: str | Path,
    minutes: float | None = None,
    seed: int | None = None,
    init: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    t0: float | None = None,
) -> dict[str, Any]:
    """One stage: ``train()`` of ``config`` (with dotted-key ``overrides`` and ``seed``) into ``out``, stopped
    after ``minutes`` of wall time counted from ``t0`` (default: now; None minutes: at ``total_timesteps``), warm
    started from ``init``'s weights and VecNormalize statistics if given. The run then ends evaluated and saved, as
    every ``training.train`` run; returns the recipe summary (also ``out/recipe_summary.json``)."""
    from .callbacks import WallClockBudget, WarmStartCallback
    from .config import load_config
    from .train import train

    t0 = time.perf_counter() if t0 is None else t0
    overrides = dict(overrides or {})
    if seed is not None:
        overrides["seed"] = seed
    cfg = load_config(config, overrides)
    out = Path(out)
    records: list[dict[str, Any]] = []

    def report(rec: dict[str, Any]) -> None:  # every evaluation: steps, wall time, success (the learning curve)
        rec["cpu_s"] = time.process_time()  # this process's CPU time: the budget a shared machine really gave
        records.append(rec)
        (out / CURVE_FILE).write_text(json.dumps(records, indent=1))
        print(
            f"eval {rec['num_timesteps']} steps {rec['wall_time_s'] / 60:.1f} min: success {rec['eval_success_rate']}",
            flush=True,
        )

    cbs: list[Any] = [report]
    if minutes is not None:
        cbs.append(WallClockBudget(minutes, t0))
    if init:
        cbs.append(WarmStartCallback(Path(init), log_std=cfg.get("warm_start_log_std")))
    summary = train(cfg, out, callbacks=cbs)
    summary["budget_minutes"] = minutes
    summary["process_cpu_s"] = time.process_time()
    summary["init_from"] = str(init) if init else None
    summary["config_file"] = str(config)
    (out / RECIPE_SUMMARY_FILE).write_text(json.dumps(summary, indent=2))
    return summary
