"""Recipes as data (``crawler_gym.training.stages``): a two-stage tiny recipe end to end (warm start, selection, the
final folder), resumes after a kill between and inside stages, ``--dry-run``, bad stage keys, and the shipped
default policy's recipe (``configs/ppo_crawler_step.yaml``) against the stage configs and summary it came from."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_training import _refused, _snapshot

from crawler_gym import protocol
from crawler_gym.training import cli as train_cli
from crawler_gym.training import stage_runner, stages
from crawler_gym.training.config import load_config, resolve_config

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "ppo_smoke.yaml"
DEFAULT_RECIPE = ROOT / "configs" / "ppo_crawler_step.yaml"
SHIPPED = ROOT / "crawler_gym" / "models" / "ppo_crawler_step"

#: Two stages of the smoke config: the first with a tiny selection (1 height x 4 gaps), the second on another
#: reward from the first's chosen checkpoint. Short episodes keep the evaluations cheap.
TINY = {
    "base": str(SMOKE),
    "max_episode_steps": 100,
    "stages": [
        {"name": "first", "total_timesteps": 2048, "select": {"heights": [0.15], "gaps": 4}},
        {"name": "second", "env_kwargs": {"failure_penalty": 0.0}, "learning_rate": 1.0e-3, "total_timesteps": 2048},
    ],
}


def _write(path: Path, recipe: dict) -> Path:
    path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    return path


def _state_dict(zip_path: Path) -> dict:
    from stable_baselines3 import PPO

    return {k: v.clone() for k, v in PPO.load(str(zip_path), device="cpu").policy.state_dict().items()}


def _equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(bool((a[k] == b[k]).all()) for k in a)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """The tiny recipe run as a kill between its stages leaves it (stage 1 only), then resumed. Records each
    stage's weights and VecNormalize means at its training start and stage 1's files before the resume."""
    from stable_baselines3.common.callbacks import BaseCallback

    starts: list[dict] = []

    class AtStart(BaseCallback):  # runs after the warm start (run_recipe puts it first)
        def _on_training_start(self) -> None:
            vn = self.model.get_vec_normalize_env()
            starts.append(
                {
                    "weights": {k: v.clone() for k, v in self.model.policy.state_dict().items()},
                    "obs_mean": vn.obs_rms.mean.copy(),
                }
            )

        def _on_step(self) -> bool:
            return True

    root = tmp_path_factory.mktemp("recipe")
    path = _write(root / "tiny.yaml", TINY)
    out = root / "run"
    recipe = stages.load_recipe(path)
    partial = stage_runner.run_recipe(recipe, out, callbacks=[AtStart()], stop_after=1)
    stage1 = out / "stages" / "1_first"
    before = _snapshot(stage1)
    summary = stage_runner.run_recipe(stages.load_recipe(path), out, resume=True, callbacks=[AtStart()])
    return {
        "path": path,
        "out": out,
        "recipe": recipe,
        "partial": partial,
        "stage1_before": before,
        "starts": starts,
        "summary": summary,
    }


def test_a_kill_between_stages_then_resume_keeps_the_finished_stage(tiny_run):
    out = tiny_run["out"]
    assert tiny_run["partial"]["stopped_after"] == "first" and len(tiny_run["starts"]) == 2
    assert _snapshot(out / "stages" / "1_first") == tiny_run["stage1_before"]  # not retrained, not rewritten
    for d in ("1_first", "2_second"):
        for name in ("training_summary.json", "selection.json", "recipe_summary.json", "model.zip"):
            assert (out / "stages" / d / name).is_file(), (d, name)
    assert not list(out.rglob("*.tmp"))


def test_the_second_stage_starts_from_the_first_stages_chosen_checkpoint(tiny_run):
    out = tiny_run["out"]
    sel = json.loads((out / "stages" / "1_first" / "selection.json").read_text())
    chosen = sel["chosen"]
    assert chosen["folder"] == "stages/1_first/selected" and chosen["episodes"] == 4
    ckpt = out / chosen["run"] / "checkpoints" / f"rl_model_{chosen['checkpoint_steps']}_steps.zip"
    assert (out / chosen["folder"] / "model.zip").read_bytes() == ckpt.read_bytes()
    first, second = tiny_run["starts"]
    chosen_weights = _state_dict(out / chosen["folder"] / "model.zip")
    assert _equal(second["weights"], chosen_weights)
    assert not _equal(first["weights"], chosen_weights)  # stage 1 trained: a fresh net is not the chosen one
    assert not _equal(second["weights"], _state_dict(out / "stages" / "2_second" / "model.zip"))  # stage 2 trained
    with open(out / chosen["folder"] / "vecnormalize.pkl", "rb") as fh:
        import pickle

        np.testing.assert_array_equal(second["obs_mean"], pickle.load(fh).obs_rms.mean)
    sel2 = json.loads((out / "stages" / "2_second" / "selection.json").read_text())
    assert sel2["init_from"] == "stages/1_first/selected" and sel2["chosen"]["folder"] == "stages/2_second"


def test_the_final_folder_is_a_loadable_policy_with_the_command_that_made_it(tiny_run):
    from crawler_gym.policies import load_policy
    from crawler_gym.sb3 import make_sb3_vec_env

    out, summary = tiny_run["out"], tiny_run["summary"]
    assert (out / "model.zip").read_bytes() == (out / "stages" / "2_second" / "model.zip").read_bytes()
    pol = load_policy(out)
    env = make_sb3_vec_env(2, seed=0)
    act, _ = pol.predict(env.reset(), deterministic=True)
    env.close()
    assert act.shape == (2, 1) and pol.vecnormalize is not None
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert resolve_config(cfg) == tiny_run["recipe"].stages[1].cfg  # the last stage's resolved config
    js = json.loads((out / "training_summary.json").read_text())
    assert js == json.loads(json.dumps(summary))
    assert js["command"] == f"crawler-gym train --config {tiny_run['path']} --out {out}"
    assert [s["name"] for s in js["stages"]] == ["first", "second"]
    assert [s["num_timesteps"] for s in js["stages"]] == [2048, 2048] and js["num_timesteps"] == 4096
    assert js["wall_time_s"] >= sum(s["wall_time_s"] for s in js["stages"]) > 0
    assert js["stages"][0]["chosen"]["checkpoint_steps"] in (1024, 2048)
    assert js["recipe"]["stages"][0]["select"] == {"heights": [0.15], "gaps": 4}
    assert yaml.safe_load((out / "recipe.yaml").read_text()) == js["recipe"]


def test_a_finished_recipe_is_not_retrained_and_a_changed_one_is_refused(tiny_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(tiny_run["out"], out)
    staged = _snapshot(out / "stages")
    # Plain re-running with --resume (the recipe read back from the folder): every stage is finished.
    summary = train_cli.main(["--out", str(out), "--resume"])
    assert _snapshot(out / "stages") == staged
    assert summary["command"] == tiny_run["summary"]["command"] and summary["num_timesteps"] == 4096
    # Without --resume / --overwrite the folder is refused as a run folder is.
    err = _refused(["--config", str(tiny_run["path"]), "--out", str(out)], capsys)
    assert "not empty" in err and "--resume" in err and "--overwrite" in err
    # A finished stage run with another spec is not taken for this recipe's, and nothing is written.
    everything = _snapshot(out)
    changed = json.loads(json.dumps(TINY))
    changed["stages"][0]["select"]["gaps"] = 5
    err = _refused(["--config", str(_write(tmp_path / "changed.yaml", changed)), "--out", str(out), "--resume"], capsys)
    assert "stage 1 (first)" in err and "another stage spec" in err
    # A later stage whose start is gone (stage 1 unfinished) is not continued from another stage 1.
    (out / "stages" / "1_first" / "selection.json").rename(tmp_path / "selection.json")
    err = _refused(["--config", str(tiny_run["path"]), "--out", str(out), "--resume"], capsys)
    assert "later stages exist" in err and "2_second" in err
    (tmp_path / "selection.json").rename(out / "stages" / "1_first" / "selection.json")
    assert _snapshot(out) == everything
    # --resume on a folder that is no recipe run.
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    err = _refused(["--config", str(tiny_run["path"]), "--out", str(other), "--resume"], capsys)
    assert "recipe_run.json" in err and (other / "notes.txt").read_text() == "keep me"


def test_a_kill_inside_a_stage_resumes_it_from_its_newest_checkpoint(tiny_run, tmp_path):
    """A kill after stage 2's 1024-step checkpoint: its later files never written."""
    out = tmp_path / "run"
    shutil.copytree(tiny_run["out"], out)
    s2 = out / "stages" / "2_second"
    for name in ("selection.json", "training_summary.json", "recipe_summary.json", "model.zip", "vecnormalize.pkl"):
        (s2 / name).unlink()
    for p in (s2 / "checkpoints").glob("rl_model*_2048_steps.*"):
        p.unlink()
    for name in ("model.zip", "training_summary.json"):
        (out / name).unlink()
    stage1 = _snapshot(out / "stages" / "1_first")
    summary = train_cli.main(["--config", str(tiny_run["path"]), "--out", str(out), "--resume"])
    assert _snapshot(out / "stages" / "1_first") == stage1
    s2_summary = json.loads((s2 / "training_summary.json").read_text())
    assert s2_summary["resumed_from_steps"] == 1024 and s2_summary["num_timesteps"] == 2048
    assert summary["num_timesteps"] == 4096 and (out / "model.zip").is_file()


def test_dry_run_prints_the_stages_and_writes_nothing(tiny_run, tmp_path, capsys):
    from crawler_gym.cli import main as crawler_gym_main

    out = tmp_path / "never"
    capsys.readouterr()
    assert crawler_gym_main(["train", "--config", str(tiny_run["path"]), "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert not out.exists()
    lines = text.splitlines()
    assert "2 stages" in lines[0]
    assert lines[1].startswith("  1 first: 2,048 steps") and "init none" in lines[2]
    assert "150 mm x 4 gaps" in lines[2] and f"seed {protocol.VALIDATION_SEED}" in lines[2]
    assert lines[3].startswith("  2 second: 2,048 steps") and "init previous (first)" in lines[4]
    assert "select none" in lines[4] and "env_kwargs.failure_penalty" in lines[5] and "learning_rate" in lines[5]
    # On a run folder it says what each stage's folder holds.
    train_cli.main(["--config", str(tiny_run["path"]), "--out", str(tiny_run["out"]), "--dry-run"])
    assert capsys.readouterr().out.count("[finished]") == 2


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"slect": {}}, ["slect", "select", "allowed", "total_timesteps"]),
        ({"select": {"gapz": 4}}, ["gapz", "gaps", "allowed"]),
        ({"init": "prev"}, ["init", "previous", "none"]),
        ({"select": {"include": ["second"]}}, ["include", "earlier"]),
        ({"env_kwargs": {"step_heigth_range": [0.1, 0.2]}}, ["step_heigth_range", "stage 1 (first)"]),
        ({"max_wall_minutes": 0}, ["max_wall_minutes"]),
        ({"name": "a/b"}, ["name", "a/b"]),
        ({"learning_rate": "lin_3e-4_x"}, ["learning_rate", "lin_<start>_<end>"]),
    ],
)
def test_a_bad_stage_key_or_value_is_one_line_and_writes_nothing(change, named, tmp_path, capsys):
    bad = json.loads(json.dumps(TINY))
    bad["stages"][0].update(change)
    out = tmp_path / "run"
    err = _refused(["--config", str(_write(tmp_path / "bad.yaml", bad)), "--out", str(out)], capsys)
    assert all(n in err for n in named), err
    assert not out.exists()


def test_recipe_level_mistakes_are_one_line(tmp_path, capsys):
    first = json.loads(json.dumps(TINY))
    first["stages"][0]["init"] = "previous"
    err = _refused(["--config", str(_write(tmp_path / "a.yaml", first)), "--out", str(tmp_path / "o")], capsys)
    assert "first stage has no previous" in err
    top = {**json.loads(json.dumps(TINY)), "select": {}}
    err = _refused(["--config", str(_write(tmp_path / "b.yaml", top)), "--out", str(tmp_path / "o")], capsys)
    assert "stage key" in err
    twice = json.loads(json.dumps(TINY))
    twice["stages"][1]["name"] = "first"
    err = _refused(["--config", str(_write(tmp_path / "c.yaml", twice)), "--out", str(tmp_path / "o")], capsys)
    assert "used by an earlier stage" in err
    path = _write(tmp_path / "d.yaml", TINY)
    err = _refused(["--config", str(path), "--out", str(tmp_path / "o"), "--set", "select.gaps=2"], capsys)
    assert "stage keys" in err
    with pytest.raises(ValueError, match="recipe"):
        load_config(path)  # a recipe is no single config
    assert not (tmp_path / "o").exists()


def test_overrides_apply_to_every_stage(tmp_path):
    recipe = stages.load_recipe(_write(tmp_path / "r.yaml", TINY), {"seed": 7, "learning_rate": 5e-4})
    assert [s.cfg["seed"] for s in recipe.stages] == [7, 7]
    assert [s.cfg["learning_rate"] for s in recipe.stages] == [5e-4, 5e-4]  # over stage 2's own 1e-3
    assert "--set seed=7" in stage_runner._command(recipe, tmp_path / "o")


# ------------------------------------------------------------------------------------- the shipped default's recipe
def test_the_default_policys_recipe_is_its_hand_made_chain():
    """configs/ppo_crawler_step.yaml resolves to the stage configs the shipped policy was trained with (the seeds,
    budgets and learning rates of its training summary) and ends at its config.yaml."""
    recipe = stages.load_recipe(DEFAULT_RECIPE)
    assert [s.name for s in recipe.stages] == ["stage1", "stage2", "stage3", "stage3b", "stage3c"]
    assert [s.init for s in recipe.stages] == ["none"] + ["previous"] * 4
    cfgs = [s.cfg for s in recipe.stages]

    def without(cfg: dict, *keys: str) -> dict:
        return {k: v for k, v in cfg.items() if k not in keys}

    one = load_config(ROOT / "configs" / "ppo_tall_stage1.yaml")
    assert without(cfgs[0], "total_timesteps", "learning_rate", "progress_bar") == without(
        one, "total_timesteps", "learning_rate", "progress_bar"
    )
    assert cfgs[0]["seed"] == 0 and one["learning_rate"] == "lin_3.0e-4" and one["total_timesteps"] == 20_000_000
    two = load_config(ROOT / "configs" / "ppo_tall_stage2.yaml", {"seed": 1})
    assert without(cfgs[1], "total_timesteps") == without(two, "total_timesteps")
    three = load_config(ROOT / "configs" / "ppo_tall_stage3.yaml", {"seed": 1})
    shipped_cfg = resolve_config(yaml.safe_load((SHIPPED / "config.yaml").read_text()))
    for cfg in cfgs[2:]:
        assert cfg == three == shipped_cfg

    from crawler_gym.training.config import effective_timesteps

    steps = [effective_timesteps(c) for c in cfgs]
    summary = json.loads((SHIPPED / "training_summary.json").read_text())
    hand = [s["num_timesteps"] for s in summary["stages"]]  # 8,000,000 2,709,952 8,011,776 x 3
    rollout = 64 * 256
    # Stages 1 and 2 stopped mid-rollout by hand (a checkpoint, a wall-clock budget): the same whole updates.
    assert steps[:2] == [hand[0] // rollout * rollout, hand[1] // rollout * rollout] == [7_995_392, 2_703_360]
    assert steps[2:] == hand[2:]
    sel = recipe.stages[-1].select
    assert [s.select for s in recipe.stages[:-1]] == [None] * 4
    assert len(summary["validation"]["gaps_m"]) == protocol.VALIDATION_GAPS
    assert sel == {
        "heights": summary["validation"]["heights_m"],
        "gaps": protocol.VALIDATION_GAPS,
        "seed": summary["validation"]["seed"],
        "env_ids": [protocol.DEFAULT_ENV_ID],
        "include": ["stage3", "stage3b"],
    }


def test_the_cut_schedule_gives_stage_1_the_rates_of_its_planned_run():
    """Stage 1's lin_3.0e-4 over 20M steps, cut at 488 rollouts: lin_3.0e-4_<end> over the cut run gives every
    update the rate the 20M-step schedule gave it (SB3 sets the rate from 1 - steps / total before each update)."""
    from crawler_gym.training.train import algo_kwargs

    cfg = stages.load_recipe(DEFAULT_RECIPE).stages[0].cfg
    lr = algo_kwargs(cfg)["learning_rate"]
    planned = algo_kwargs({**cfg, "learning_rate": "lin_3.0e-4"})["learning_rate"]
    total = cfg["total_timesteps"]
    for k in (1, 100, 488):
        steps = k * 64 * 256
        assert lr(1 - steps / total) == pytest.approx(planned(1 - steps / 20_000_000), rel=1e-12)
    assert planned(0.25) == 0.25 * 3.0e-4  # lin_X is the RL Zoo's form, unchanged


def test_the_default_policys_recipe_dry_runs(tmp_path, capsys):
    capsys.readouterr()
    res = train_cli.main(["--config", str(DEFAULT_RECIPE), "--out", str(tmp_path / "x"), "--dry-run"])
    text = capsys.readouterr().out
    assert res["stages"] == ["stage1", "stage2", "stage3", "stage3b", "stage3c"]
    assert "5 stages" in text and "7,995,392 steps" in text and "8,000,000 steps (-> 8,011,776" in text
    assert "185/190/195 mm x 32 gaps" in text and "with the checkpoints of stage3, stage3b" in text
    assert "total 34,734,080 env steps" in text
    assert not (tmp_path / "x").exists()
