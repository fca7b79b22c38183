"""Process-wide runtime settings that must be in place before the first parallel kernel call.

The compiled kernel runs its batch on numba's OpenMP threads. GNU OpenMP's idle workers spin for a while before
they sleep (``OMP_WAIT_POLICY`` ACTIVE-like by default): alone on a machine that costs nothing, but beside another job
(a second training seed, torch's update) the spinning workers take the cores the other threads need, and both jobs
slow down several times over. ``PASSIVE`` lets idle workers sleep at once; it is read when the OpenMP runtime
starts, i.e. at the first parallel kernel call, so the commands call :func:`configure_threads` first. A value the
user has set is kept. Training also runs the kernel on one numba thread by default (``numba_threads`` in the
training config, :func:`set_numba_threads`): torch's update and any second run share the cores with it.
"""

from __future__ import annotations

import os

#: Environment settings for the OpenMP runtime of the kernel (kept when already set).
OPENMP_ENV = {"OMP_WAIT_POLICY": "PASSIVE"}


def configure_threads() -> dict[str, str]:
    """Set :data:`OPENMP_ENV` where the environment does not set it already; returns the values in effect.

    Takes effect only if no parallel kernel has run in this process yet (the OpenMP runtime reads it at start)."""
    for key, value in OPENMP_ENV.items():
        os.environ.setdefault(key, value)
    return {key: os.environ[key] for key in OPENMP_ENV}


def set_numba_threads(n: int) -> int:
    """``numba.set_num_threads`` with ``n`` capped at what numba allows here (``NUMBA_NUM_THREADS``); returns the
    count in effect. The kernel splits its batch by ``numba.get_num_threads()`` at every call."""
    import numba

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"numba_threads must be an int >= 1, got {n!r}")
    allowed = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    numba.set_num_threads(min(n, allowed))
    return numba.get_num_threads()
