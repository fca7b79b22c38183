"""Numba thread count chosen while training runs: the faster of one thread and all of them, measured per rollout.

Whether the kernel's parallel batch pays off depends on what else the machine runs: alone on two cores, two numba
threads collect a rollout faster than one; beside a second training run, one thread each is faster (two runs of two
threads each oversubscribe the cores, and each parallel call waits for its slowest thread). No fixed choice is right
for both, and the load can change during a run, so :class:`NumbaThreadTuner` measures: it times each rollout's
collection (env steps per wall second) under the thread count in use, keeps the faster count, and every
``probe_every`` rollouts collects one rollout with the other count to notice a change of load.

More threads must win by ``margin`` to be chosen: two runs that both use all threads measure each other's
contention in both counts alike, and the margin breaks that tie towards one thread each, the state in which
neither slows the other down.
"""

from __future__ import annotations

import time
from collections import deque
from statistics import median
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


class NumbaThreadTuner(BaseCallback):
    """An SB3 callback that sets ``numba.set_num_threads`` before each rollout to the faster of 1 and ``max_threads``.

    Args:
        max_threads: the larger count tried (None: ``numba.config.NUMBA_NUM_THREADS``, the most numba allows). With
            1 there is nothing to choose and the callback does nothing.
        probe_every: rollouts between two probes of the count not in use.
        window: rollouts per count whose median rate is compared (the latest ones).
        warmup: first rollouts not measured (compilation, first resets).
        margin: the factor by which ``max_threads`` must collect faster than one thread to be chosen.
    """

    def __init__(
        self,
        max_threads: int | None = None,
        probe_every: int = 8,
        window: int = 3,
        warmup: int = 1,
        margin: float = 1.1,
    ) -> None:
        super().__init__(verbose=0)
        import numba

        # numba.config sets its attributes from the environment at import: no static type for them.
        allowed = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        top = allowed if max_threads is None else int(max_threads)
        if top < 1 or probe_every < 2 or window < 1 or warmup < 0 or not margin >= 1.0:
            raise ValueError(
                f"NumbaThreadTuner needs max_threads >= 1, probe_every >= 2, window >= 1, warmup >= 0, margin >= 1, "
                f"got {max_threads}, {probe_every}, {window}, {warmup}, {margin}"
            )
        self.margin = float(margin)
        self.counts = (top, 1) if top > 1 else (1,)
        self.probe_every, self.warmup = int(probe_every), int(warmup)
        self.rates: dict[int, deque[float]] = {c: deque(maxlen=int(window)) for c in self.counts}
        self.best = self.counts[0]
        self.rollouts = 0
        self.history: list[tuple[int, int, float]] = []  # (rollout, thread count, env steps per second)
        self._current = self.best
        self._t0 = 0.0
        self._steps0 = 0

    def _choose(self) -> int:
        if len(self.counts) == 1:
            return self.counts[0]
        unmeasured = [c for c in self.counts if not self.rates[c]]
        if self.rollouts >= self.warmup and unmeasured:
            return unmeasured[0]
        if self.rollouts > self.warmup and self.rollouts % self.probe_every == 0:
            return next(c for c in self.counts if c != self.best)  # probe the other count
        return self.best

    def _on_rollout_start(self) -> None:
        import numba

        self._current = self._choose()
        numba.set_num_threads(self._current)
        self._t0 = time.perf_counter()
        self._steps0 = self.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        wall = time.perf_counter() - self._t0
        steps = self.num_timesteps - self._steps0
        if self.rollouts >= self.warmup and wall > 0 and steps > 0:
            rate = steps / wall
            self.rates[self._current].append(rate)
            self.history.append((self.rollouts, self._current, rate))
            measured = {c: median(r) for c, r in self.rates.items() if r}
            if len(measured) == len(self.counts):
                top = self.counts[0]
                self.best = top if measured[top] > self.margin * measured[1] else 1
            if getattr(self, "model", None) is not None:
                self.logger.record("time/numba_threads", self._current)
        self.rollouts += 1

    def summary(self) -> dict[str, Any]:
        """The count in use, each count's median measured rate and how many rollouts used each (for the summary)."""
        return {
            "numba_threads": self.best,
            "median_env_steps_per_s": {str(c): median(r) for c, r in self.rates.items() if r},
            "rollouts_by_threads": {str(c): sum(1 for _, n, _ in self.history if n == c) for c in self.counts},
        }
