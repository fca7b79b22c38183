"""Where the physics kernel's time goes: each part's cost, measured by running that part twice.

    python benchmarks/kernel_breakdown.py [--num-envs 256] [--repeats 8] [--calls 20]

A sampling profiler cannot name the parts of the kernel (numba inlines them into one compiled function), so this
measures them by ablation the other way round: for each part a variant of the substep
(``crawler_gym/physics/substep.py``) is built in a temporary package in which that part is evaluated a second time,
on inputs perturbed by ``pert = junk * 0.0`` (taken once per substep from a loop-carried value the compiler cannot
fold, so the second evaluation is not merged with the first) and with its results summed into ``junk``, which
enters the state as ``junk * 0.0`` (the trajectory is unchanged: the script checks it bitwise). The extra time of a
variant is the cost of its part. Parts:

- ``contact law``: ``level_contact_terms`` of the shoes in contact with a level face, with Table 2's n and unit
  (Eqs. 5-7, forces and implicit terms; nearly all the contacts of this start state),
- ``shoe kinematics``: the orbit-table interpolation and rotation of the shoes not culled,
- ``point query``: the terrain answer of the shoes below the window's top (depth, normal, surface): the level
  shortcut over the plain level segment under the CG, else ``point_query``,
- ``orientation and window``: cos / sin of the pitch, the segment window and its top, once per substep.

The base and the variants run the same start state (a make_vec(num_envs) batch after 60 random steps) on one
thread, serial build, interleaved (min over ``--repeats`` runs of ``--calls`` calls of 20 substeps). The
variants' edits are located by their source text: when the substep's code changes, the script says which edit no
longer applies.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import crawler_gym

try:  # run as a script from the repository root or as a module
    from bench_kernel_ab import add_run_args, check_run_args, start_state
except ImportError:  # pragma: no cover
    from benchmarks.bench_kernel_ab import add_run_args, check_run_args, start_state

PHYSICS = Path(crawler_gym.__file__).parent / "physics"
#: The module of the crawler substep, where every edit applies.
SUBSTEP = "substep.py"

# Shared by every variant: the junk accumulator, and its use in the written state (x + 0.0 * junk == x).
JUNK = [
    ("    reach = math.inf\n", "    reach = math.inf\n    junk = 0.0\n"),
    ("    state[b, 0] = x\n", "    state[b, 0] = x + junk * 0.0\n"),
    # The perturbation, fixed for a substep: the second evaluations of a substep stay independent of each other (no
    # chain through ``junk`` that would time their latency instead of their cost).
    ("        last = it == n_sub - 1\n", "        last = it == n_sub - 1\n        pert = junk * 0.0\n"),
]
_ACC = "fx, fz, tq, m00, m01, m02, m11, m12, m22, prx, prz, prt"
_LAW_ARGS = "rx, rz, pvx, pvz, xi, ctb[i], pexp, mus, mud, k, bd, 1.5, 1.0, dt, " + _ACC


def _one_per_line(head: str, args: str, indent: str) -> str:
    """``head(args)`` as the formatter writes a call too long for one line: one argument per line."""
    return f"{indent}{head}(\n" + "".join(f"{indent}    {a},\n" for a in args.split(", ")) + f"{indent})\n"


LAW_CALL = _one_per_line(f"fn, ft, xi, st, {_ACC} = level_contact_terms", "depth, " + _LAW_ARGS, " " * 16)
LAW_TWICE = (
    f"                dd = level_contact_terms(depth + pert, {_LAW_ARGS})\n"
    "                junk += (dd[0] + dd[1] + dd[2] + dd[4] + dd[5] + dd[6] + dd[7] + dd[8] + dd[9] + dd[10] + dd[11]\n"
    "                         + dd[12] + dd[13] + dd[14] + dd[15])\n" + LAW_CALL
)
QUERY_CALL = "                d = level_shortcut(px, pz, lax, lbx, laz)\n"
QUERY_TWICE = (
    """                d2 = level_shortcut(px + pert, pz, lax, lbx, laz)
                if d2 >= 0.0:
                    junk += d2 + lnx + lmus + lmud + lp
                else:
                    dq = point_query(px + pert, pz, sg, cr, lo, hi, ztop)
                    junk += dq[0] + dq[1] + dq[2] + dq[3] + dq[4] + dq[5] + dq[6]
"""
    + QUERY_CALL
)
ORIENT = """        c = math.cos(th)
        s = math.sin(th)
"""
ORIENT_TWICE = (
    """        c2 = math.cos(th + pert)
        s2 = math.sin(th + pert)
        lo2, hi2 = segment_window(
            cells[b], ncell[b], x0[b], nseg[b], sg, x - rmax - DEPTH_WINDOW + pert, x + rmax + DEPTH_WINDOW
        )
        junk += c2 + s2 + window_top(sg, lo2, hi2) + lo2 + hi2
"""
    + ORIENT
)
KIN = """            j, f, g = orbit_row(phase + i * spacing, length, scale, m_tab)
            lx, lz = orbit_point(tf, j, f, g, ox, oz)
"""
KIN_TWICE = (
    """            j2, f2, g2 = orbit_row(phase + i * spacing + pert, length, scale, m_tab)
            lx2, lz2 = orbit_point(tf, j2, f2, g2, ox, oz)
            tx2, tz2 = orbit_tangent(tf, j2, f2, g2)
            junk += c * lx2 - s * lz2 + s * lx2 + c * lz2 + tx2 + tz2
"""
    + KIN
)
PARTS = {
    "contact law": [(LAW_CALL, LAW_TWICE)],
    "shoe kinematics": [(KIN, KIN_TWICE)],
    "point query": [(QUERY_CALL, QUERY_TWICE)],
    "orientation and window": [(ORIENT, ORIENT_TWICE)],
}


def build_variant(name: str, edits: list[tuple[str, str]], root: Path):
    """The kernel module with ``edits`` applied, imported from a copy of the physics package under ``root``."""
    pkg = f"variant_{len(list(root.iterdir()))}"
    dest = root / pkg
    shutil.copytree(PHYSICS, dest, ignore=shutil.ignore_patterns("__pycache__"))
    src = (dest / SUBSTEP).read_text()
    for old, new in edits:
        if src.count(old) != 1:
            raise SystemExit(f"kernel_breakdown: the {name!r} edit no longer applies to {SUBSTEP}: {old.strip()[:50]}")
        src = src.replace(old, new)
    (dest / SUBSTEP).write_text(src)
    return importlib.import_module(f"{pkg}.kernel")


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_args(ap, repeats=8)
    args = ap.parse_args(argv)
    check_run_args(ap, args)
    if os.environ.get("NUMBA_NUM_THREADS") not in (None, "1"):
        print("note: the serial build is timed; NUMBA_NUM_THREADS does not matter here")

    n = args.num_envs
    start = start_state(n)

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sys.path.insert(0, tmp)
        kernels = {"base": build_variant("base", JUNK, root)}
        for name, edits in PARTS.items():
            kernels[name] = build_variant(name, JUNK + edits, root)

        def run(kern, calls: int) -> tuple[float, list[np.ndarray]]:
            arrs = [a.copy() for a in start]
            t0 = time.perf_counter()
            for _ in range(calls):
                kern.advance_serial(20, *arrs)
            return (time.perf_counter() - t0) / calls, arrs

        ends = {name: run(k, 2)[1] for name, k in kernels.items()}  # also compiles
        for name, arrs in ends.items():
            if not all(np.array_equal(a, b) for a, b in zip(arrs, ends["base"], strict=True)):
                raise SystemExit(f"kernel_breakdown: the {name!r} variant changed the trajectory (edit is wrong)")
        times: dict[str, list[float]] = {name: [] for name in kernels}
        for _ in range(args.repeats):
            for name, k in kernels.items():
                times[name].append(run(k, args.calls)[0])
    per = {name: min(t) / (n * 20) * 1e9 for name, t in times.items()}  # ns per crawler-substep
    base = per["base"]
    print(f"{n} crawlers, serial build, ns per crawler-substep (min of {args.repeats} runs of {args.calls} calls)")
    print(f"{'kernel (base)':26s} {base:7.1f}")
    out = {"base": base}
    for name in PARTS:
        extra = per[name] - base
        out[name] = extra
        print(f"{name:26s} {extra:7.1f}  ({extra / base:5.1%} of the kernel)")
    return out


if __name__ == "__main__":
    main()
