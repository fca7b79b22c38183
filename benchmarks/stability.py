"""Which (k, dt) the integrator handles: a measured sweep behind ``parameters.STABILITY_LIMIT``.

    NUMBA_NUM_THREADS=1 python benchmarks/stability.py [--duration 12]

For each contact stiffness ``k`` and time step ``dt``: six crawlers (0.12 and 0.6 m/s into 0.10, 0.16 and 0.20 m
steps) run for ``--duration`` s. Printed per combination: the stability number ``dt sqrt(n g / d_1)``
(``parameters.stability_number``), how many runs were flagged (status 1 non-finite, 2 physically impossible
energy), the largest CG speed and pitch rate of the unflagged runs, and the largest kinetic energy as a fraction
of the kernel's ``energy_cap``. Then the largest stability number up to which every run stayed physical.
"""

from __future__ import annotations

import argparse
import math
import warnings
from dataclasses import replace

import numpy as np

from crawler_gym.physics import DEFAULT_PARAMS, BatchSimulator, kernel
from crawler_gym.physics.parameters import STABILITY_LIMIT

SPEEDS = (0.12, 0.6)
HEIGHTS = (0.10, 0.16, 0.20)


def sweep_one(k: float, dt: float, duration: float) -> dict:
    p = replace(DEFAULT_PARAMS, dt=dt, contact=replace(DEFAULT_PARAMS.contact, k=k))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = BatchSimulator(len(SPEEDS) * len(HEIGHTS), p)
    front = float(sim.orbit.table[:, 0].max())
    sim.place(step_x=front + 0.2, step_height=np.tile(HEIGHTS, len(SPEEDS)))
    sim.set_command(np.repeat(SPEEDS, len(HEIGHTS)))
    every = max(1, int(round(0.005 / dt)))
    vmax = np.zeros(sim.batch_size)
    wmax = np.zeros(sim.batch_size)
    kin = np.zeros(sim.batch_size)
    m, inertia = sim.cst[:, kernel.C_MASS], sim.cst[:, kernel.C_INERTIA]
    for _ in range(int(math.ceil(duration / (every * dt)))):
        sim.advance(every, check=False)
        v = sim.state[:, 3:6]
        ok = sim.status == 0
        vmax = np.where(ok, np.maximum(vmax, np.hypot(v[:, 0], v[:, 1])), vmax)
        wmax = np.where(ok, np.maximum(wmax, np.abs(v[:, 2])), wmax)
        e = 0.5 * (m * (v[:, 0] ** 2 + v[:, 1] ** 2) + inertia * v[:, 2] ** 2)
        kin = np.where(ok, np.maximum(kin, e), kin)
    cap = np.array(
        [
            kernel.energy_cap(
                m[i],
                sim.cst[i, kernel.C_UMAX],
                p.gravity,
                sim.scen[i, 1],
                sim.cst[i, kernel.C_ZREF],
                sim.cst[i, kernel.C_RMAX],
            )
            for i in range(sim.batch_size)
        ]
    )
    return {
        "S": p.stability_number,
        "flag1": int((sim.status == 1).sum()),
        "flag2": int((sim.status == 2).sum()),
        "vmax": float(vmax.max()),
        "wmax": float(wmax.max()),
        "kin": float((kin / cap).max()),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=12.0)
    args = ap.parse_args(argv)
    ks = 10.0 ** np.arange(4.0, 9.01, 0.5)
    dts = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)
    print(
        f"# {len(SPEEDS) * len(HEIGHTS)} runs per (k, dt): speeds {SPEEDS} m/s x step heights {HEIGHTS} m, "
        f"{args.duration:g} s each"
    )
    print(
        f"{'k':>9} {'dt [ms]':>8} {'S':>8} {'non-finite':>10} {'implausible':>11} {'max |v| [m/s]':>13} "
        f"{'max |w| [1/s]':>13} {'max KE/cap':>10}"
    )
    rows = []
    for k in ks:
        for dt in dts:
            r = sweep_one(float(k), dt, args.duration)
            rows.append(r)
            print(
                f"{k:>9.3g} {dt * 1e3:>8.2g} {r['S']:>8.3f} {r['flag1']:>10} {r['flag2']:>11} {r['vmax']:>13.2f} "
                f"{r['wmax']:>13.2f} {r['kin']:>10.3f}",
                flush=True,
            )
    # Physical: no flag and a kinetic energy within what the stable runs (dt <= 1 ms) reach, with margin.
    ref = max(r["kin"] for r in rows if r["S"] <= 0.1)
    bad = [r["S"] for r in rows if r["flag1"] or r["flag2"] or r["kin"] > 1.15 * ref]
    first_bad = min(bad) if bad else math.inf
    good = max(r["S"] for r in rows if r["S"] < first_bad)
    print(f"\nlargest KE/cap of the runs with S <= 0.1: {ref:.3f}")
    print(
        f"largest S with every run physical (no flag, KE/cap <= {1.15 * ref:.3f}): {good:.3f}; smallest S with a "
        f"flagged or implausible run: {first_bad:.3f}; STABILITY_LIMIT = {STABILITY_LIMIT:g}"
    )


if __name__ == "__main__":
    main()
