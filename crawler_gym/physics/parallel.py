"""The threaded driver of the compiled substep: the batch spread over numba's threads, with work stealing.

``advance_parallel`` is ``kernel.advance_serial`` on all cores: the same compiled ``substep.advance_range`` per range
of crawlers, each range advanced by exactly one thread (claimed with an atomic ticket, ``_claim``), so serial ==
parallel byte for byte.
"""

# Formatting: the compiled kernels' long signatures and call sites (~20 arrays each; the contact laws' 16 values in
# and out) stay compact between ``# fmt: off`` / ``# fmt: on`` (signatures: ``# fmt: skip``): one argument a line,
# as ``ruff format`` writes them, would repeat the same 20 lines at every call site. Layout only: the arguments, their
# order and the compiled code are unchanged.

from __future__ import annotations

import numba as nb
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

from .substep import advance_range, scratch_arrays

# ``advance_parallel`` splits the batch into at most this many ranges of crawlers. Open: enough for 64 threads; 256
# crawlers then go 4 a call: a range's work stays large against the overhead of its call, and small enough that a
# thread finishing the last range of a call keeps the others waiting only briefly.
MAX_RANGES = 64


# An intrinsic (the compiled code's own atomic instruction), not numba's thread-pool functions: those are reached
# through pointers numba cannot cache (``numba.get_num_threads`` or ``get_thread_id`` in a kernel: "Cannot cache ...
# dynamic globals"; the first import would compile it for minutes).
@intrinsic
def _fetch_add(typingctx, counters, idx, inc):
    """``counters[idx] += inc`` as one atomic read-modify-write (no bounds check); returns the value before it."""
    if not (
        isinstance(counters, types.Array)
        and counters.dtype == types.int64
        and counters.ndim == 1
        and counters.mutable
        and isinstance(idx, types.Integer)
        and isinstance(inc, types.Integer)
    ):
        return None

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        i = context.cast(builder, args[1], signature.args[1], types.intp)
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], arr, [i])
        step = context.cast(builder, args[2], signature.args[2], types.int64)
        return builder.atomic_rmw("add", ptr, step, "monotonic")

    return types.int64(counters, idx, inc), codegen


@nb.njit(cache=True, inline="always")
def _claim(tickets, seg: int, lo: int, hi: int, from_back: bool) -> int:
    """The next range of segment ``seg`` (ranges ``lo .. hi - 1``) to advance, or -1 when all are taken: from its
    front (lo, lo + 1, ...: its own thread) or from its back (hi - 1, ...: a thread that has finished its own).
    ``tickets[seg]`` counts the front's claims in its low 32 bits and the back's in its high ones, so one atomic add
    both draws a ticket and tells how many were drawn before it from either end."""
    old = _fetch_add(tickets, seg, (1 << 32) if from_back else 1)  # type: ignore[call-arg,var-annotated]
    front = old & 0xFFFFFFFF
    back = old >> 32
    if front + back >= hi - lo:
        return -1
    return hi - 1 - back if from_back else lo + front


@nb.njit(cache=True, parallel=True)
def advance_parallel(
    n_sub: int, state: np.ndarray, belt: np.ndarray, xis: np.ndarray, contact: np.ndarray, cnrm: np.ndarray,
    eslot: np.ndarray, segs: np.ndarray, nseg: np.ndarray, cors: np.ndarray, cells: np.ndarray, ncell: np.ndarray,
    x0: np.ndarray, zr: np.ndarray, table: np.ndarray, feats: np.ndarray, cst: np.ndarray, out: np.ndarray,
    status: np.ndarray, n_threads: int,
) -> None:  # fmt: skip
    """Advance all crawlers ``n_sub`` substeps, crawlers spread over ``n_threads`` threads (``numba.get_num_threads()``)
    with work stealing: the batch's ranges of crawlers are split into one contiguous segment per thread; a thread
    advances its own segment from the front, then takes what is left of the others' from their backs.

    Why not numba's own split of the prange: it hands each thread a fixed share up front, so a call lasts as long as
    the slower core needs for its share, and on a shared host one core's speed can drop for seconds at a time while
    the other's does not (README, Benchmarks). Why segments and not one shared queue of ranges: a thread then
    advances the same crawlers call after call, whose rows stay in its core's cache (a shared queue was slower even
    on a quiet host).
    Which thread advances a crawler does not change its numbers (a crawler's step reads and writes only its own rows):
    serial == parallel byte for byte."""
    n = state.shape[0]
    n_ranges = min(n, MAX_RANGES)
    n_seg = max(1, min(n_threads, n_ranges))
    # Zeroed by a plain loop: under parallel=True, np.zeros would be a parallel loop of its own (a second start and
    # join of the threads a call, and a loop numba could one day fuse with the one below, zeroing a segment's count
    # after another thread had drawn from it).
    tickets = np.empty(n_seg, np.int64)
    for v in range(n_seg):
        tickets[v] = 0
    # One worker per thread (numba gives each thread a contiguous share of the prange: with n_seg <= threads, one
    # each; were a thread given two, its first worker would drain every segment before the second starts: still
    # every range once).
    for worker in nb.prange(n_seg):
        kin, cull = scratch_arrays(contact, eslot)
        t = np.int64(worker)  # prange's index is unsigned
        for k in range(n_seg):  # its own segment first (k = 0), then the next ones' backs
            v = (t + k) % n_seg
            lo = v * n_ranges // n_seg
            hi = (v + 1) * n_ranges // n_seg
            r = _claim(tickets, v, lo, hi, k > 0)
            while r >= 0:
                advance_range(
                    r * n // n_ranges,
                    (r + 1) * n // n_ranges,
                    n_sub,
                    state,
                    belt,
                    xis,
                    contact,
                    cnrm,
                    eslot,
                    segs,
                    nseg,
                    cors,
                    cells,
                    ncell,
                    x0,
                    zr,
                    table,
                    feats,
                    cst,
                    out,
                    status,
                    kin,
                    cull,
                )
                r = _claim(tickets, v, lo, hi, k > 0)
