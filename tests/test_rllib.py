"""RLlib: its env runners step the native vector env (``gym_env_vectorize_mode="vector_entry_point"``) and assume
NEXT_STEP autoreset. In the env's default SAME_STEP they record episodes one step short without any error, so the
env warns when RLlib builds it in SAME_STEP; docs/ecosystem.md has the setting and the measured lengths.

``python tests/test_rllib.py`` prints the measurement (PPO's env runner on CrawlerStep-v0 in either mode) as JSON;
the test runs it in a subprocess, so that Ray and RLlib never load into the test process.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from crawler_gym import CrawlerStepVectorEnv
from crawler_gym.envs.batched_vector_env import RLLIB_SAME_STEP_WARNING

ROOT = Path(__file__).resolve().parent.parent
#: The time limit of the measurement: short episodes, many of them in a few hundred steps.
EPISODE_STEPS = 50
#: Exit code of the measurement when RLlib cannot be imported (the project installs ray[tune] only).
NO_RLLIB = 77
#: CrawlerStep-v0 with a constant action, for the measurement.
HELD_ID = "CrawlerStepHeld-v0"


def _warned(module: str, **kwargs: Any) -> bool:
    """Whether ``gym.make_vec`` as RLlib's ``SingleAgentEnvRunner.make_env`` calls it, from a function of
    ``module``, warns of SAME_STEP under RLlib."""
    namespace: dict[str, Any] = {"__name__": module, "gym": gym}
    exec(
        "def make(**kwargs):\n"
        "    return gym.make_vec('CrawlerStep-v0', num_envs=2, vectorization_mode='vector_entry_point', **kwargs)\n",
        namespace,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        namespace["make"](**kwargs).close()
    return any(RLLIB_SAME_STEP_WARNING in str(w.message) for w in caught)


def test_an_rllib_env_runner_building_the_env_in_same_step_is_warned():
    # The check is in BatchedVectorEnv._setup, which the terrain envs share.
    runner = "ray.rllib.env.single_agent_env_runner"
    assert _warned(runner)
    assert _warned(runner, autoreset_mode=AutoresetMode.SAME_STEP)
    # The documented setting (the enum or its value) and DISABLED are quiet, and so is every caller outside RLlib.
    for mode in (AutoresetMode.NEXT_STEP, "NextStep", AutoresetMode.DISABLED):
        assert not _warned(runner, autoreset_mode=mode)
    for module in ("__main__", "my_training.ray_rllib_loop", "ray.tune.trainable"):
        assert not _warned(module)


def _hold_still(actions: np.ndarray) -> np.ndarray:
    # A constant action (belt stopped): no crawler climbs, tips or backs off in 50 steps, so every episode is cut
    # by the time limit and its length is exactly what the env runner made of it.
    return np.zeros_like(actions)


def _held_vector_env(num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
    return gym.wrappers.vector.TransformAction(CrawlerStepVectorEnv(num_envs, **kwargs), _hold_still)


def measure_episode_lengths(modes: tuple[AutoresetMode, ...] = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)):
    """Per autoreset mode: the episode lengths RLlib's PPO reports after one training iteration (its metrics) and
    those of 6 whole episodes sampled by its env runner, with the warnings the env gave when RLlib built it."""
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig

    # The env id RLlib is given: CrawlerStep-v0's entry points and limit, its actions held constant. RLlib builds it
    # as it builds CrawlerStep-v0 (gym.make_vec(id, num_envs=..., vectorization_mode=..., **env_config)).
    if HELD_ID not in gym.registry:
        spec = gym.spec("CrawlerStep-v0")
        gym.register(
            HELD_ID,
            entry_point=spec.entry_point,
            vector_entry_point=_held_vector_env,
            max_episode_steps=spec.max_episode_steps,
        )

    ray.init(_node_ip_address="127.0.0.1", num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        out: dict[str, Any] = {}
        for mode in modes:
            config = (
                PPOConfig()
                .environment(HELD_ID, env_config={"max_episode_steps": EPISODE_STEPS, "autoreset_mode": mode})
                .env_runners(num_env_runners=0, num_envs_per_env_runner=2, gym_env_vectorize_mode="vector_entry_point")
                .training(train_batch_size_per_learner=400, minibatch_size=100, num_epochs=1)
                .learners(num_learners=0)
                .debugging(seed=0)
            )
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                algo = config.build_algo()
            try:
                metrics = algo.train()["env_runners"]
                episodes = algo.env_runner.sample(num_episodes=6, explore=False)
                out[mode.name] = {
                    "train_episode_len": [float(metrics[f"episode_len_{k}"]) for k in ("min", "mean", "max")],
                    "sampled_episode_lengths": sorted(int(len(e)) for e in episodes),
                    "warned": any(RLLIB_SAME_STEP_WARNING in str(w.message) for w in caught),
                }
            finally:
                algo.stop()
        return out
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_rllib_records_whole_episodes_in_next_step_only():
    cmd = [sys.executable, str(Path(__file__).resolve())]
    # The timeout is a hang guard: Ray's start takes minutes on a loaded 2-core machine.
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if proc.returncode == NO_RLLIB:
        pytest.skip(proc.stdout.strip())
    assert proc.returncode == 0, proc.stderr[-3000:]
    lengths = json.loads(proc.stdout.strip().splitlines()[-1])
    nxt, same = lengths["NEXT_STEP"], lengths["SAME_STEP"]
    assert nxt["sampled_episode_lengths"] == [EPISODE_STEPS] * 6 and not nxt["warned"]
    assert nxt["train_episode_len"] == [EPISODE_STEPS] * 3
    # SAME_STEP: each sub-env's first episode is whole, every later one a step short (the step that ended the last
    # one returned the next one's first observation, which RLlib takes for a reset). If this fails, RLlib has
    # changed: docs/ecosystem.md and the warning say otherwise.
    assert same["sampled_episode_lengths"] == [EPISODE_STEPS - 1] * 4 + [EPISODE_STEPS] * 2 and same["warned"]
    assert same["train_episode_len"][0] == EPISODE_STEPS - 1


if __name__ == "__main__":
    try:
        import ray.rllib  # noqa: F401
    except ImportError as exc:
        print(f"RLlib cannot be imported ({exc}); pip install 'ray[rllib]'")
        sys.exit(NO_RLLIB)
    print(json.dumps(measure_episode_lengths()))
