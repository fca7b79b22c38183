"""Throughput of CrawlerStairs-v0 and CrawlerTerrain-v0 beside CrawlerStep-v0 and MuJoCo's Hopper-v5, in one run.

    python benchmarks/bench_terrain_envs.py [--repeats 3] [--single-steps 3000] [--vec-steps 100] [--vec-sizes 256]

Same method as ``bench_env.py`` (uniform random actions drawn beforehand, resets at episode ends, median of
interleaved repeats): rows for the single env (``gym.make``) and the native vector env (``gym.make_vec``) of each
id; ``x Hopper`` is simulated seconds per wall second relative to Hopper-v5's (the terrain envs' target:
``make_vec(256)`` >= 20x). Random actions make short episodes, so resets (a new terrain packed per sub-env) weigh
more than in training.
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Callable

import crawler_gym  # noqa: F401  (registers the ids)
from crawler_gym.protocol import DEFAULT_NUM_ENVS

try:  # run as a script from the repository root or as a module
    from bench_env import single_runner, vector_runner
except ImportError:  # pragma: no cover
    from benchmarks.bench_env import single_runner, vector_runner

IDS = ("CrawlerStep-v0", "CrawlerStairs-v0", "CrawlerTerrain-v0")


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--single-steps", type=int, default=3000)
    ap.add_argument("--vec-steps", type=int, default=100)
    ap.add_argument("--vec-sizes", type=int, nargs="+", default=[DEFAULT_NUM_ENVS])
    args = ap.parse_args(argv)
    rows: dict[str, tuple[Callable[[], float], float, int]] = {}
    for env_id in IDS:
        run, dt, _ = single_runner(env_id, args.single_steps)
        rows[f"{env_id} gym.make"] = (run, dt, args.single_steps)
        for n in args.vec_sizes:
            run, dt, _ = vector_runner(n, args.vec_steps, env_id=env_id)
            rows[f"{env_id} make_vec({n})"] = (run, dt, args.vec_steps * n)
    try:
        run, dt, _ = single_runner("Hopper-v5", args.single_steps)
        rows["Hopper-v5 (MuJoCo)"] = (run, dt, args.single_steps)
    except Exception as exc:  # mujoco missing: no reference ratios
        print(f"Hopper-v5 unavailable ({type(exc).__name__}: {exc}); no reference ratios")
    times: dict[str, list[float]] = {name: [] for name in rows}
    for _ in range(args.repeats):
        for name, (run, _dt, _n) in rows.items():
            times[name].append(run())
    results = {}
    for name, (_, dt, n) in rows.items():
        sps = n / statistics.median(times[name])
        results[name] = {"env_steps_s": sps, "sim_s_per_wall_s": sps * dt}
    ref = results.get("Hopper-v5 (MuJoCo)", {}).get("sim_s_per_wall_s")
    print(f"median of {args.repeats} interleaved runs")
    print(f"{'env':34s} {'env-steps/s':>12s} {'sim-s/wall-s':>13s} {'x Hopper':>9s}")
    for name, r in results.items():
        r["x_hopper"] = r["sim_s_per_wall_s"] / ref if ref else float("nan")
        print(f"{name:34s} {r['env_steps_s']:12.0f} {r['sim_s_per_wall_s']:13.1f} {r['x_hopper']:9.2f}")
    return results


if __name__ == "__main__":
    main()
