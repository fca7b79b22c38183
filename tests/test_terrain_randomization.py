"""Domain randomization of CrawlerStairs-v0 / CrawlerTerrain-v0 (the step env's ``randomization.py``, shared): off
is bitwise the recorded trajectories; draws, their reach into the physics, latency, sensor noise and bias of the
terrain observation (height scan included), options, infos, the registered randomized variants."""

from __future__ import annotations

import numpy as np
from terrain_reference_trajectory import REFERENCE, record

import crawler_gym  # noqa: F401  (registers the envs)


# ------------------------------------------------------------------------------------------ off: v0 unchanged
def test_default_terrain_envs_are_bitwise_the_recorded_reference():
    """Both terrain envs (single and vector, clean and noisy with the curriculum on, through resets) reproduce, bit
    for bit, the trajectories recorded from the code before their domain randomization existed."""
    expected = np.load(REFERENCE)
    got = record()
    assert sorted(got) == sorted(expected.files)
    for key in expected.files:
        assert got[key].dtype == expected[key].dtype and got[key].shape == expected[key].shape, key
        assert got[key].tobytes() == expected[key].tobytes(), (key, np.max(np.abs(got[key] - expected[key])))
