"""Figures of the evaluation (matplotlib, Agg backend): success curves with Wilson bands, belt-speed profiles,
the robustness heat map and learning curves over seeds. The paper reproduction's figures are in
``crawler_gym.plotting``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _baseline_speed() -> float:
    from ..physics import DEFAULT_PARAMS

    return DEFAULT_PARAMS.baseline_speed


def _tip_deg() -> float:
    from ..envs.crawler_step import CrawlerStepConfig

    return CrawlerStepConfig().max_pitch_deg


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
    """Success rate against ``key`` per policy, with Wilson 95 % bands."""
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
        name = f"baseline (constant {_baseline_speed():g} m/s)" if label == "baseline" else label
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


def plot_profiles(traces: Sequence[tuple[str, Mapping[str, np.ndarray], bool]], height: float, path: Path) -> None:
    """Belt speed (commanded, actual) and pitch over time, one column per policy (shared axes)."""
    plt = _plt()
    tip = _tip_deg()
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
        name = f"baseline ({_baseline_speed():g} m/s)" if label == "baseline" else label
        a0.set_title(f"{name}: {'climbed' if ok else 'failed'} {height * 1e3:.0f} mm", fontsize=10)
        a1.plot(tr["time_s"], tr["pitch_deg"], color="tab:green", lw=1.4)
        a1.axhline(tip, color="tab:red", lw=0.8, ls=":", label=f"tip-over limit ({tip:g} deg)")
        a1.set_xlabel("time [s]")
        a1.grid(alpha=0.3)
        a1.set_xlim(0, tmax)
        a1.legend(fontsize=8, loc="upper right")
    axes[0, 0].set_ylabel("belt speed [m/s]")
    axes[1, 0].set_ylabel("pitch [deg] (nose up +)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_robustness(rows: Sequence[Mapping[str, Any]], path: Path, title: str = "") -> None:
    """Heat map of success (rows: perturbations, columns: policy x height), each cell annotated with the rate and
    its Wilson interval; a last column per perturbation with its constant-speed reference height."""
    plt = _plt()
    perts = list(dict.fromkeys(r["perturbation"] for r in rows))
    cols = list(dict.fromkeys((r["policy"], float(r["step_height_m"])) for r in rows))
    by = {(r["perturbation"], r["policy"], float(r["step_height_m"])): r for r in rows}
    grid = np.full((len(perts), len(cols)), np.nan)
    for i, p in enumerate(perts):
        for j, (pol, h) in enumerate(cols):
            r = by.get((p, pol, h))
            if r is not None:
                grid[i, j] = float(r["success_rate"])
    ref = {r["perturbation"]: r.get("reference_height_m") for r in rows}
    fig, ax = plt.subplots(figsize=(max(6.5, 2.6 + 1.25 * len(cols)), 1.4 + 0.6 * len(perts)), dpi=120)
    im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
    for i, p in enumerate(perts):
        for j, (pol, h) in enumerate(cols):
            r = by.get((p, pol, h))
            if r is None:
                continue
            rate, lo, hi = (100 * float(r[k]) for k in ("success_rate", "ci_low", "ci_high"))
            txt = f"{rate:.0f} %\n[{lo:.0f}-{hi:.0f}]"
            ax.text(j, i, txt, ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(cols)), [f"{pol}\n{h * 1e3:.1f} mm" for pol, h in cols], fontsize=7)
    ylabels = []
    for p in perts:
        rh = ref.get(p)
        rh_s = f"{float(rh) * 1e3:.0f} mm" if rh not in (None, "", "nan") and np.isfinite(float(rh)) else "none"
        ylabels.append(f"{p}\n(const.-speed ref. {rh_s})")
    ax.set_yticks(range(len(perts)), ylabels, fontsize=7)
    fig.colorbar(im, ax=ax, label="success rate", fraction=0.03)
    ax.set_title(title or "success under perturbations\n(Wilson 95 % CI in brackets)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_learning_curves(
    curves: Mapping[str, Sequence[Mapping[str, Sequence[float] | np.ndarray]]],
    path: Path,
    metric: str = "success",
    ylabel: str = "evaluation success rate",
) -> None:
    """Learning curves over seeds: ``curves[label]`` is one dict per seed with arrays ``env_steps``, ``wall_s``
    and ``metric``. Left: against env steps, right: against wall time; thin lines per seed, the thick line the
    interquartile mean over seeds on a common grid (linear interpolation; only where every seed has data)."""
    from .statistics import iqm

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=120, sharey=True)
    for c, (label, runs) in enumerate(curves.items()):
        color = f"C{c}"
        for ax, xkey in zip(axes, ("env_steps", "wall_s"), strict=True):
            xs = [np.asarray(r[xkey], dtype=float) for r in runs if len(r[xkey])]
            ys = [np.asarray(r[metric], dtype=float) for r in runs if len(r[xkey])]
            for x, y in zip(xs, ys, strict=True):
                ax.plot(x, y, color=color, lw=0.7, alpha=0.35)
            if xs:
                hi = min(x[-1] for x in xs)
                lo = max(x[0] for x in xs)
                if hi > lo:
                    g = np.linspace(lo, hi, 100)
                    m = np.array([iqm([np.interp(v, x, y) for x, y in zip(xs, ys, strict=True)]) for v in g])
                    ax.plot(g, m, color=color, lw=2.0, label=f"{label} (IQM of {len(xs)} seeds)")
    axes[0].set_xlabel("env steps")
    axes[1].set_xlabel("wall time [s]")
    axes[0].set_ylabel(ylabel)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
