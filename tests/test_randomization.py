"""Domain randomization (crawler_gym.envs.randomization) and the unchanged default CrawlerStep-v0."""

from __future__ import annotations

import numpy as np
from reference_trajectory import REFERENCE, record


def test_default_env_is_bitwise_the_recorded_reference():
    """CrawlerStep-v0 (single and vector, with and without obs_noise, through resets) reproduces, bit for bit,
    the trajectories recorded from the code before these changes."""
    expected = np.load(REFERENCE)
    got = record()
    assert sorted(got) == sorted(expected.files)
    for key in expected.files:
        assert got[key].dtype == expected[key].dtype and got[key].shape == expected[key].shape, key
        assert got[key].tobytes() == expected[key].tobytes(), (key, np.max(np.abs(got[key] - expected[key])))
