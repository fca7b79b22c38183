"""Training throughput: env steps per wall second of PPO variants on CrawlerStep-v0, against plain SB3 in one run.

    python benchmarks/bench_training.py [--steps 400000] [--repeats 2] [--variants reference,envs256x64]
        [--side-by-side]

Each variant trains a fresh PPO (the default recipe's network, 64x64 tanh) in its own subprocess, so that thread
settings apply as a user's run would get them; after one warm-up update (JIT-compiled kernel, torch graphs) it
times ``learn(--steps)``. Variants run alternately, ``--repeats`` times each, and the table prints each one's
median env steps per second and its ratio to ``reference`` measured in the same minutes (a host's load moves both).

- ``reference``: plain SB3 as a user would set it up: ``CrawlerVecEnv`` (64 envs) -> ``VecMonitor`` ->
  ``VecNormalize``, PPO with 64 envs x 256 steps, batch 4096, 5 epochs, one torch and one numba thread.
- the others vary one thing each (rollout shape, threads, epochs per update), to show where the time goes; the
  recipes run ``reference``'s shape and threads.

``--side-by-side`` runs two copies of each variant at once (two seeds on a 2-core machine, the common case) and
prints their mean rate: the check that the thread choice does not collapse when the cores are shared.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from statistics import median

#: name -> (n_envs, n_steps, batch_size, n_epochs, environment variables, uses the stack's thread choice)
VARIANTS: dict[str, dict] = {
    "reference": {"n_envs": 64, "n_steps": 256, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "reference_2threads": {"n_envs": 64, "n_steps": 256, "batch_size": 4096, "n_epochs": 5, "numba": 2, "torch": 2},
    "envs256x64": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "envs256x64_2threads": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "numba": 2, "torch": 2},
    "envs1024x16": {"n_envs": 1024, "n_steps": 16, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "envs1024x16_2threads": {"n_envs": 1024, "n_steps": 16, "batch_size": 4096, "n_epochs": 5, "numba": 2, "torch": 2},
    "envs256x64_3epochs": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 3, "numba": 1, "torch": 1},
    "envs256x64_2epochs": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 2, "numba": 1, "torch": 1},
}

_CHILD = r"""
import json, sys, time
import torch
spec = json.loads(sys.argv[1])
torch.set_num_threads(spec["torch"])
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
from crawler_gym.sb3 import make_sb3_vec_env
venv = VecNormalize(VecMonitor(make_sb3_vec_env(spec["n_envs"], seed=0, max_episode_steps=1000,
                                                info_keys=("is_success",))), clip_obs=10.0)
model = PPO("MlpPolicy", venv, n_steps=spec["n_steps"], batch_size=spec["batch_size"], n_epochs=spec["n_epochs"],
            gamma=0.995, policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]},
            "activation_fn": torch.nn.Tanh}, device="cpu", seed=0, verbose=0)
rollout = spec["n_envs"] * spec["n_steps"]
model.learn(rollout)  # warm-up: one rollout and one update
t0 = time.perf_counter()
model.learn(spec["steps"], reset_num_timesteps=False)
wall = time.perf_counter() - t0
steps = model.num_timesteps - rollout
print(json.dumps({"steps": steps, "wall_s": wall, "steps_per_s": steps / wall}))
"""


def _start(name: str, steps: int) -> subprocess.Popen:
    spec = dict(VARIANTS[name], steps=steps)
    env = dict(os.environ, NUMBA_NUM_THREADS=str(spec["numba"]), OMP_NUM_THREADS=str(spec["torch"]))
    return subprocess.Popen(
        [sys.executable, "-c", _CHILD, json.dumps(spec)], env=env, stdout=subprocess.PIPE, text=True
    )


def _finish(proc: subprocess.Popen) -> float:
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"a benchmark child failed with exit status {proc.returncode}")
    return float(json.loads(out.strip().splitlines()[-1])["steps_per_s"])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=400_000, help="timed env steps per run (after the warm-up)")
    ap.add_argument("--repeats", type=int, default=2, help="runs of each variant (alternated)")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, from {', '.join(VARIANTS)}")
    ap.add_argument("--side-by-side", action="store_true", help="two copies of each variant at once")
    args = ap.parse_args(argv)
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = [n for n in names if n not in VARIANTS]
    if bad or "reference" not in names:
        ap.error(f"--variants must include reference and only names from {', '.join(VARIANTS)}, got {args.variants}")
    rates: dict[str, list[float]] = {n: [] for n in names}
    t0 = time.perf_counter()
    for r in range(args.repeats):
        for name in names:
            copies = 2 if args.side_by_side else 1
            procs = [_start(name, args.steps) for _ in range(copies)]
            vals = [_finish(p) for p in procs]
            rates[name].append(sum(vals) / copies)
            print(f"  repeat {r + 1} {name}: {rates[name][-1]:,.0f} env steps/s per run", file=sys.stderr, flush=True)
    ref = median(rates["reference"])
    mode = "two side by side, per run" if args.side_by_side else "alone"
    print(f"\nPPO on CrawlerStep-v0, {args.steps:,} timed steps a run, {args.repeats} repeats, {mode}")
    print(f"{'variant':24s} {'envs x steps':>13s} {'threads n/t':>11s} {'env steps/s':>12s} {'x reference':>11s}")
    for name in names:
        v = VARIANTS[name]
        med = median(rates[name])
        print(
            f"{name:24s} {v['n_envs']:>6d} x {v['n_steps']:<4d} {v['numba']:>5d}/{v['torch']:<5d} {med:>12,.0f} "
            f"{med / ref:>10.2f}x"
        )
    print(f"(wall {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
