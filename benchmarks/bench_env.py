"""Throughput of CrawlerStep-v0 against MuJoCo's Hopper-v5, side by side.

    python benchmarks/bench_env.py [--repeats 5] [--single-steps 5000] [--vec-steps 200] [--vec-sizes 64 256]

Rows: ``gym.make("crawler_gym:CrawlerStep-v0")`` (the single env with its standard wrappers), the native vector
env from ``gym.make_vec`` at each size, and ``gym.make("Hopper-v5")`` (if mujoco is installed) as the reference.
All run uniform random actions drawn beforehand (so the sampler is not timed), reset at episode ends, and report
the median of ``--repeats`` timed runs (the runs of all rows are interleaved, so a busy machine slows them alike):

- env-steps/s: agent steps per wall-clock second (summed over sub-envs for the vector env),
- sim-s/wall-s: simulated seconds per wall-clock second (env-steps/s x control period),
- substeps/s: crawler physics substeps (of 1 ms) per wall-clock second,
- x Hopper: sim-s/wall-s relative to Hopper-v5's (targets: single >= 5, make_vec(256) >= 40).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)
from crawler_gym.protocol import DEFAULT_NUM_ENVS

ENV_ID = "crawler_gym:CrawlerStep-v0"
TARGETS = {"CrawlerStep-v0 (gym.make)": 5.0, f"make_vec({DEFAULT_NUM_ENVS})": 40.0}


def single_runner(env_id: str, steps: int, seed: int = 0) -> tuple[Callable[[], float], float, int]:
    """A timed run of ``steps`` random steps; returns (run -> seconds, control period [s], substeps per step)."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    space = env.action_space
    actions = np.random.default_rng(seed).uniform(space.low, space.high, (steps, *space.shape)).astype(space.dtype)
    unwrapped = env.unwrapped
    substeps = getattr(getattr(unwrapped, "config", None), "frame_skip", 0)

    def run() -> float:
        t0 = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return time.perf_counter() - t0

    run()  # warm-up (numba's compiled code, caches)
    return run, float(unwrapped.dt), substeps


def vector_runner(
    num_envs: int, steps: int, seed: int = 0, env_id: str = ENV_ID
) -> tuple[Callable[[], float], float, int]:
    """A timed run of ``steps`` random steps of ``gym.make_vec(env_id, num_envs)`` (it autoresets itself); returns
    (run -> seconds, control period [s], substeps per step)."""
    envs = gym.make_vec(env_id, num_envs=num_envs)
    envs.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, num_envs, 1)).astype(np.float32)

    def run() -> float:
        t0 = time.perf_counter()
        for a in actions:
            envs.step(a)  # autoresets itself
        return time.perf_counter() - t0

    run()
    return run, float(envs.dt), envs.config.frame_skip


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--single-steps", type=int, default=5000, help="steps per timed run of the single envs")
    ap.add_argument("--vec-steps", type=int, default=200, help="steps per timed run of the vector envs")
    ap.add_argument("--vec-sizes", type=int, nargs="+", default=[64, DEFAULT_NUM_ENVS])
    args = ap.parse_args(argv)

    rows: dict[str, tuple[Callable[[], float], float, int, int, int]] = {}  # run, dt, substeps, steps, envs
    run, dt, sub = single_runner(ENV_ID, args.single_steps)
    rows["CrawlerStep-v0 (gym.make)"] = (run, dt, sub, args.single_steps, 1)
    for n in args.vec_sizes:
        run, dt, sub = vector_runner(n, args.vec_steps)
        rows[f"make_vec({n})"] = (run, dt, sub, args.vec_steps, n)
    try:
        run, dt, _ = single_runner("Hopper-v5", args.single_steps)
        rows["Hopper-v5 (MuJoCo)"] = (run, dt, 0, args.single_steps, 1)
    except Exception as exc:  # mujoco missing: no reference row, no ratios
        print(f"Hopper-v5 unavailable ({type(exc).__name__}: {exc}); no reference ratios")

    times: dict[str, list[float]] = {name: [] for name in rows}
    for _ in range(args.repeats):
        for name, (run, *_rest) in rows.items():
            times[name].append(run())

    results: dict[str, dict[str, float]] = {}
    for name, (_, dt, sub, steps, envs) in rows.items():
        wall = statistics.median(times[name])
        sps = steps * envs / wall
        results[name] = {"env_steps_s": sps, "sim_s_per_wall_s": sps * dt, "substeps_s": sps * sub, "dt": dt}
    ref = results.get("Hopper-v5 (MuJoCo)", {}).get("sim_s_per_wall_s")

    print(
        f"median of {args.repeats} runs; control period: crawler {rows[next(iter(rows))][1] * 1e3:.0f} ms"
        + (f", Hopper {results['Hopper-v5 (MuJoCo)']['dt'] * 1e3:.0f} ms" if ref else "")
    )
    header = f"{'env':28s} {'env-steps/s':>12s} {'sim-s/wall-s':>13s} {'substeps/s':>12s} {'x Hopper':>9s}  target"
    print(header)
    print("-" * len(header))
    for name, r in results.items():
        ratio = r["sim_s_per_wall_s"] / ref if ref else float("nan")
        r["x_hopper"] = ratio
        target = TARGETS.get(name)
        mark = "" if target is None or not ref else (f">={target:g} " + ("ok" if ratio >= target else "MISS"))
        sub = f"{r['substeps_s']:12.3g}" if r["substeps_s"] else f"{'-':>12s}"
        print(f"{name:28s} {r['env_steps_s']:12.0f} {r['sim_s_per_wall_s']:13.1f} {sub} {ratio:9.2f}  {mark}")
    return results


if __name__ == "__main__":
    main()
