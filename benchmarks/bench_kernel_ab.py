"""The physics kernel of this checkout against another checkout's, timed in one process, interleaved.

    python benchmarks/bench_kernel_ab.py OTHER_CHECKOUT [--num-envs 256] [--repeats 20] [--calls 20]

Both kernels advance copies of the same state: a ``make_vec("crawler_gym:CrawlerStep-v0", num_envs)`` batch after
60 random steps, 20 substeps (one control step) per call. Rows: each checkout's serial and parallel build
(``advance_serial`` / ``advance_parallel``), crawler-substeps per second (min and median over ``--repeats`` runs
of ``--calls`` calls, the runs of all four rows interleaved). Both run in the same process at the same moment, so
a busy machine slows them alike (bench_env.py's ratios between separate runs are at the mercy of the load); with
``NUMBA_NUM_THREADS=1`` the parallel build runs on one thread, the per-core comparison. Also printed: whether both
kernels leave bitwise-identical arrays after two calls (a change meant to keep results bitwise must say True).

``OTHER_CHECKOUT`` is a directory holding ``crawler_gym/physics`` (e.g. ``git archive main | tar -x -C /tmp/main``);
its physics package is copied to a temporary package so that both import side by side.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numba
import numpy as np

import crawler_gym  # noqa: F401  (registers the ids)
from crawler_gym.physics import kernel as this_kernel


def load_other(checkout: Path, into: Path):
    """The kernel module of ``checkout``'s physics package, imported as the package ``other_physics``."""
    src = checkout / "crawler_gym" / "physics"
    if not (src / "kernel.py").is_file():
        raise SystemExit(f"OTHER_CHECKOUT must hold crawler_gym/physics/kernel.py, got {checkout}")
    shutil.copytree(src, into / "other_physics", ignore=shutil.ignore_patterns("__pycache__"))
    sys.path.insert(0, str(into))
    return importlib.import_module("other_physics.kernel")


def add_run_args(ap: argparse.ArgumentParser, repeats: int) -> None:
    """The options of a kernel timing (shared with ``kernel_breakdown.py``)."""
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=repeats)
    ap.add_argument("--calls", type=int, default=20, help="kernel calls (of 20 substeps) per timed run")


def check_run_args(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Exit 2 with one line if a ``add_run_args`` option is below 1."""
    for name in ("num_envs", "repeats", "calls"):
        if getattr(args, name) < 1:
            ap.exit(2, f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}\n")


def threaded(advance_parallel):
    """``advance_parallel`` called as the serial build is, ``(n_sub, *arrays)``: with numba's thread count appended
    where it takes one (the work-stealing kernel; a checkout from before it takes none)."""
    if "n_threads" not in inspect.signature(advance_parallel.py_func).parameters:
        return advance_parallel
    return lambda n_sub, *arrays: advance_parallel(n_sub, *arrays, numba.get_num_threads())


def start_state(n: int) -> list[np.ndarray]:
    """Copies of the kernel arrays (``BatchSimulator.kernel_arrays``) of a ``make_vec(n)`` CrawlerStep-v0 batch
    after 60 random steps: the common start of every timed run."""
    envs = gym.make_vec("crawler_gym:CrawlerStep-v0", num_envs=n)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(60):
        envs.step(rng.uniform(-1.0, 1.0, (n, 1)).astype(np.float32))
    return [a.copy() for a in envs.unwrapped.task.sim.kernel_arrays()]


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the other checkout (a directory with crawler_gym/physics)")
    add_run_args(ap, repeats=20)
    args = ap.parse_args(argv)
    check_run_args(ap, args)

    with tempfile.TemporaryDirectory() as tmp:
        other = load_other(args.other.resolve(), Path(tmp))
        n = args.num_envs
        start = start_state(n)

        def run(fn, calls: int) -> tuple[float, list[np.ndarray]]:
            arrs = [a.copy() for a in start]
            t0 = time.perf_counter()
            for _ in range(calls):
                fn(20, *arrs)
            return (time.perf_counter() - t0) / calls, arrs

        rows = {
            "other serial": other.advance_serial,
            "this serial": this_kernel.advance_serial,
            "other parallel": threaded(other.advance_parallel),
            "this parallel": threaded(this_kernel.advance_parallel),
        }
        ends = {name: run(fn, 2)[1] for name, fn in rows.items()}  # also compiles / loads both
        same = all(np.array_equal(a, b) for a, b in zip(ends["other serial"], ends["this serial"], strict=True))
        times: dict[str, list[float]] = {name: [] for name in rows}
        for _ in range(args.repeats):
            for name, fn in rows.items():
                times[name].append(run(fn, args.calls)[0])

    rate = {name: n * 20 / min(t) for name, t in times.items()}
    print(f"{n} crawlers, 20 substeps per call; crawler-substeps/s (M), min and median of {args.repeats} runs")
    for name, t in times.items():
        print(f"{name:16s} {rate[name] / 1e6:7.3f} {n * 20 / statistics.median(t) / 1e6:7.3f}")
    for build in ("serial", "parallel"):
        med = statistics.median(times[f"other {build}"]) / statistics.median(times[f"this {build}"])
        print(f"this / other, {build}: {rate[f'this {build}'] / rate[f'other {build}']:.3f} (min), {med:.3f} (median)")
    print(f"bitwise the same after 40 substeps: {same}")
    return {**rate, "bitwise": float(same)}


if __name__ == "__main__":
    main()
