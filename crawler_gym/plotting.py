"""Figures of the paper reproduction (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .physics.simulate import Trajectory  # noqa: E402


def plot_trajectory(traj: Trajectory, path: str | Path, title: str | None = None) -> Path:
    """Front sprocket (blue), CG (green) and rear sprocket (red) paths with the step, as the paper's Figs. 13-14."""
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=120)
    x0 = traj.step_x
    ax.plot(traj.front_sprocket[:, 0] - x0, traj.front_sprocket[:, 1], color="tab:blue", label="front sprocket")
    ax.plot(traj.cog[:, 0] - x0, traj.cog[:, 1], color="tab:green", label="centre of gravity")
    ax.plot(traj.rear_sprocket[:, 0] - x0, traj.rear_sprocket[:, 1], color="tab:red", label="rear sprocket")
    xmin = min(traj.rear_sprocket[:, 0].min() - x0, -0.1) - 0.05
    xmax = max(traj.front_sprocket[:, 0].max() - x0, 0.1) + 0.05
    ax.fill(
        [xmin, 0, 0, xmax, xmax, xmin], [0, 0, traj.step_height, traj.step_height, -0.03, -0.03], color="0.85", zorder=0
    )
    ax.plot([xmin, 0, 0, xmax], [0, 0, traj.step_height, traj.step_height], color="0.3", lw=1)
    ax.set_xlabel("x relative to the step face [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal")
    ok = "climbed" if traj.climbed else "did not climb"
    ax.set_title(title or f"step {traj.step_height * 1e3:.0f} mm, belt {traj.speed:.2f} m/s: {ok}")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_paper_figures(trajs: list[Trajectory], path: str | Path, mark_every: float = 1.0) -> Path:
    """The paper's Figs. 13 and 14 side by side on the same axes (same x and z ranges and scale): the front
    sprocket, CG and rear sprocket paths of each run with time marks every ``mark_every`` seconds (dots on all
    three paths, the time written beside the CG's), the step drawn in each panel."""
    if not trajs:
        raise ValueError("plot_paper_figures needs at least one trajectory")
    if not mark_every > 0:
        raise ValueError(f"mark_every must be > 0 s, got {mark_every}")
    fig, axes = plt.subplots(
        1, len(trajs), figsize=(6.2 * len(trajs), 3.9), dpi=120, sharex=True, sharey=True, squeeze=False
    )
    axes = axes[0]
    xmin = min(min(t.rear_sprocket[:, 0].min() - t.step_x, -0.1) for t in trajs) - 0.05
    xmax = max(max(t.front_sprocket[:, 0].max() - t.step_x, 0.1) for t in trajs) + 0.05
    zmax = max(max(t.front_sprocket[:, 1].max(), t.cog[:, 1].max(), t.step_height) for t in trajs) + 0.06
    paths = (
        ("front_sprocket", "tab:blue", "front sprocket"),
        ("cog", "tab:green", "centre of gravity"),
        ("rear_sprocket", "tab:red", "rear sprocket"),
    )
    for ax, tr in zip(axes, trajs, strict=True):
        x0 = tr.step_x
        ax.fill(
            [xmin, 0, 0, xmax, xmax, xmin], [0, 0, tr.step_height, tr.step_height, -0.03, -0.03], color="0.85", zorder=0
        )
        ax.plot([xmin, 0, 0, xmax], [0, 0, tr.step_height, tr.step_height], color="0.3", lw=1)
        marks = np.flatnonzero(np.diff(np.floor(tr.t / mark_every + 1e-9), prepend=-1) > 0)  # first sample of each
        for attr, color, label in paths:
            pts = getattr(tr, attr)
            ax.plot(pts[:, 0] - x0, pts[:, 1], color=color, lw=1.3, label=label)
            ax.plot(pts[marks, 0] - x0, pts[marks, 1], "o", ms=2.8, color=color)
        for i in marks:
            ax.annotate(
                f"{tr.t[i]:.0f} s",
                (tr.cog[i, 0] - x0, tr.cog[i, 1]),
                textcoords="offset points",
                xytext=(0, 6),
                ha="center",
                fontsize=6.5,
                color="tab:green",
            )
        ok = "climbed" if tr.climbed else "did not climb"
        ct = f" at {tr.climb_time:.1f} s" if tr.climb_time else ""
        ax.set_title(f"step {tr.step_height * 1e3:.0f} mm, belt {tr.speed:.2f} m/s: {ok}{ct}", fontsize=10)
        ax.set_xlabel("x relative to the step face [m]")
        ax.set_aspect("equal")
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(-0.03, zmax)
        ax.grid(alpha=0.25)
    axes[0].set_ylabel("z [m]")
    axes[0].legend(loc="upper left", fontsize=7, title=f"dots: every {mark_every:g} s", title_fontsize=7)
    fig.suptitle(f"paper Figs. 13-14 on the same axes (constant belt speed; dots every {mark_every:g} s)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
