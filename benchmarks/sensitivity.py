"""Sensitivity of the constant-speed climb threshold, and what a 160 mm climb does to the contacts.

    NUMBA_NUM_THREADS=1 python benchmarks/sensitivity.py [--only shoes,corner,...]

Prints the tables of docs/physics.md, "Sensitivity": the bisected threshold (0.12 m/s, tolerance 0.2 mm) against
the shoe count / pitch, the step edge's corner radius, dt, the contact law's k and b, and the start gap, one value
changed at a time from the default crawler; the penetration depths and peak forces of the default 160 mm climb;
the resting sinkage against mass and k (where the model stops being meaningful); and the one-substep energy rise
when a contact closes, at dt = 1, 0.5 and 0.25 ms.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from dataclasses import replace

import numpy as np

from crawler_gym.physics import DEFAULT_PARAMS, BatchSimulator, CrawlerGeometry, climb_threshold, kernel
from crawler_gym.physics.simulate import DEFAULT_START_GAP, _start_run, default_duration

P = DEFAULT_PARAMS
TOL = 0.0002


def threshold(params=P, dt: float = P.dt, **kw) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return climb_threshold(lo=0.10, hi=0.25, tol=TOL, params=params, dt=dt, **kw)


def _geo(**kw):
    return replace(P, geometry=replace(P.geometry, **kw))


def _law(**kw):
    return replace(P, contact=replace(P.contact, **kw))


def _row(label: str, value: str, thr: float, ref: float | None, t0: float) -> None:
    delta = "" if ref is None else f"{(thr - ref) * 1e3:+.1f}"
    print(f"| {label} | {value} | {thr * 1e3:.2f} | {delta} | {time.perf_counter() - t0:.1f} s |", flush=True)


def study_thresholds(only: set[str]) -> None:
    print("| parameter | value | threshold [mm] | change [mm] | wall |")
    print("|---|---|---|---|---|")
    t0 = time.perf_counter()
    ref = threshold()
    _row("default", f"48 shoes, r = 5 mm, dt = 1 ms, k = 11000, b = 15000, gap {DEFAULT_START_GAP} m", ref, None, t0)
    if "shoes" in only:
        for n in (26, 32, 40, 64, 96, 128, 150):
            t0 = time.perf_counter()
            g = replace(P.geometry, n_shoes=n)
            _row("n_shoes (pitch)", f"{n} ({g.shoe_pitch * 1e3:.1f} mm)", threshold(_geo(n_shoes=n)), ref, t0)
    if "corner" in only:
        for r in (0.001, 0.002, 0.010, 0.020):
            t0 = time.perf_counter()
            _row("corner_radius", f"{r * 1e3:g} mm", threshold(_law(corner_radius=r)), ref, t0)
        t0 = time.perf_counter()
        p = replace(P, geometry=replace(P.geometry, n_shoes=128), contact=replace(P.contact, corner_radius=0.002))
        _row("n_shoes + corner_radius", "128 shoes, 2 mm", threshold(p), ref, t0)
    if "dt" in only:
        for dt in (0.00025, 0.0005, 0.002, 0.005):
            t0 = time.perf_counter()
            _row("dt", f"{dt * 1e3:g} ms", threshold(dt=dt), ref, t0)
    if "k" in only:
        for f in (0.5, 0.75, 1.5, 2.0):
            t0 = time.perf_counter()
            _row("k", f"{f:g} x ({P.contact.k * f:g})", threshold(_law(k=P.contact.k * f)), ref, t0)
    if "b" in only:
        for f in (0.0, 0.25, 0.5, 2.0, 4.0):
            t0 = time.perf_counter()
            _row("b", f"{f:g} x ({P.contact.b * f:g})", threshold(_law(b=P.contact.b * f)), ref, t0)
    if "gap" in only:
        for gap in (0.05, 0.10, 0.30, 0.50):
            t0 = time.perf_counter()
            _row("start gap", f"{gap:g} m", threshold(start_gap=gap), ref, t0)


def climb_contacts(height: float = 0.160) -> None:
    """Largest depths and forces over the default constant-speed climb of ``height``, substep by substep."""
    p = P
    sim = _start_run(np.array([height]), p.baseline_speed, p, DEFAULT_START_GAP, None, None)
    n = sim.n_shoes
    sx = sim.scen[0, 0]
    k, nexp = p.contact.k, p.contact.n
    worst = {"ground": 0.0, "step": 0.0, "edge": 0.0, "fn": 0.0, "fn_el": 0.0, "sum": 0.0, "t": 0.0}
    climb_t = None
    for _ in range(int(default_duration(p.baseline_speed, p) / p.dt)):
        sim.advance(1)
        o = sim.out[0]
        depth, fn, px = o[:n, kernel.O_DEPTH], o[:, kernel.O_FN], o[:n, kernel.O_X]
        on_ground = (depth > 0) & (px <= sx)
        in_step = (depth > 0) & (px > sx)
        if on_ground.any():
            worst["ground"] = max(worst["ground"], depth[on_ground].max())
        if in_step.any():
            worst["step"] = max(worst["step"], depth[in_step].max())
        worst["edge"] = max(worst["edge"], o[n, kernel.O_DEPTH])
        j = int(np.argmax(fn))
        if fn[j] > worst["fn"]:
            d = o[j, kernel.O_DEPTH]
            worst.update(fn=fn[j], fn_el=k * max(d, 0.0) ** nexp, t=sim.time[0], slot="edge" if j == n else "shoe")
        worst["sum"] = max(worst["sum"], fn.sum())
        if climb_t is None and sim.climbed()[0]:
            climb_t = sim.time[0]
            break
    print(f"{height * 1e3:g} mm climb at {p.baseline_speed} m/s (climbed at t = {climb_t} s):")
    print(f"  deepest shoe in the ground        {worst['ground'] * 1e3:6.1f} mm")
    print(f"  deepest shoe in the step          {worst['step'] * 1e3:6.1f} mm")
    print(f"  step edge into the belt           {worst['edge'] * 1e3:6.1f} mm")
    print(
        f"  peak single-contact normal force  {worst['fn']:6.0f} N ({worst['slot']}, t = {worst['t']:.2f} s): spring "
        f"{worst['fn_el']:.0f} N, damper {worst['fn'] - worst['fn_el']:.0f} N"
    )
    print(f"  peak summed normal force          {worst['sum']:6.0f} N (weight {P.geometry.mass * P.gravity:.0f} N)")


def rest_sinkage() -> None:
    """CG sinkage at rest (static solve) against mass and k: rigid CG height minus the rest height."""
    rigid = P.geometry.rear_radius + P.geometry.cg_up  # CG above the ground with a rigid belt (pitch ~0)
    print("| mass [kg] | k | rest CG sinkage [mm] | rest pitch [deg] |")
    print("|---|---|---|---|")
    for mass, k in (
        (10.0, 11000.0),
        (25.0, 11000.0),
        (50.0, 11000.0),
        (60.0, 11000.0),
        (100.0, 11000.0),
        (1000.0, 11000.0),
        (25.0, 4600.0),
        (25.0, 1e5),
        (25.0, 1e7),
    ):
        sim = BatchSimulator(1)
        sim.set_crawler(mass=mass, k=k)
        z, th = sim.rest_pose([0])[0]
        print(f"| {mass:g} | {k:g} | {(rigid - z) * 1e3:.1f} | {math.degrees(th):.2f} |")


def energy_rise() -> None:
    """Largest one-substep energy rise (belt stopped) of 16 flat drops of 0.15-0.25 m, on substeps in which a
    contact closes, and on all other substeps."""
    from crawler_gym.physics import settled_pose

    for dt in (0.001, 0.0005, 0.00025):
        p = replace(P, dt=dt)
        sim = BatchSimulator(16, p)
        sim.place(step_x=5.0, step_height=0.0, z0=settled_pose(p)[0] + np.linspace(0.15, 0.25, 16), pitch0=0.0)
        e0 = sim.mechanical_energy()
        energy, active = e0, sim.contact_depths() > 0
        up_new, up_other = -np.inf, -np.inf
        for _ in range(int(1.5 / dt)):
            sim.advance(1)
            e, depth = sim.mechanical_energy(), sim.contact_depths()
            new = ((depth > 0) & ~active).any(axis=1)
            if new.any():
                up_new = max(up_new, (e - energy)[new].max())
            if (~new).any():
                up_other = max(up_other, (e - energy)[~new].max())
            energy, active = e, depth > 0
        print(
            f"dt = {dt * 1e3:g} ms: largest rise on a substep where a contact closes {up_new:+.2e} J, on any other "
            f"{up_other:+.2e} J (energy dissipated by the drops: {np.mean(e0 - energy):.1f} J each)"
        )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parts = ("shoes", "corner", "dt", "k", "b", "gap", "contacts", "sinkage", "energy")
    ap.add_argument("--only", default=",".join(parts), help=f"comma-separated subset of {','.join(parts)}")
    args = ap.parse_args(argv)
    only = set(args.only.split(","))
    bad = only - set(parts)
    if bad:
        ap.error(f"--only: unknown part {sorted(bad)[0]!r}; allowed: {', '.join(parts)}")
    assert isinstance(P.geometry, CrawlerGeometry)
    if only & {"shoes", "corner", "dt", "k", "b", "gap"}:
        study_thresholds(only)
        print()
    if "contacts" in only:
        climb_contacts()
        print()
    if "sinkage" in only:
        rest_sinkage()
        print()
    if "energy" in only:
        energy_rise()


if __name__ == "__main__":
    main()
