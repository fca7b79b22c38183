"""Thread choice of ``crawler-gym train``: wall time alone and two side by side, against ``NUMBA_NUM_THREADS=1``.

    python benchmarks/bench_threads.py [--steps 250000] [--repeats 3] [--config configs/ppo.yaml]

After one untimed warm-up run, each repeat runs, in alternation, the default command, the same command with
``NUMBA_NUM_THREADS=1`` and with two numba threads (``--set numba_threads=2``): once alone, then two at a time (two
seeds on a 2-core machine, the common case). It prints each setting's median wall time and the ratios the training stack
promises: two default runs side by side within 1/0.85 of the one-thread pair (no collapse), and a default run alone no
slower than one with one thread.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

#: name -> (environment, extra command-line arguments): the default command, the same with numba limited to one
#: thread from the start, and the parallel kernel (two numba threads) while training.
SETTINGS: dict[str, tuple[dict[str, str], list[str]]] = {
    "default": ({}, []),
    "numba_1_thread": ({"NUMBA_NUM_THREADS": "1"}, []),
    "numba_2_threads": ({}, ["--set", "numba_threads=2"]),
}


def _start(config: str, steps: int, out: Path, extra: tuple[dict[str, str], list[str]]) -> subprocess.Popen:
    extra_env, extra_args = extra
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_NUM_THREADS", "OMP_WAIT_POLICY")}
    env.update(extra_env)
    cmd = [sys.executable, "-m", "crawler_gym.training.cli", "--config", config, "--total-timesteps", str(steps)]
    cmd += ["--out", str(out), "--no-progress-bar", "--set", "verbose=0", "--set", "eval.n_eval_episodes=64"]
    cmd += extra_args
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _run(config: str, steps: int, root: Path, tag: str, copies: int, extra: tuple[dict[str, str], list[str]]) -> float:
    t0 = time.perf_counter()
    procs = [_start(config, steps, root / f"{tag}_{i}", extra) for i in range(copies)]
    for p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"training failed ({p.returncode}): {err.strip().splitlines()[-1:]}")
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=250_000, help="env steps a run")
    ap.add_argument("--repeats", type=int, default=3, help="alternated repeats of every setting")
    ap.add_argument("--config", default="configs/ppo.yaml")
    args = ap.parse_args(argv)
    walls: dict[tuple[str, int], list[float]] = {(s, c): [] for s in SETTINGS for c in (1, 2)}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        _run(args.config, args.steps, root, "warmup", 1, SETTINGS["default"])  # caches, page cache, first imports
        for r in range(args.repeats):
            for copies in (1, 2):
                for name, extra in SETTINGS.items():
                    tag = f"r{r}_{name}_{copies}"
                    w = _run(args.config, args.steps, root, tag, copies, extra)
                    walls[(name, copies)].append(w)
                    print(f"  repeat {r + 1}: {name}, {copies} at a time: {w:.1f} s", file=sys.stderr, flush=True)
    med = {k: median(v) for k, v in walls.items()}
    print(f"\ncrawler-gym train, {args.config}, {args.steps:,} steps a run, median of {args.repeats} (wall s)")
    print(f"{'setting':16s} {'alone':>8s} {'2 side by side':>15s}")
    for name in SETTINGS:
        print(f"{name:16s} {med[(name, 1)]:8.1f} {med[(name, 2)]:15.1f}")
    side = med[("numba_1_thread", 2)] / med[("default", 2)]
    alone = med[("numba_1_thread", 1)] / med[("default", 1)]
    print(f"side by side: one-thread pair / default pair = {side:.2f} (target >= 0.85)")
    print(f"alone: one-thread run / default run = {alone:.2f} (target >= 1.00: the default not slower)")


if __name__ == "__main__":
    main()
