"""Physics kernel throughput, printed beside a NumPy reference of the same contact work in the same run.

    python benchmarks/bench_physics.py [--repeats 5]

Figures (median of the repeats): simulated seconds per wall second for one crawler at dt = 1 ms, for the kernel
and for the public ``simulate()`` (recording and the climb criterion included) in the same run; crawler-substeps
per second for batches of 1, 64 and 256 (the batch runs on all cores); the per-substep cost of the compiled kernel
against a vectorised NumPy evaluation of the same belt-point contacts (orbit lookup, terrain, Hunt-Crossley and
spring forces, sums); the start-up cost of a second process with the numba cache warm; and the cost of ``place``
with per-crawler values. Targets: >= 1,000 sim-s/wall-s for one crawler (kernel and simulate()), >= 3 M
crawler-substeps/s for 256, < 2 s JIT cost in a warm second process, place() < 1 ms per crawler.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import numpy as np

from crawler_gym.physics import DEFAULT_PARAMS, BatchSimulator, simulate
from crawler_gym.physics.simulate import DEFAULT_START_GAP, _start_run


def _time(fn, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def _driving_batch(n: int) -> BatchSimulator:
    sim = BatchSimulator(n)
    sim.place(step_x=0.45, step_height=np.linspace(0.10, 0.20, n))
    sim.set_command(0.3)
    sim.advance(50)
    return sim


def numpy_reference_substep(sim: BatchSimulator) -> np.ndarray:
    """The point-contact part of one substep for every crawler, vectorised over (batch, points) in NumPy."""
    p = sim.params.contact
    st = sim.state
    s_pts = sim.point_offsets()
    pos, tan = sim.orbit.sample(s_pts)
    c, s = np.cos(st[:, 2])[:, None], np.sin(st[:, 2])[:, None]
    rx, rz = c * pos[..., 0] - s * pos[..., 1], s * pos[..., 0] + c * pos[..., 1]
    px, pz = st[:, :1] + rx, st[:, 1:2] + rz
    sx, sh = sim.scen[:, :1], sim.scen[:, 1:2]
    in_step = (px > sx) & (pz < sh)
    dtop, dface = sh - pz, px - sx
    top = in_step & (dtop <= dface)
    depth = np.where(in_step, np.minimum(dtop, dface), -pz)
    nx = np.where(in_step & ~top, -1.0, 0.0)
    nz = np.where(in_step & ~top, 0.0, 1.0)
    u = sim.belt[:, 1:2]
    pvx = st[:, 3:4] - st[:, 5:6] * rz + u * (c * tan[..., 0] - s * tan[..., 1])
    pvz = st[:, 4:5] + st[:, 5:6] * rx + u * (s * tan[..., 0] + c * tan[..., 1])
    d = np.clip(depth, 0.0, None)
    fn = np.maximum(0.0, p.k * d**p.n - p.b * d**p.p_ground * (pvx * nx + pvz * nz))
    xi = sim.xi[:, : sim.n_points]  # the reference points' slots (the edge slots follow)
    ft = -(np.sign(xi) * p.k * np.abs(xi) ** p.n + p.b * np.abs(xi) ** p.p_ground * (pvx * nz - pvz * nx))
    ft = np.clip(ft, -0.6 * fn, 0.6 * fn)
    fx, fz = fn * nx + ft * nz, fn * nz - ft * nx
    return np.stack([fx.sum(1), fz.sum(1), (rx * fz - rz * fx).sum(1)], axis=1)


def second_process_startup() -> float:
    code = (
        "import time; t = time.perf_counter();"
        "from crawler_gym.physics import BatchSimulator;"
        "a = BatchSimulator(1); a.place(1.0, 0.1); a.advance(1);"
        "b = BatchSimulator(16); b.place(1.0, 0.1); b.advance(1);"
        "print(time.perf_counter() - t)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # warm the cache
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    ref = subprocess.run(
        [
            sys.executable,
            "-c",
            "import time; t = time.perf_counter(); import numba, numpy; print(time.perf_counter() - t)",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return float(out.stdout.strip().splitlines()[-1]), float(ref.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    dt = DEFAULT_PARAMS.dt
    n_shoes = DEFAULT_PARAMS.geometry.n_shoes
    print(f"# crawler_gym physics benchmark: {n_shoes} track shoes + 1 edge contact per crawler, dt = {dt * 1e3:g} ms")

    rows = []
    for batch, steps in ((1, 20000), (64, 2000), (256, 1000)):
        sim = _driving_batch(batch)
        sec = _time(lambda sim=sim, steps=steps: sim.advance(steps), args.repeats)
        rate = batch * steps / sec
        rows.append((batch, rate, rate * dt / batch))
    one = _driving_batch(1)
    t_kernel = _time(lambda: one.advance(2000), args.repeats) / 2000
    # The public simulate(): one constant-speed run (records every 10 ms, climb criterion on every record), against
    # the kernel alone on the same run (same set-up, one advance() call, nothing recorded).
    sim_dur = 20.0
    t_simulate = _time(lambda: simulate(0.16, duration=sim_dur, stop_on_climb=False), args.repeats)

    def _bare_run():
        sim = _start_run(np.array([0.16]), DEFAULT_PARAMS.baseline_speed, DEFAULT_PARAMS, DEFAULT_START_GAP, None, None)
        sim.advance(int(round(sim_dur / dt)))

    kernel_rate = sim_dur / _time(_bare_run, args.repeats)
    t_numpy = _time(lambda: [numpy_reference_substep(one) for _ in range(200)], args.repeats) / 200
    big = _driving_batch(256)
    t_kernel_b = _time(lambda: big.advance(200), args.repeats) / 200
    t_numpy_b = _time(lambda: [numpy_reference_substep(big) for _ in range(20)], args.repeats) / 20
    startup, ref_import = second_process_startup()
    place_cost = {}
    for n in (1, 1000):
        sim = BatchSimulator(n)
        masses = np.linspace(20.0, 30.0, n)

        def _place(sim=sim, masses=masses):
            masses += 1e-6  # a new draw every call: nothing cached
            sim.set_crawler(mass=masses, cg_forward=0.236 + 0.0 * masses + 1e-3)
            sim.place(step_x=1.0, step_height=0.1)

        place_cost[n] = _time(_place, args.repeats) / n
    nominal = BatchSimulator(1)
    place_nominal = _time(lambda: nominal.place(step_x=1.0, step_height=0.1), args.repeats)

    print(f"{'batch':>6} {'crawler-substeps/s':>20} {'sim-s per wall-s per crawler':>30}")
    for batch, rate, simrate in rows:
        print(f"{batch:>6} {rate:>20,.0f} {simrate:>30,.0f}")
    print()
    print(f"{'per substep':<28} {'compiled kernel':>16} {'NumPy reference':>16} {'speed-up':>9}")
    print(f"{'1 crawler':<28} {t_kernel * 1e6:>13.2f} us {t_numpy * 1e6:>13.2f} us {t_numpy / t_kernel:>8.0f}x")
    print(
        f"{'256 crawlers (all cores)':<28} {t_kernel_b * 1e6:>13.1f} us {t_numpy_b * 1e6:>13.1f} us "
        f"{t_numpy_b / t_kernel_b:>8.0f}x"
    )
    print()
    print(
        f"second process, numba cache warm: import + first steps {startup:.2f} s "
        f"(reference: bare 'import numba, numpy' {ref_import:.2f} s)"
    )
    print()
    print(
        f"simulate(0.16 m, {sim_dur:g} s, records every 10 ms): {sim_dur / t_simulate:,.0f} sim-s per wall-s "
        f"(the kernel alone on the same run: {kernel_rate:,.0f}; ratio {sim_dur / t_simulate / kernel_rate:.2f})"
    )
    print()
    print(
        f"place() with per-crawler values (set_crawler + static rest solve): {place_cost[1] * 1e3:.3f} ms for 1 "
        f"crawler, {place_cost[1000] * 1e3:.4f} ms per crawler for 1000 (nominal crawler, cached 10 s settle: "
        f"{place_nominal * 1e3:.3f} ms)"
    )
    print()
    print("targets: 1 crawler >= 1,000 sim-s/wall-s:", "met" if rows[0][2] >= 1000 else "NOT met")
    print("         simulate() >= 1,000 sim-s/wall-s:", "met" if sim_dur / t_simulate >= 1000 else "NOT met")
    print("         256 crawlers >= 3,000,000 crawler-substeps/s:", "met" if rows[2][1] >= 3e6 else "NOT met")
    print("         warm JIT start < 2 s:", "met" if startup < 2.0 else "NOT met")
    print(
        "         place() < 1 ms per crawler with per-crawler values:",
        "met" if max(place_cost.values()) < 1e-3 else "NOT met",
    )


if __name__ == "__main__":
    main()
