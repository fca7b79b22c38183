"""Reference trajectories of ``CrawlerStep-v0``, recorded from the code before domain randomization existed.

``record()`` runs fixed seeds and actions through the single env (with and without ``obs_noise``, through
resets) and the native vector env (through autoresets); ``tests/data/crawler_step_v0_reference.npz`` holds
what the unmodified code (commit ad47d3b) produced, re-recorded once (below), so ``test_randomization`` can show
that the default ``CrawlerStep-v0`` is still bitwise the same. Regenerate only on a deliberate, versioned change
(``-v1``), or on a change of the kernel's floating-point rounding that leaves the task as it is (then say what
moved): ``python tests/reference_trajectory.py``. Re-recorded once so, for the kernel's FMA contraction (kernel
``_FAST``): against the recording of ad47d3b the float32 observations and the episode ends (``done``) were
identical, the float64 states differed by <= 1.03e-14 and the rewards by <= 2.3e-15.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from _helpers import record_single_run, record_vector_run

import crawler_gym  # noqa: F401  (registers CrawlerStep-v0)

ENV_ID = "crawler_gym:CrawlerStep-v0"
REFERENCE = Path(__file__).parent / "data" / "crawler_step_v0_reference.npz"


def record_single(obs_noise: float, steps: int = 400) -> dict[str, np.ndarray]:
    env = gym.make(ENV_ID, obs_noise=obs_noise, max_episode_steps=150)
    actions = np.random.default_rng(123).uniform(-0.2, 1.0, (steps, 1)).astype(np.float32)
    return record_single_run(env, actions, seed=42)


def record_vector(obs_noise: float, steps: int = 120, num_envs: int = 8) -> dict[str, np.ndarray]:
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, obs_noise=obs_noise, max_episode_steps=50)
    actions = np.random.default_rng(7).uniform(-0.2, 1.0, (steps, num_envs, 1)).astype(np.float32)
    return record_vector_run(envs, actions, seed=3)


def record() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, fn in (("single", record_single), ("vector", record_vector)):
        for tag, noise in (("clean", 0.0), ("noisy", 0.01)):
            for key, value in fn(noise).items():
                out[f"{name}_{tag}_{key}"] = value
    return out


if __name__ == "__main__":
    np.savez_compressed(REFERENCE, **record())
    print(f"wrote {REFERENCE}")
