"""The numba thread tuner: which count it runs each rollout with, and which it keeps, for given measured rates."""

from __future__ import annotations

import numba
import pytest

from crawler_gym.training import thread_tuner
from crawler_gym.training.thread_tuner import NumbaThreadTuner


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _drive(tuner: NumbaThreadTuner, rates: dict[int, float], rollouts: int, clock: _Clock, steps: int = 1000):
    """Runs ``rollouts`` rollouts whose collection rate depends on the thread count in use; returns the counts."""
    used = []
    for _ in range(rollouts):
        tuner._on_rollout_start()
        n = numba.get_num_threads()
        used.append(n)
        clock.t += steps / rates[n]
        tuner.num_timesteps += steps
        tuner._on_rollout_end()
    return used


@pytest.fixture
def clock(monkeypatch):
    c = _Clock()
    monkeypatch.setattr(thread_tuner.time, "perf_counter", c)
    yield c
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


needs_two = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba allows one thread here")


@needs_two
def test_keeps_more_threads_when_they_collect_faster(clock):
    tuner = NumbaThreadTuner(max_threads=2, probe_every=4, warmup=1)
    used = _drive(tuner, {2: 30_000.0, 1: 20_000.0}, 12, clock)
    assert used[:3] == [2, 2, 1]  # warm-up, then one measurement of each count
    assert tuner.best == 2 and used[3] == 2
    assert used[4] == 1 and used[8] == 1  # the probes of the other count
    assert used.count(1) == 3


@needs_two
def test_falls_back_to_one_thread_when_more_threads_do_not_win_by_the_margin(clock):
    tuner = NumbaThreadTuner(max_threads=2, probe_every=4, margin=1.1)
    used = _drive(tuner, {2: 21_000.0, 1: 20_000.0}, 12, clock)  # 5 % faster: not enough
    assert tuner.best == 1 and used[3] == 1 and used[4] == 2  # a probe of two threads
    assert used.count(2) == 4  # warm-up, first measurement, the probes at rollouts 4 and 8


@needs_two
def test_follows_a_change_of_load(clock):
    tuner = NumbaThreadTuner(max_threads=2, probe_every=2, window=1)
    _drive(tuner, {2: 30_000.0, 1: 20_000.0}, 4, clock)
    assert tuner.best == 2
    _drive(tuner, {2: 5_000.0, 1: 15_000.0}, 4, clock)  # another job now shares the cores
    assert tuner.best == 1
    summary = tuner.summary()
    assert summary["numba_threads"] == 1 and set(summary["median_env_steps_per_s"]) == {"1", "2"}


def test_one_thread_allowed_means_nothing_to_choose(clock):
    tuner = NumbaThreadTuner(max_threads=1)
    assert _drive(tuner, {1: 10_000.0}, 5, clock) == [1] * 5


@pytest.mark.parametrize(
    "kwargs", [{"max_threads": 0}, {"probe_every": 1}, {"window": 0}, {"warmup": -1}, {"margin": 0.9}]
)
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError, match="NumbaThreadTuner needs"):
        NumbaThreadTuner(**kwargs)
