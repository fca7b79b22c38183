"""CrawlerStairs-v0 / CrawlerTerrain-v0: check_env, the native vector env against SyncVectorEnv of single envs,
autoreset modes, the height scan against the terrain's NumPy heights, success / failure rules, bad input, rendering,
and a smoke training run of each through ``crawler_gym.training.train``."""

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from test_vector_env import assert_same as _assert_same
from test_vector_env import assert_same_infos as _assert_same_infos

import crawler_gym  # noqa: F401  (registers the ids)
from crawler_gym.envs.crawler_terrain import CrawlerTerrainEnv, CrawlerTerrainVectorEnv
from crawler_gym.envs.terrain_task import TerrainTaskConfig
from crawler_gym.physics import terrain as terrain_mod

IDS = ("CrawlerStairs-v0", "CrawlerTerrain-v0", "CrawlerTerrain-v1")


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_and_spaces(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (23,) and env.observation_space.contains(obs)
    assert info["level"] == 0
    assert env.spec.max_episode_steps == (2000 if "Stairs" in env_id else 3000)


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_matches_sync_vector_env_of_single_envs(env_id):
    """Same obs, rewards, flags and info layout (masks, final_obs / final_info) as gymnasium's SyncVectorEnv over
    gym.make, through time-limit autoresets and (sub-env 0 backing away) failures, with the curriculum on."""
    n, steps = 3, 50
    kw = {"curriculum": True, "max_init_level": 5}
    native = gym.make_vec(env_id, num_envs=n, max_episode_steps=15, **kw)
    assert isinstance(native.unwrapped, CrawlerTerrainVectorEnv)
    same_step = {"autoreset_mode": AutoresetMode.SAME_STEP}
    sync = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="sync", max_episode_steps=15, vector_kwargs=same_step, **kw
    )
    assert isinstance(sync, SyncVectorEnv)
    (a_obs, a_info), (b_obs, b_info) = native.reset(seed=3), sync.reset(seed=3)
    _assert_same(a_obs, b_obs)
    _assert_same_infos(a_info, b_info)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    actions[:, 0] = -1.0
    ends = 0
    for t in range(steps):
        a, b = native.step(actions[t]), sync.step(actions[t])
        for x, y in zip(a[:4], b[:4], strict=True):
            _assert_same(x, y)
        _assert_same_infos(a[4], b[4])
        ends += int(np.sum(a[2] | a[3]))
    assert ends >= 6  # autoresets happened (truncations every 15 steps, sub-env 0 also backs away)


def test_next_step_and_same_step_give_the_same_episodes():
    n = 2
    same = gym.make_vec("CrawlerStairs-v0", num_envs=n, max_episode_steps=10)
    nxt = gym.make_vec("CrawlerStairs-v0", num_envs=n, max_episode_steps=10, autoreset_mode=AutoresetMode.NEXT_STEP)
    o1, _ = same.reset(seed=1)
    o2, _ = nxt.reset(seed=1)
    _assert_same(o1, o2)
    act = np.full((n, 1), 0.5, dtype=np.float32)
    for _ in range(9):
        same.step(act)
        nxt.step(act)
    o1, _, _, tr1, i1 = same.step(act)  # the 10th step: truncated, SAME_STEP resets at once
    o2, _, _, tr2, _ = nxt.step(act)
    assert tr1.all() and tr2.all()
    _assert_same(np.stack(i1["final_obs"]), o2)
    o3, r3, te3, tr3, _ = nxt.step(act)  # NEXT_STEP: this step is the reset
    _assert_same(o1, o3)
    assert not (te3.any() or tr3.any()) and (r3 == 0).all()


def test_disabled_autoreset_needs_a_partial_reset():
    env = CrawlerTerrainVectorEnv(2, kind="stairs", max_episode_steps=2, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    act = np.zeros((2, 1), dtype=np.float32)
    env.step(act)
    env.step(act)
    with pytest.raises(RuntimeError, match="reset_mask"):
        env.step(act)
    env.reset(options={"reset_mask": np.array([True, True])})
    env.step(act)


def test_height_scan_matches_the_terrain_profile():
    """Scan readings = Terrain.height (NumPy) at the scan points minus the CG height, on courses and stairs."""
    for env_id, opts in (("CrawlerTerrain-v0", {"difficulty": 1.0}), ("CrawlerStairs-v0", {"rise": 0.18})):
        env = gym.make(env_id, scan_points=32, scan_length=1.5)
        obs, _ = env.reset(seed=4, options=opts)
        u = env.unwrapped
        for _ in range(200):
            obs, *_ = env.step(np.array([1.0], dtype=np.float32))
            x, z = u.sim.state[0, :2]
            want = u.task.terrains[0].height(x + u.task.scan_offsets) - z
            np.testing.assert_allclose(obs[7:], np.clip(want, -1.5, 1.5).astype(np.float32), rtol=0, atol=1e-6)
            assert obs[6] == pytest.approx(z - float(u.task.terrains[0].height(x)), abs=1e-6)


def test_scan_heights_across_vertical_faces_and_slopes():
    """The compiled height query on hand-computed points: a stair face (the height beyond it), a tread, a slope."""
    from crawler_gym.envs.terrain_task import terrain_heights

    ts = [terrain_mod.stairs(1.0, 3, 0.15, 0.3), terrain_mod.slope(0.5, math.radians(30.0), 2.0)]
    tb = terrain_mod.pack_terrains(ts)
    xs = np.array([[0.5, 1.0, 1.1, 1.3, 1.65, 5.0], [0.0, 0.5, 1.0, 1.5, 2.232, 3.0]])
    out = np.zeros_like(xs)
    terrain_heights(tb.segs, tb.nseg, tb.cells, tb.ncell, tb.x0, xs, out)
    t30 = math.tan(math.radians(30.0))
    np.testing.assert_allclose(out[0], [0.0, 0.15, 0.15, 0.30, 0.45, 0.45], atol=1e-12)
    np.testing.assert_allclose(out[1], [0.0, 0.0, 0.5 * t30, 1.0 * t30, 1.0, 1.0], atol=1e-3)


def test_stairs_success_on_the_top_landing_and_failure_rules():
    env = gym.make("CrawlerStairs-v0")
    env.reset(seed=0, options={"n_steps": 3, "rise": 0.12, "run": 0.35, "start_gap": 0.2})
    for _ in range(2000):
        _, _, term, trunc, info = env.step(np.array([0.2], dtype=np.float32))  # 0.12 m/s
        if term or trunc:
            break
    assert info["is_success"] and info["reward_success"] == 10.0
    assert info["z_position"] > 3 * 0.12  # on the top landing
    assert info["x_position"] > 0.2 + 2 * 0.35
    # Backing away ends the episode as a failure.
    env.reset(seed=1)
    for _ in range(400):
        _, _, term, _, info = env.step(np.array([-1.0], dtype=np.float32))
        if term:
            break
    assert term and info["backed_off"] and not info["is_success"] and info["reward_failure"] == -10.0


def test_course_success_is_reaching_the_goal():
    env = gym.make("CrawlerTerrain-v0", difficulty=0.0, course_length=2.0)
    _, info0 = env.reset(seed=2)
    assert info0["goal_x"] == pytest.approx(3.0) and info0["difficulty"] == 0.0
    progress = 0.0
    for _ in range(3000):
        _, _, term, trunc, info = env.step(np.array([0.5], dtype=np.float32))
        progress += info["reward_forward"]
        if term or trunc:
            break
    assert info["is_success"] and info["x_position"] >= 3.0
    assert progress == pytest.approx(10.0 * info["x_position"], abs=1e-9)  # progress reward sums to 10 per m


def test_tipping_over_at_80_degrees_fails():
    """A 0.2 m stair rise at full speed from a long run-up tips the crawler backwards at some point or not; the
    rule itself: with max_pitch_deg at 5 any climb ends as tipped."""
    env = gym.make("CrawlerStairs-v0", max_pitch_deg=5.0)
    env.reset(seed=0, options={"rise": 0.15})
    for _ in range(1000):
        _, _, term, _, info = env.step(np.array([0.5], dtype=np.float32))
        if term:
            break
    assert term and info["tipped"] and abs(info["pitch"]) > math.radians(5.0)


def test_reset_options_are_applied_and_validated():
    env = gym.make("CrawlerStairs-v0")
    _, info = env.reset(seed=0, options={"n_steps": 4, "rise": 0.17, "run": 0.3, "start_gap": 0.25})
    assert (info["n_steps"], info["rise"], info["run"], info["start_gap"]) == (4, 0.17, 0.3, 0.25)
    with pytest.raises(ValueError, match="difficulty"):
        env.reset(options={"difficulty": 0.5})
    with pytest.raises(ValueError, match="rise"):
        env.reset(options={"rise": 0.9})
    course = gym.make("CrawlerTerrain-v0")
    _, a = course.reset(seed=0, options={"course_seed": 7, "difficulty": 0.4})
    _, b = course.reset(seed=99, options={"course_seed": 7, "difficulty": 0.4})
    assert a == b
    np.testing.assert_array_equal(
        course.unwrapped.task.terrains[0].vertices, terrain_mod.procedural_course(7, 0.4, 5.0).vertices
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "rubble"}, "kind"),
        ({"rise_range": (0.2, 0.1)}, "rise_range"),
        ({"n_steps_range": (0, 3)}, "n_steps_range"),
        ({"difficulty": 1.5}, "difficulty"),
        ({"scan_points": 0}, "scan_points"),
        ({"max_init_level": 10}, "max_init_level"),
        ({"kind": "course", "course_scale": "steep"}, "course_scale"),
        ({"warp": 1}, "unknown argument 'warp'"),
    ],
)
def test_bad_arguments_raise_one_line_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match) as exc:
        CrawlerTerrainEnv(**kwargs)
    assert "\n" not in str(exc.value)


def test_bad_actions_raise():
    env = gym.make("CrawlerTerrain-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, dtype=np.float32))


def test_sensor_noise_per_sub_env_matches_the_single_env():
    kw = {"obs_noise": 0.01, "scan_noise": 0.02}
    venv = CrawlerTerrainVectorEnv(2, kind="course", **kw)
    vo, _ = venv.reset(seed=10)
    for i in range(2):
        o, _ = CrawlerTerrainEnv(kind="course", **kw).reset(seed=10 + i)
        np.testing.assert_array_equal(vo[i], o)
    clean, _ = CrawlerTerrainEnv(kind="course").reset(seed=10)
    assert np.abs(vo[0] - clean).max() > 1e-3


def test_rendering_follows_the_crawler():
    env = gym.make("CrawlerTerrain-v0", render_mode="rgb_array", difficulty=0.5)
    env.reset(seed=0)
    first = env.render()
    for _ in range(400):
        env.step(np.array([1.0], dtype=np.float32))
    later = env.render()
    assert first.shape == later.shape == (400, 640, 3) and first.dtype == np.uint8
    # The camera follows: the crawler's body (dark pixels) stays near 40 % of the width although it drove metres.
    for frame in (first, later):
        dark = np.argwhere(frame.sum(axis=2) < 250)
        assert 0.2 * 640 < np.median(dark[:, 1]) < 0.6 * 640
    venv = gym.make_vec("CrawlerStairs-v0", num_envs=2, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].shape == (400, 640, 3)


def test_config_is_the_one_home_of_defaults():
    env = CrawlerTerrainEnv()
    assert env.config == TerrainTaskConfig()
    venv = CrawlerTerrainVectorEnv(2, kind="course")
    assert venv.config == TerrainTaskConfig(kind="course") and venv.max_episode_steps == 3000


@pytest.mark.parametrize("name", ["stairs", "terrain"])
def test_smoke_training_through_crawler_gym_training(tmp_path, name):
    """A few thousand PPO steps on each env with its config (budgets shrunk), curriculum on."""
    from crawler_gym.training import train

    with open(Path(__file__).resolve().parent.parent / "configs" / f"ppo_{name}.yaml") as fh:
        cfg = yaml.safe_load(fh)
    cfg.update(
        n_envs=8,
        total_timesteps=2048,
        n_steps=128,
        batch_size=256,
        n_epochs=2,
        max_episode_steps=200,
        progress_bar=False,
        verbose=0,
    )
    cfg["policy_kwargs"] = {"net_arch": [32, 32], "activation_fn": "tanh"}
    cfg["eval"].update(n_envs=4, n_eval_episodes=4, eval_freq=1024)
    cfg["checkpoint"] = {"save_freq": 1024}
    summary = train.train(cfg, tmp_path / "run")
    assert summary["num_timesteps"] == 2048
    assert (tmp_path / "run" / "model.zip").is_file()


def test_terrain_sweep_writes_csv_and_png_and_separates_easy_from_hard(tmp_path):
    """The constant-speed baseline climbs 0.10 m flights and fails 0.19 m ones (above its 163 mm one-step limit)."""
    import csv

    from crawler_gym.evaluation import terrain_sweeps as ts

    pols = ts.parse_policies(["constant:0.12"])
    rows = ts.sweep("stairs", pols, tmp_path, values=[0.10, 0.19], episodes=3, seed=0)
    assert [r["successes"] for r in rows] == [3, 0]
    assert rows[1]["tipped"] + rows[1]["backed_off"] + rows[1]["time_limit"] == 3
    lo, hi = rows[0]["ci_low"], rows[0]["ci_high"]
    assert hi == 1.0 and 0.3 < lo < 0.5  # Wilson interval of 3/3
    with open(tmp_path / "success_vs_rise.csv") as fh:
        got = list(csv.DictReader(fh))
    assert list(got[0]) == ["rise_m" if c == "value" else c for c in ts.SWEEP_COLUMNS] and len(got) == 2
    assert (tmp_path / "success_vs_rise.png").stat().st_size > 1000


def test_the_v1_sweep_runs_the_extended_courses_of_the_same_seeds():
    """``course_v1`` sweeps CrawlerTerrain-v1: the course seeds of ``course``, laid out on the extended scale, where
    full speed tips on courses it finishes on -v0."""
    from crawler_gym.evaluation import terrain_sweeps as ts

    assert ts.SWEEPS["course_v1"][0] == "CrawlerTerrain-v1"
    assert gym.spec("CrawlerTerrain-v1").kwargs == {"kind": "course", "course_scale": "extended"}
    (fast,) = ts.parse_policies(["constant:0.45"])
    (v0,) = ts.run_sweep("course", fast.policy, [1.0], 12, seed=0)
    (v1,) = ts.run_sweep("course_v1", fast.policy, [1.0], 12, seed=0)
    assert v1["successes"] <= v0["successes"] - 2 and v1["tipped"] >= 2, (v0, v1)  # measured: 11 vs 8, 4 tipped


def test_terrain_sweep_cli_bad_input_exits_2(tmp_path, capsys):
    from crawler_gym.evaluation import terrain_sweeps as ts

    for argv in (
        ["--env", "stairs", "--episodes", "0"],
        ["--env", "stairs", "--values", "0.9"],
        ["--env", "course", "--policy", "constant:fast"],
        ["--env", "rubble"],
    ):
        with pytest.raises(SystemExit) as exc:
            ts.main([*argv, "--out", str(tmp_path)])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "error" in err
