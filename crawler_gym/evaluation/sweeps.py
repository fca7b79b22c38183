"""Success vs step height and vs step friction, the speed-profile episodes, CSV files and printed tables.

Every policy meets the same scenarios (common random numbers): the start gaps are drawn once per sweep from the
evaluated env's own ``start_gap_range``.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..physics.parameters import PAPER_FAILED_HEIGHT, PAPER_STATIC_LIMIT
from ..protocol import PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION
from .runner import (
    DEFAULT_ENV_ID,
    TRACE_KEYS,
    NamedPolicy,
    Scenario,
    env_config,
    progress_bar,
    run_episodes,
    start_gaps,
)
from .statistics import fit_height_50, wilson_interval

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
PROFILE_COLUMNS = ("policy", "step_height_m", "start_gap_m", *TRACE_KEYS)
#: The paper's concrete step on plastic tile (Table 2), as (mu_s, mu_d): the protocol's, under the names the
#: evaluation has always exported.
DEFAULT_STEP_FRICTION = PAPER_STEP_FRICTION
DEFAULT_GROUND_FRICTION = PAPER_GROUND_FRICTION


def table_row(label: str, key: str, value: float, succ: np.ndarray, extra: dict | None = None) -> dict[str, Any]:
    """One row of a success table: episodes, successes, rate and its Wilson 95 % interval."""
    k, n = int(np.sum(succ)), int(len(succ))
    lo, hi = wilson_interval(k, n)
    return {
        "policy": label,
        key: float(value),
        **(extra or {}),
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else float("nan"),
        "ci_low": lo,
        "ci_high": hi,
    }


def height_sweep(
    policies: list[NamedPolicy],
    heights: np.ndarray,
    episodes: int,
    step_friction,
    ground_friction,
    seed: int,
    num_envs: int,
    log: Callable[[str], None] = print,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: bool = False,
    gaps: np.ndarray | None = None,
) -> tuple[list[dict], list[dict]]:
    """Success vs step height: (table rows, episode rows). ``gaps``: a fixed start-gap grid [m] instead of
    ``episodes`` uniform draws from the env's range."""
    if gaps is None:
        gaps = start_gaps(episodes, seed, key=0, gap_range=env_config(env_id, env_kwargs).start_gap_range)
    episodes = len(gaps)
    scen = [Scenario(float(h), step_friction, ground_friction, float(g)) for h in heights for g in gaps]
    rows, ep_rows = [], []
    for pol in policies:
        t0 = time.perf_counter()
        with progress_bar(len(scen), f"{pol.label}: height sweep", progress) as bar:
            res = run_episodes(pol.policy, scen, num_envs=num_envs, env_id=env_id, env_kwargs=env_kwargs, progress=bar)
        for j, h in enumerate(heights):
            sl = slice(j * episodes, (j + 1) * episodes)
            rows.append(table_row(pol.label, "step_height_m", float(h), res["success"][sl]))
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
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    progress: bool = False,
    gaps: np.ndarray | None = None,
) -> list[dict]:
    """Success vs the step's dynamic friction (mu_s = 1.2 mu_d) at one step height (``gaps`` as in
    ``height_sweep``)."""
    from ..envs.crawler_step import MU_S_PER_MU_D

    if gaps is None:
        gaps = start_gaps(episodes, seed, key=1, gap_range=env_config(env_id, env_kwargs).start_gap_range)
    episodes = len(gaps)
    scen = [
        Scenario(height, (MU_S_PER_MU_D * float(m), float(m)), ground_friction, float(g)) for m in mu_d for g in gaps
    ]
    rows = []
    for pol in policies:
        with progress_bar(len(scen), f"{pol.label}: friction sweep", progress) as bar:
            res = run_episodes(pol.policy, scen, num_envs=num_envs, env_id=env_id, env_kwargs=env_kwargs, progress=bar)
        for j, m in enumerate(mu_d):
            sl = slice(j * episodes, (j + 1) * episodes)
            rows.append(
                table_row(
                    pol.label,
                    "step_mu_d",
                    float(m),
                    res["success"][sl],
                    {"step_mu_s": MU_S_PER_MU_D * float(m), "step_height_m": height},
                )
            )
    return [{k: r[k] for k in FRICTION_COLUMNS} for r in rows]


def height_50(ep_rows: Sequence[dict], label: str):
    """The logistic 50 %-success height (``statistics.Height50``) of policy ``label`` from its episode rows."""
    eps = [e for e in ep_rows if e["policy"] == label]
    return fit_height_50([e["step_height_m"] for e in eps], [bool(e["success"]) for e in eps])


def profile_height(rows: Sequence[dict], label: str) -> float:
    """The speed-profile height: the highest height above the paper's static limit where ``label`` succeeds in at
    least half the episodes, else the lowest height above it, else the paper's failed height (165 mm)."""
    above = [r for r in rows if r["policy"] == label and r["step_height_m"] > PAPER_STATIC_LIMIT]
    good = [r["step_height_m"] for r in above if r["success_rate"] >= 0.5]
    if good:
        return max(good)
    if above:
        return min(r["step_height_m"] for r in above)
    return PAPER_FAILED_HEIGHT


def speed_profiles(
    policies: list[NamedPolicy],
    rows: list[dict],
    ep_rows: list[dict],
    height: float | None,
    step_friction,
    ground_friction,
    out: Path,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
) -> dict | None:
    """One episode per policy at one height above 163 mm, the start gap of a climb by the learned policy; writes
    speed_profile.csv and .png and returns what they show."""
    from .plots import plot_profiles

    learned = next((p for p in policies if not p.is_baseline), None)
    lead = learned or policies[0]
    if height is None:
        height = profile_height(rows, lead.label)
    at_h = [e for e in ep_rows if e["policy"] == lead.label and abs(e["step_height_m"] - height) < 1e-9]
    wins = [e["start_gap_m"] for e in at_h if e["success"]]
    if wins:
        med = float(np.median(wins))
        gap = min(wins, key=lambda g: abs(g - med))
    elif at_h:
        gap = float(np.median([e["start_gap_m"] for e in at_h]))
    else:
        gap = float(np.mean(env_config(env_id, env_kwargs).start_gap_range))
    show = ([learned] if learned else []) + [p for p in policies if p.is_baseline][:1]
    if not show:
        show = [policies[0]]
    scen = Scenario(float(height), step_friction, ground_friction, float(gap))
    traces: list[tuple[str, dict[str, np.ndarray], bool]] = []
    csv_rows: list[dict[str, Any]] = []
    info: dict[str, Any] = {"step_height_m": float(height), "start_gap_m": float(gap), "policies": {}}
    for pol in show:
        res, tr = run_episodes(pol.policy, [scen], num_envs=1, record=0, env_id=env_id, env_kwargs=env_kwargs)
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
                    **{k: float(tr[k][i]) for k in TRACE_KEYS},
                }
            )
    write_csv(out / "speed_profile.csv", csv_rows, PROFILE_COLUMNS)
    plot_profiles(traces, float(height), out / "speed_profile.png")
    return info


# ------------------------------------------------------------------------------------------------------ files
def write_csv(path: Path, rows: Sequence[dict], columns: Sequence[str]) -> None:
    """Write ``rows`` (only ``columns``) atomically: a temporary file beside ``path``, then renamed over it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    os.replace(tmp, path)


def format_table(
    rows: Sequence[dict], labels: Sequence[str], key: str, header: str, scale: float = 1.0, fmt: str = "9.1f"
) -> str:
    """A printable table: one line per value of ``key`` (scaled), one column per policy (rate and successes)."""
    values = sorted({r[key] for r in rows})
    by = {(r["policy"], r[key]): r for r in rows}
    width = max(14, *(len(label) + 2 for label in labels))
    lines = [f"{header:>9} " + "".join(f"{label:>{width}}" for label in labels)]
    for v in values:
        cells = []
        for label in labels:
            r = by.get((label, v))
            cells.append(f"{r['success_rate'] * 100:5.1f} % ({r['successes']:>3d})".rjust(width) if r else " " * width)
        lines.append(f"{v * scale:{fmt}} " + "".join(cells))
    return "\n".join(lines)
