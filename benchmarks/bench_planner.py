"""The planner's cost: candidate control steps per second of its rollouts against the vector env's own control
steps per second at the same batch (the reference, measured in the same run), and wall time per planned second.

    python benchmarks/bench_planner.py [--episodes 8] [--spec planner] [--height 0.18]

The planner's rollouts step a copy of the env's task (``crawler_gym.planning.Rollouts``), so their rate should
be close to the env's: the ratio shows what the state copies and the scoring cost on top.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import crawler_gym  # noqa: F401
from crawler_gym.evaluation.runner import Scenario, run_episodes
from crawler_gym.planning import PlannerPolicy
from crawler_gym.protocol import GAP_GRID, PAPER_GROUND_FRICTION, PAPER_STEP_FRICTION
from crawler_gym.runtime import configure_threads, set_numba_threads


def env_rate(rows: int, steps: int = 200) -> float:
    """Control steps per second of ``gym.make_vec("CrawlerStep-v0", rows)`` under a constant command."""
    env = gym.make_vec("CrawlerStep-v0", num_envs=rows)
    env.reset(seed=0, options={"step_height": 0.18})
    act = np.full((rows, 1), 0.5, dtype=np.float32)
    env.step(act)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(act)
    rate = rows * steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=8, help="episodes planned at once (start gaps from the grid)")
    ap.add_argument("--spec", default="planner", help="planner spec")
    ap.add_argument("--height", type=float, default=0.18, help="step height [m]")
    args = ap.parse_args()
    configure_threads()
    set_numba_threads(1)
    pol = PlannerPolicy.from_spec(args.spec)
    gaps = GAP_GRID[np.linspace(0, len(GAP_GRID) - 1, args.episodes).round().astype(int)]
    scen = [Scenario(args.height, PAPER_STEP_FRICTION, PAPER_GROUND_FRICTION, float(g)) for g in gaps]
    t0 = time.perf_counter()
    res = run_episodes(pol, scen, num_envs=len(scen))
    wall = time.perf_counter() - t0
    assert pol.planner is not None
    planned_s = float(res["steps"].sum()) * 0.02
    rows = args.episodes * pol.config.samples
    reference = env_rate(rows)
    rollout = pol.planner.rollout_steps / wall
    print(f"{args.spec}: {args.episodes} episodes at {args.height * 1e3:.0f} mm, success {res['success'].mean():.0%}")
    print(f"  wall {wall:.1f} s for {planned_s:.1f} planned s: {wall / planned_s:.2f} s per planned second")
    print(f"  rollouts {rollout:,.0f} candidate steps/s; env.step at {rows} rows {reference:,.0f} steps/s")
    print(f"  ratio rollouts / env: {rollout / reference:.2f}")


if __name__ == "__main__":
    main()
