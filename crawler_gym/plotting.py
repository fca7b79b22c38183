"""Figures of the paper reproduction (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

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
    ax.fill([xmin, 0, 0, xmax, xmax, xmin], [0, 0, traj.step_height, traj.step_height, -0.03, -0.03],
            color="0.85", zorder=0)  # fmt: skip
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
