"""Cost of domain randomization per env step: each env beside its randomized variant, in one run.

    python benchmarks/bench_randomization.py [--repeats 5] [--single-steps 3000] [--vec-steps 100] [--vec-size 256]

Pairs ``CrawlerStep-v0`` / ``CrawlerStepRandomized-v0``, ``CrawlerStairs-v0`` / ``CrawlerStairsRandomized-v0`` and
``CrawlerTerrain-v0`` / ``CrawlerTerrainRandomized-v0`` (the "everything together" ranges: per-episode
physics draws applied through ``set_crawler`` and each crawler's own rest pose, a 0-3 step latency queue,
per-component sensor noise), each as a single env (``gym.make``, resets at episode ends) and a native vector env
(``gym.make_vec``, autoresets), the same uniform random actions for both members of a pair, median of interleaved
repeats. Prints microseconds per env step (per sub-env step for the vector env) and the ratio randomized / plain.
The randomized physics is another physics (softer or stiffer contacts, another mass), so the ratio includes that
difference beside the bookkeeping (draws, queue, noise); random actions make short episodes, so resets weigh more
than in training.
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import crawler_gym  # noqa: F401  (registers the ids)
from crawler_gym.protocol import DEFAULT_NUM_ENVS

try:  # run as a script from the repository root or as a module
    from bench_env import single_runner, vector_runner
except ImportError:  # pragma: no cover
    from benchmarks.bench_env import single_runner, vector_runner

PAIRS = (
    ("CrawlerStep-v0", "CrawlerStepRandomized-v0"),
    ("CrawlerStairs-v0", "CrawlerStairsRandomized-v0"),
    ("CrawlerTerrain-v0", "CrawlerTerrainRandomized-v0"),
)


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--single-steps", type=int, default=3000)
    ap.add_argument("--vec-steps", type=int, default=100)
    ap.add_argument("--vec-size", type=int, default=DEFAULT_NUM_ENVS)
    args = ap.parse_args(argv)
    rows: dict[tuple[str, str], tuple[Callable[[], float], int]] = {}
    for pair in PAIRS:
        for env_id in pair:
            run, _, _ = single_runner(env_id, args.single_steps)
            rows[(env_id, "gym.make")] = (run, args.single_steps)
            run, _, _ = vector_runner(args.vec_size, args.vec_steps, env_id=env_id)
            rows[(env_id, f"make_vec({args.vec_size})")] = (run, args.vec_steps * args.vec_size)
    times: dict[tuple[str, str], list[float]] = {key: [] for key in rows}
    for _ in range(args.repeats):
        for key, (run, _n) in rows.items():
            times[key].append(run())
    us = {key: 1e6 * statistics.median(times[key]) / n for key, (_, n) in rows.items()}
    print(f"median of {args.repeats} interleaved runs; us per (sub-)env step")
    print(f"{'env':30s} {'mode':14s} {'plain':>9s} {'randomized':>11s} {'ratio':>7s} {'+us':>8s}")
    results = {}
    for plain, rand in PAIRS:
        for mode in ("gym.make", f"make_vec({args.vec_size})"):
            a, b = us[(plain, mode)], us[(rand, mode)]
            results[f"{plain} {mode}"] = {"plain_us": a, "randomized_us": b, "ratio": b / a}
            print(f"{plain:30s} {mode:14s} {a:9.1f} {b:11.1f} {b / a:7.3f} {b - a:8.1f}")
    return results


if __name__ == "__main__":
    gym.logger.min_level = 40  # no per-divergence warnings in the timing
    np.seterr(all="ignore")
    main()
