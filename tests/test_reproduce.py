"""Every shipped model carries the one command that trains it from scratch (``reproduce`` in its
``training_summary.json``): its configs exist and resolve, ``crawler-gym train --dry-run`` accepts it, the budget it
records is the recipe's, and a recipe may continue another (``stages: [base, ...]``)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
import yaml

from crawler_gym.policies import MODELS_DIR
from crawler_gym.training import cli as train_cli
from crawler_gym.training import distill, stages
from crawler_gym.training.config import ConfigError, effective_timesteps, load_config, read_config

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.name for p in MODELS_DIR.iterdir() if (p / "model.zip").is_file())


def _reproduce(name: str) -> dict:
    return json.loads((MODELS_DIR / name / "training_summary.json").read_text())["reproduce"]


def _segments(command: str) -> list[list[str]]:
    """The command's parts between ``&&``, each as argv."""
    return [shlex.split(part) for part in command.split("&&")]


def _train_args(argv: list[str]) -> dict[str, str]:
    assert argv[:2] == ["crawler-gym", "train"], argv
    flags = dict(zip(argv[2::2], argv[3::2], strict=True))
    assert set(flags) <= {"--config", "--out", "--seed"}, "from scratch: no resume, overrides or hand-made init"
    return flags


def _planned_steps(config: Path) -> int:
    """The env steps the config trains for: its budgets rounded up to whole rollouts, summed over stages."""
    raw = read_config(config)
    cfgs = [s.cfg for s in stages.load_recipe(config).stages] if stages.is_recipe(raw) else [load_config(config)]
    return sum(effective_timesteps(cfg) or int(cfg["total_timesteps"]) for cfg in cfgs)


def test_every_shipped_model_is_covered():
    assert len(SHIPPED) == 6
    for name in SHIPPED:
        rep = _reproduce(name)
        assert set(rep) == {"command", "env_steps", "note"} and rep["note"]


@pytest.mark.parametrize("name", SHIPPED)
def test_the_command_is_from_scratch_and_its_configs_resolve(name, tmp_path, capsys):
    rep = _reproduce(name)
    segments = _segments(rep["command"])
    train = _train_args(segments[0])
    config = ROOT / train["--config"]
    assert config.is_file(), config
    last = segments[-1]
    assert last[last.index("--out") + 1] == f"runs/{name}"  # the command's last step makes the model's own folder
    assert _planned_steps(config) == rep["env_steps"]
    capsys.readouterr()
    res = train_cli.main(["--config", str(config), "--out", str(tmp_path / "run"), "--dry-run"])
    assert res["dry_run"] is True and not (tmp_path / "run").exists()
    assert f"{rep['env_steps']:,}" in capsys.readouterr().out
    for argv in segments[1:]:  # a distillation after the teacher: its arguments parse and name the teacher's run
        assert argv[:3] == ["python", "-m", "training.distill"], argv
        args = distill.build_parser().parse_args(argv[3:])
        assert args.teacher == train["--out"] and not args.resume


def test_a_recipe_continues_its_base_recipes_stages():
    robust = stages.load_recipe(ROOT / "configs" / "crawler_step_robust.yaml")
    default = stages.load_recipe(ROOT / "configs" / "ppo_crawler_step.yaml")
    assert [s.name for s in robust.stages] == [s.name for s in default.stages] + ["robust"]
    for a, b in zip(robust.stages, default.stages, strict=False):
        assert a.cfg == b.cfg and a.select == b.select
    last = robust.stages[-1]
    assert last.init == "previous"
    # the robust stage is configs/ppo_robust_stage3.yaml, run for the steps the shipped robust run made
    by_hand = load_config(ROOT / "configs" / "ppo_robust_stage3.yaml")
    assert {**last.cfg, "total_timesteps": by_hand["total_timesteps"]} == by_hand
    assert last.select["env_ids"] == ["CrawlerStepRandomized-v0", "CrawlerStep-v0"]


def test_base_stages_without_a_base_recipe_is_one_line(tmp_path):
    (tmp_path / "plain.yaml").write_text(yaml.safe_dump({"algo": "PPO"}))
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"base": "plain.yaml", "stages": ["base", {"name": "more"}]}))
    with pytest.raises(ValueError, match="names 'base', but its base plain.yaml has no stages"):
        read_config(bad)
    # without a base the item is no stage mapping: the recipe's own one-line error
    lone = tmp_path / "lone.yaml"
    lone.write_text(yaml.safe_dump({"algo": "PPO", "stages": ["base"]}))
    with pytest.raises(ConfigError, match="stage 1 must be a mapping"):
        stages.load_recipe(lone)
