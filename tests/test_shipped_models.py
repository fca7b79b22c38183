"""Regression guards on each shipped model: on the protocol's start-gap grid (``protocol.GAP_GRID``, 26 gaps
0.10-0.35 m, 1 cm apart, the paper's concrete step on tile), each model must still climb a height it held when it was
shipped. The tables it was shipped with are in docs/results/ (python -m training.recipes grid); these are their
floors, a few seconds each, with a margin of a few episodes for BLAS/numba rounding differences between machines."""

from __future__ import annotations

import json

import pytest
import yaml

from crawler_gym.evaluation.runner import Scenario, run_episodes
from crawler_gym.policies import MODELS_DIR, load_policy
from crawler_gym.protocol import GAP_GRID as GAPS
from crawler_gym.protocol import PAPER_GROUND_FRICTION as PAPER_GROUND
from crawler_gym.protocol import PAPER_STEP_FRICTION as PAPER_STEP

#: (model folder, env id the model is evaluated on, step height [m], least successes of the 26 gaps, measured).
GUARDS = [
    # The default (the three-stage tall recipe): the height near its goal, and a low step, because two policies of
    # the same recipe (stage-2 seed 2, stage-3 seed 0) wait in front of a 100 mm step until the time limit.
    ("ppo_crawler_step", "CrawlerStep-v0", 0.185, 23, "26/26 (docs/results/grid/ppo_crawler_step_default.json)"),
    ("ppo_crawler_step", "CrawlerStep-v0", 0.10, 24, "26/26 (docs/results/grid/ppo_crawler_step_default.json)"),
    # The robust policy on the nominal world (deterministic) near its top, and on the randomized world at the height
    # of the goal "each perturbation alone >= 80 % at 170 mm" (seed 0: the same 26 draws every run).
    ("crawler_step_robust", "CrawlerStep-v0", 0.185, 23, "26/26 (docs/results/grid/crawler_step_robust_nominal.json)"),
    ("crawler_step_robust", "CrawlerStepRandomized-v0", 0.17, 19, "21/26 (seed 0)"),
    # The student (25-frame history, distilled from crawler_step_teacher) on the randomized world at its 175 mm goal
    # and on the nominal world at 185 mm (its evaluation_summary.json: 81.1 % of 512 crawlers, 23/26 on the grid).
    ("crawler_step_student", "CrawlerStepRandomized-v0", 0.175, 21, "24/26 (seed 0)"),
    ("crawler_step_student", "CrawlerStep-v0", 0.185, 20, "23/26 (evaluation_summary.json, nominal_gap_grid)"),
]


@pytest.mark.parametrize(
    ("name", "env_id", "height", "least", "measured"), GUARDS, ids=[f"{g[0]}-{g[2] * 1e3:g}mm" for g in GUARDS]
)
def test_shipped_model_holds_its_height_on_the_gap_grid(name, env_id, height, least, measured):
    folder = MODELS_DIR / name
    for f in ("model.zip", "vecnormalize.pkl", "config.yaml", "training_summary.json"):
        assert (folder / f).is_file() and (folder / f).stat().st_size < 2_000_000, f
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    assert cfg["env_id"] in ("CrawlerStep-v0", "CrawlerStepRandomized-v0"), cfg["env_id"]
    assert (cfg.get("frame_stack") or 1) == (25 if name == "crawler_step_student" else 1)  # the student's history
    assert json.loads((folder / "training_summary.json").read_text())["num_timesteps"] > 0
    pol = load_policy(folder / "model.zip")
    scen = [Scenario(height, PAPER_STEP, PAPER_GROUND, float(g)) for g in GAPS]
    res = run_episodes(pol, scen, num_envs=len(scen), env_id=env_id, seed=0)
    k = int(res["success"].sum())
    assert k >= least, f"{name}: {k}/26 at {height * 1e3:.1f} mm on {env_id}, shipped with {measured}"
    # A guard that can fail: the same policy far above what it climbs must not succeed.
    high = [Scenario(0.25, PAPER_STEP, PAPER_GROUND, float(g)) for g in GAPS[::5]]
    assert not run_episodes(pol, high, num_envs=len(high), env_id=env_id, seed=0)["success"].any()


#: Terrain models -> (sweep kind, swept value (stair rise [m] / course difficulty), episodes, least successes,
#: measured). ``evaluation.terrain_sweeps.run_sweep`` with seed 0: the episodes' draws (flight length, run, course)
#: are those of the first episodes of the shipped sweep (docs/figures/terrain_*).
TERRAIN_GUARDS = {
    "ppo_crawler_stairs": ("stairs", 0.165, 20, 18, "100/100 (docs/figures/terrain_stairs_success_vs_rise.csv)"),
    # Of course seeds 0-19 at difficulty 1 the shipped policy fails 1 and 18 (as both constant speeds do).
    "ppo_crawler_terrain": ("course", 1.0, 20, 16, "18/20 (docs/figures/terrain_course_success_vs_difficulty.csv)"),
}
#: A value each terrain model must fail at (a guard that can fail): 0/100 for every policy measured.
TERRAIN_TOO_HARD = {"stairs": 0.20, "course": None}


# The course model's 20 episodes on 5 m courses are slow; the stairs model is the fast tier's terrain guard.
@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n == "ppo_crawler_terrain" else n for n in sorted(TERRAIN_GUARDS)],
)
def test_shipped_terrain_model_holds_its_value(name):
    from crawler_gym.evaluation.terrain_sweeps import SWEEPS, run_sweep

    kind, value, episodes, least, measured = TERRAIN_GUARDS[name]
    folder = MODELS_DIR / name
    for f in ("model.zip", "vecnormalize.pkl", "config.yaml", "training_summary.json", "evaluation_summary.json"):
        assert (folder / f).is_file() and (folder / f).stat().st_size < 2_000_000, f
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    assert cfg["env_id"] == SWEEPS[kind][0], cfg["env_id"]
    pol = load_policy(folder / "model.zip")
    (row,) = run_sweep(kind, pol, [value], episodes, seed=0)
    assert row["successes"] >= least, f"{name}: {row['successes']}/{episodes} at {value}, shipped with {measured}"
    if TERRAIN_TOO_HARD[kind] is not None:
        (row,) = run_sweep(kind, pol, [TERRAIN_TOO_HARD[kind]], 8, seed=0)
        assert row["successes"] == 0, row


def test_each_policy_is_shipped_once_and_the_old_tall_name_says_where_it_went():
    import hashlib

    from crawler_gym.policies import RENAMED_MODELS, shipped_model

    digests = {
        d.name: hashlib.sha256((d / "model.zip").read_bytes()).hexdigest()
        for d in MODELS_DIR.iterdir()
        if (d / "model.zip").is_file()
    }
    assert len(set(digests.values())) == len(digests), digests  # no model shipped under two names
    for old, new in RENAMED_MODELS.items():
        assert old not in digests and new in digests
        with pytest.raises(ValueError, match=f"'{old}' is now the default '{new}'"):
            shipped_model(old)
