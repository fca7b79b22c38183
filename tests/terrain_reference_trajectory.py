"""Reference trajectories of ``CrawlerStairs-v0`` / ``CrawlerTerrain-v0``, recorded before their domain
randomization and state copies existed.

``record()`` runs fixed seeds and actions through the single env (clean, and with ``obs_noise`` + ``scan_noise``,
with the curriculum on, through resets) and the native vector env (through autoresets) of both kinds;
``tests/data/crawler_terrain_v0_reference.npz`` holds what the unmodified code (main at bd08785) produced,
re-recorded once (below), so ``test_terrain_randomization`` can show that both envs without ``randomization`` are
still bitwise the same.
Regenerate only on a deliberate, versioned change (``-v1``), or on a change of the kernel's floating-point
rounding that leaves the tasks as they are (then say what moved): ``python tests/terrain_reference_trajectory.py``.
Re-recorded once so, for the kernel's FMA contraction (kernel ``_FAST``): against the recording of bd08785 the
float32 observations (terrain scan included) and the episode ends (``done``) were identical, the float64 states
differed by <= 3.4e-15 and the rewards by <= 1.2e-15.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from _helpers import record_single_run, record_vector_run

import crawler_gym  # noqa: F401  (registers the envs)

IDS = {"stairs": "crawler_gym:CrawlerStairs-v0", "course": "crawler_gym:CrawlerTerrain-v0"}
REFERENCE = Path(__file__).parent / "data" / "crawler_terrain_v0_reference.npz"
NOISE = {"obs_noise": 0.01, "scan_noise": 0.02}


def record_single(env_id: str, noisy: bool, steps: int = 300) -> dict[str, np.ndarray]:
    kw = {**NOISE, "curriculum": True, "max_init_level": 4} if noisy else {}
    env = gym.make(env_id, max_episode_steps=120, **kw)
    actions = np.random.default_rng(123).uniform(-0.2, 1.0, (steps, 1)).astype(np.float32)
    return record_single_run(env, actions, seed=42)


def record_vector(env_id: str, noisy: bool, steps: int = 100, num_envs: int = 4) -> dict[str, np.ndarray]:
    kw = {**NOISE, "curriculum": True, "max_init_level": 4} if noisy else {}
    envs = gym.make_vec(env_id, num_envs=num_envs, max_episode_steps=40, **kw)
    actions = np.random.default_rng(7).uniform(-0.2, 1.0, (steps, num_envs, 1)).astype(np.float32)
    return record_vector_run(envs, actions, seed=3)


def record() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for kind, env_id in IDS.items():
        for name, fn in (("single", record_single), ("vector", record_vector)):
            for tag, noisy in (("clean", False), ("noisy", True)):
                for key, value in fn(env_id, noisy).items():
                    out[f"{kind}_{name}_{tag}_{key}"] = value
    return out


if __name__ == "__main__":
    np.savez_compressed(REFERENCE, **record())
    print(f"wrote {REFERENCE}")
