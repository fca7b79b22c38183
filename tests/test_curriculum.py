"""Terrain curriculum: the level rules, levels moving per sub-env on autoreset (up after success, down after
failure), the level fixing the rise / difficulty, single == vector, and the SB3 callback logging the mean level."""

import csv
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import crawler_gym  # noqa: F401
from crawler_gym.envs.crawler_terrain import CrawlerTerrainEnv, CrawlerTerrainVectorEnv
from crawler_gym.envs.curriculum import next_level, update_levels


def test_level_rules():
    rng = np.random.default_rng(0)
    assert next_level(3, True, 10, rng) == 4
    assert next_level(3, False, 10, rng) == 2
    assert next_level(0, False, 10, rng) == 0
    tops = {next_level(9, True, 10, rng) for _ in range(200)}  # solved the top level: a random level
    assert tops == set(range(10))
    # The generator advances by one draw whatever the outcome (sub-envs stay in step with the single env).
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    next_level(2, True, 10, a)
    next_level(2, False, 10, b)
    assert a.random() == b.random()
    rngs = [np.random.default_rng(i) for i in range(3)]
    out = update_levels(np.array([0, 4, 9]), np.array([True, False, False]), 10, rngs)
    np.testing.assert_array_equal(out, [1, 3, 8])


def test_levels_rise_after_successes_and_fall_after_failures_on_autoreset():
    """Easy flights driven at 0.3 m/s succeed (level up on each autoreset); sub-env 1 backs away (level down)."""
    env = CrawlerTerrainVectorEnv(
        2,
        kind="stairs",
        curriculum=True,
        max_init_level=3,
        n_steps_range=(1, 1),
        rise_range=(0.05, 0.10),
        run_range=(0.3, 0.3),
        start_gap_range=(0.1, 0.1),
    )
    _, info = env.reset(seed=0)
    start = env.levels.copy()
    np.testing.assert_allclose(info["rise"], 0.05 + 0.05 * start / 9, atol=1e-12)  # the level fixes the rise
    act = np.array([[0.5], [-1.0]], dtype=np.float32)
    seen = {0: [], 1: []}
    for _ in range(3000):
        _, _, term, trunc, infos = env.step(act)
        for i in np.flatnonzero(term | trunc):
            seen[i].append(
                (
                    bool(infos["final_info"]["is_success"][i]),
                    int(infos["final_info"]["level"][i]),
                    int(infos["level"][i]),
                )
            )
        if len(seen[0]) >= 3 and len(seen[1]) >= 3:
            break
    for ok, old, new in seen[0][:3]:
        assert ok and (new == old + 1 or old == 9)
    for ok, old, new in seen[1][:3]:
        assert not ok and new == max(old - 1, 0)


def test_course_level_fixes_the_difficulty_and_options_override_it():
    env = CrawlerTerrainEnv(kind="course", curriculum=True, n_levels=5, max_init_level=4)
    _, info = env.reset(seed=1)
    assert info["difficulty"] == pytest.approx(info["level"] / 4)
    _, info = env.reset(options={"level": 2})
    assert info["level"] == 2 and info["difficulty"] == pytest.approx(0.5)


def test_single_env_levels_match_the_vector_env():
    """Sub-env i seeded s + i follows the single env seeded s + i through curriculum moves."""
    kw = dict(kind="stairs", curriculum=True, max_init_level=4, n_steps_range=(1, 1), rise_range=(0.05, 0.2))
    venv = CrawlerTerrainVectorEnv(2, max_episode_steps=30, **kw)
    singles = [gym.wrappers.TimeLimit(CrawlerTerrainEnv(**kw), 30) for _ in range(2)]
    vo, vi = venv.reset(seed=7)
    levels = [[int(vi["level"][i])] for i in range(2)]
    s_levels = []
    for i, e in enumerate(singles):
        o, info = e.reset(seed=7 + i)
        np.testing.assert_array_equal(o, vo[i])
        s_levels.append([info["level"]])
    act = np.array([[0.8], [-1.0]], dtype=np.float32)
    for _ in range(100):
        _, _, te, tr, infos = venv.step(act)
        for i in np.flatnonzero(te | tr):
            levels[i].append(int(infos["level"][i]))
    for i, e in enumerate(singles):
        for _ in range(100):
            _, _, te, tr, info = e.step(act[i])
            if te or tr:
                _, info = e.reset()
                s_levels[i].append(info["level"])
    assert levels == s_levels and sum(len(v) for v in levels) >= 6


def test_curriculum_callback_logs_the_mean_level_to_the_logger(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from crawler_gym.envs.curriculum import CurriculumLogCallback
    from crawler_gym.sb3 import CrawlerVecEnv

    native = gym.make_vec("CrawlerStairs-v0", num_envs=4, max_episode_steps=40, curriculum=True, max_init_level=6)
    venv = CrawlerVecEnv(env=native, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=1, policy_kwargs={"net_arch": [16]}, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    cb = CurriculumLogCallback()
    model.learn(512, callback=cb)
    model.logger.close()  # the CSV writer's file (else a ResourceWarning lands in a later test)
    assert len(cb.history) == 2  # one record per rollout
    levels = native.unwrapped.levels
    assert cb.history[-1][1] == pytest.approx(levels.mean())
    with open(tmp_path / "progress.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["curriculum/mean_level"]) == pytest.approx(cb.history[-1][1])
    assert float(rows[-1]["curriculum/mean_difficulty"]) == pytest.approx(cb.history[-1][1] / 9)


@pytest.mark.slow  # two training runs; the callback test above is the fast tier's
def test_training_with_a_curriculum_logs_its_levels(tmp_path):
    """training.train on a curriculum env adds the level callback itself: the mean level per rollout goes to
    TensorBoard (curriculum/mean_level) and to the training summary."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from crawler_gym.training import train

    smoke = Path(__file__).resolve().parent.parent / "configs" / "ppo_smoke.yaml"
    cfg = train.load_config(
        smoke,
        {
            "env_id": "CrawlerStairs-v0",
            "env_kwargs": {"curriculum": True},
            "max_episode_steps": 60,
            "total_timesteps": 2048,
            "eval": {"env_kwargs": {"curriculum": False}, "n_eval_episodes": 4},
        },
    )
    summary = train.train(cfg, tmp_path / "run")
    history = summary["curriculum_mean_level"]
    assert [t for t, _ in history] == [1024, 2048]  # 8 envs x 128 steps a rollout
    assert all(0.0 <= m <= 9.0 for _, m in history)
    (event_file,) = (tmp_path / "run" / "tb").rglob("events.out.tfevents.*")
    acc = EventAccumulator(str(event_file))
    acc.Reload()
    logged = [(e.step, e.value) for e in acc.Scalars("curriculum/mean_level")]
    assert [s for s, _ in logged] == [t for t, _ in history]
    assert [v for _, v in logged] == pytest.approx([m for _, m in history])
    # Off by default: the step task has no levels and no record.
    assert train.train(train.load_config(smoke), tmp_path / "plain")["curriculum_mean_level"] is None
