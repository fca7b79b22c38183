"""training.train: smoke run (save, reload, predict), --resume after a kill, config validation; the shipped policy."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

import crawler_gym
from crawler_gym.policies import load_policy, shipped_model
from crawler_gym.sb3 import make_sb3_vec_env
from crawler_gym.training import cli as train_cli
from crawler_gym.training import train

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "ppo_smoke.yaml"
SHIPPED = shipped_model().parent


def _obs(n=4):
    env = make_sb3_vec_env(n, seed=0)
    obs = env.reset()
    env.close()
    return obs


def test_smoke_training_saves_a_model_that_reloads_and_predicts(tmp_path):
    out = tmp_path / "run"
    summary = train_cli.main(["--config", str(SMOKE), "--out", str(out), "--no-progress-bar"])
    for name in (
        "model.zip",
        "vecnormalize.pkl",
        "config.yaml",
        "training_summary.json",
        "best_model/best_model.zip",
        "best_model/vecnormalize.pkl",
        "eval/evaluations.npz",
    ):
        assert (out / name).is_file(), name
    assert list((out / "tb").glob("PPO_1/events.out.tfevents.*"))
    assert sorted(p.name for p in (out / "checkpoints").glob("rl_model_*")) == [
        "rl_model_1024_steps.zip",
        "rl_model_2048_steps.zip",
        "rl_model_vecnormalize_1024_steps.pkl",
        "rl_model_vecnormalize_2048_steps.pkl",
    ]
    assert not list(out.rglob("*.tmp"))
    js = json.loads((out / "training_summary.json").read_text())
    assert js == json.loads(json.dumps(summary))
    assert js["num_timesteps"] == 2048 and js["versions"]["crawler_gym"] == crawler_gym.__version__
    assert js["wall_time_s"] > 0 and js["last_eval"]["success_rate"] is not None
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["total_timesteps"] == 2048 and cfg["n_envs"] == 8 and cfg["env_kwargs"]["step_height_range"]

    pol = load_policy(out / "model.zip")
    assert pol.vecnormalize is not None and pol.vecnormalize.training is False
    obs = _obs()
    act, _ = pol.predict(obs, deterministic=True)
    assert act.shape == (4, 1) and np.all(np.abs(act) <= 1)
    act2, _ = pol.predict(obs, deterministic=True)
    assert np.array_equal(act, act2)
    assert pol.predict(obs[0])[0].shape == (1,)
    assert pol.model.num_timesteps == 2048


@pytest.mark.slow  # a training process killed after its first checkpoints, then resumed
def test_resume_after_a_kill_continues_the_step_count(tmp_path):
    """Kill a long run after its first checkpoints, resume: step count, checkpoint names and logs continue."""
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "training.train",
        "--config",
        str(SMOKE),
        "--out",
        str(out),
        "--total-timesteps",
        "1000000",
        "--no-progress-bar",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not train.find_checkpoints(out):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (out / "model.zip").exists()  # killed before the end
    done = train.find_checkpoints(out)
    k = done[-1][0]
    assert k % 1024 == 0 and k >= 1024
    for _, model_zip, _ in done:  # every complete checkpoint is a valid zip (atomic writes)
        assert zipfile.is_zipfile(model_zip)

    summary = train_cli.main(["--resume", "--out", str(out), "--total-timesteps", str(k + 2048), "--no-progress-bar"])
    assert summary["resumed_from_steps"] == k and summary["num_timesteps"] == k + 2048
    assert summary["session_steps"] == 2048
    names = {p.name for p in (out / "checkpoints").glob("rl_model_*_steps.zip")}
    assert {f"rl_model_{k + 1024}_steps.zip", f"rl_model_{k + 2048}_steps.zip"} <= names
    assert load_policy(out / "model.zip").model.num_timesteps == k + 2048
    assert [p.name for p in (out / "tb").iterdir()] == ["PPO_1"]  # the TensorBoard run continues
    with np.load(out / "eval" / "evaluations.npz") as ev:
        ts = list(ev["timesteps"])
    assert ts == sorted(ts) and ts[-1] == k + 2048


def test_find_checkpoints_ignores_incomplete_ones(tmp_path):
    ck = tmp_path / "checkpoints"
    ck.mkdir()
    for name in (
        "rl_model_100_steps.zip",
        "rl_model_vecnormalize_100_steps.pkl",  # complete
        "rl_model_200_steps.zip",  # its statistics missing
        ".rl_model_300_steps.zip.99.tmp",
        "rl_model_vecnormalize_300_steps.pkl",
    ):
        (ck / name).write_bytes(b"x")
    assert [s for s, _, _ in train.find_checkpoints(tmp_path)] == [100]
    assert train.find_checkpoints(tmp_path / "nothing") == []


def test_resume_without_checkpoints_starts_a_new_run(tmp_path, capsys):
    out = tmp_path / "run"
    summary = train_cli.main(
        ["--config", str(SMOKE), "--out", str(out), "--resume", "--total-timesteps", "1024", "--no-progress-bar"]
    )
    assert summary["resumed_from_steps"] is None and summary["num_timesteps"] == 1024
    assert "no checkpoint" in capsys.readouterr().err


def test_config_validation(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env_id: CrawlerStep-v0\nn_stepz: 64\n")
    with pytest.raises(ValueError, match="n_stepz"):
        train.load_config(bad)
    bad.write_text("env_id: Pendulum-v1\n")
    with pytest.raises(ValueError, match="env_id"):
        train.load_config(bad)
    with pytest.raises(SystemExit):
        train_cli.main(["--config", str(bad), "--out", str(tmp_path / "x")])
    with pytest.raises(SystemExit):
        train_cli.main(["--resume"])  # no --config and no run directory config
    cfg = train.load_config(ROOT / "configs" / "ppo.yaml")
    assert cfg["env_id"] == "CrawlerStep-v0" and cfg["seed"] is not None
    assert callable(train.ppo_kwargs({**cfg, "learning_rate": "lin_3e-4"})["learning_rate"])


# ------------------------------------------------------------------------------------------ the shipped policy
#: The recipe of the shipped default, stage by stage (configs/ppo_tall_stage*.yaml; README "Results"): stage 1,
#: stage 2 from its checkpoint, then stage 3 run three times in a row (8M steps each), each from the previous result.
SHIPPED_STAGES = ["ppo_tall_stage1.yaml", "ppo_tall_stage2.yaml"] + ["ppo_tall_stage3.yaml"] * 3


def test_shipped_policy_files():
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "training_summary.json", "evaluation_summary.json"):
        assert (SHIPPED / name).is_file(), name
        assert (SHIPPED / name).stat().st_size < 2_000_000
    js = json.loads((SHIPPED / "training_summary.json").read_text())
    stages = js["stages"]
    assert [Path(st["config"]).name for st in stages] == SHIPPED_STAGES
    # The summary's totals are its stages' sums (steps exactly, wall time to rounding): no stage left out.
    assert js["num_timesteps"] == sum(st["num_timesteps"] for st in stages) > 0
    assert js["wall_time_s"] == pytest.approx(sum(st["wall_time_s"] for st in stages), abs=5.0)
    assert js["wall_time_s"] <= 70 * 60  # the wall time the README states for the recipe
    # The shipped config is exactly the last stage's committed config, at the seed the summary names.
    cfg = yaml.safe_load((SHIPPED / "config.yaml").read_text())
    committed = train.load_config(ROOT / stages[-1]["config"], {"seed": js["seed"]})
    # Runtime settings (threads, progress bar) do not change the result and may be newer than the shipped file.
    # Keys newer than the file at their neutral default (config.NEUTRAL_DEFAULTS) do not define it either.
    from crawler_gym.training.config import defining

    assert defining(cfg) == defining(committed)
    assert cfg["env_kwargs"]["failure_penalty"] == 0.0 and js["env_id"] == cfg["env_id"] == "CrawlerStep-v0"
    for st in stages[:-1]:  # every earlier stage's config still loads (the recipe can be rerun)
        train.load_config(ROOT / st["config"])
    ev = json.loads((SHIPPED / "evaluation_summary.json").read_text())
    # What `crawler-gym all` and `python -m training.recipes grid` wrote for this very model (README "default policy").
    assert set(ev["crawler_gym_all"]["policies"]) == {"baseline", "ppo_crawler_step"}
    assert ev["gap_grid"]["run"] == "crawler_gym/models/ppo_crawler_step"
    assert ev["gap_grid"]["num_timesteps"] == js["num_timesteps"]


def test_shipped_policy_beats_the_baseline_above_the_static_limit():
    """A regression guard on the shipped model (the full sweep is in `python -m training.evaluate`)."""
    from crawler_gym.evaluation.runner import Scenario, run_episodes, start_gaps
    from crawler_gym.policies import ConstantSpeedPolicy

    pol = load_policy(SHIPPED / "model.zip")
    scen = [Scenario(0.175, (1.44, 1.2), (0.6, 0.5), float(g)) for g in start_gaps(32, seed=7)]
    learned = run_episodes(pol, scen, num_envs=32)["success"].mean()
    base = run_episodes(ConstantSpeedPolicy(), scen, num_envs=32)["success"].mean()
    assert base == 0.0 and learned >= 0.7
    low = [Scenario(h, (1.44, 1.2), (0.6, 0.5), 0.2) for h in (0.10, 0.12, 0.14, 0.16)]
    assert run_episodes(pol, low, num_envs=4)["success"].all()


# ------------------------------------------------------------------------ run folders, validation, short runs
RECURRENT_SMOKE = ROOT / "configs" / "recurrent_ppo_smoke.yaml"


def _snapshot(root: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every file under ``root`` with its size, mtime and content: 'nothing changed on disk'."""
    return {
        str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns, p.read_bytes())
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _refused(argv, capsys) -> str:
    """Run the CLI expecting a user error: exit 2 and exactly one line on stderr (returned)."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        train_cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "run"
    train_cli.main(["--config", str(SMOKE), "--out", str(out), "--no-progress-bar"])
    return out


def test_a_non_empty_run_folder_is_refused_and_left_unchanged(smoke_run, tmp_path, capsys):
    before = _snapshot(smoke_run)
    err = _refused(["--config", str(SMOKE), "--out", str(smoke_run), "--no-progress-bar"], capsys)
    assert "not empty" in err and "--resume" in err and "--overwrite" in err
    assert _snapshot(smoke_run) == before
    # Any non-empty folder, not only a run: the user's files are never replaced silently.
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    _refused(["--config", str(SMOKE), "--out", str(other)], capsys)
    err = _refused(["--config", str(SMOKE), "--out", str(other), "--resume"], capsys)
    assert "run.json" in err and (other / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    _refused(["--config", str(SMOKE), "--out", str(other), "--resume", "--overwrite"], capsys)


def test_overwrite_replaces_the_run(smoke_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(smoke_run, out)
    (out / "stray.txt").write_text("old")
    summary = train_cli.main(
        ["--config", str(SMOKE), "--out", str(out), "--overwrite", "--total-timesteps", "1024", "--no-progress-bar"]
    )
    assert summary["num_timesteps"] == 1024 and not (out / "stray.txt").exists()
    assert [s for s, _, _ in train.find_checkpoints(out)] == [1024]
    assert train.run_status(out)["status"] == "complete"


def test_a_foreign_resume_is_refused(smoke_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(smoke_run, out)
    before = _snapshot(out)
    # Another config (the recurrent smoke net) asked to continue this run.
    err = _refused(["--resume", "--config", str(RECURRENT_SMOKE), "--out", str(out)], capsys)
    assert "another run" in err and "algo" in err and "policy" in err
    # The same config with another seed is another run too.
    err = _refused(["--resume", "--config", str(SMOKE), "--out", str(out), "--seed", "1"], capsys)
    assert "another run" in err and "seed" in err
    assert _snapshot(out) == before
    # A checkpoint this run did not write (copied in from elsewhere) is refused even with the right config.
    ck = out / "checkpoints"
    shutil.copy(ck / "rl_model_2048_steps.zip", ck / "rl_model_4096_steps.zip")
    shutil.copy(ck / "rl_model_vecnormalize_2048_steps.pkl", ck / "rl_model_vecnormalize_4096_steps.pkl")
    before = _snapshot(out)
    err = _refused(["--resume", "--out", str(out), "--total-timesteps", "8192"], capsys)
    assert "rl_model_4096_steps.zip" in err and "not written by this run" in err
    assert _snapshot(out) == before


@pytest.mark.parametrize(
    ("setting", "key"),
    [
        ("env_kwargs.step_heigth_range=[0.1, 0.2]", "step_heigth_range"),
        ("normalize.norm_obz=true", "norm_obz"),
        ("eval.n_eval_episode=3", "n_eval_episode"),
        ("eval.env_kwargs.step_mu_range=[1, 1]", "step_mu_range"),
        ("checkpoint.save_frq=10", "save_frq"),
        ("policy_kwargs.net_arc=[8]", "net_arc"),
        ("n_stepz=64", "n_stepz"),
        ("buffer_size=1000", "buffer_size"),  # a SAC hyperparameter in a PPO config
    ],
)
def test_a_nested_typo_is_one_line_and_writes_nothing(setting, key, tmp_path, capsys):
    out = tmp_path / "run"
    err = _refused(["--config", str(SMOKE), "--out", str(out), "--set", setting], capsys)
    assert key in err and "allowed" in err
    assert not out.exists()


def test_a_typo_in_the_config_file_is_one_line_and_writes_nothing(tmp_path, capsys):
    """A misspelled key inside env_kwargs of a YAML file."""
    cfg = yaml.safe_load(SMOKE.read_text())
    cfg["env_kwargs"]["step_heigth_range"] = cfg["env_kwargs"].pop("step_height_range")
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    err = _refused(["--config", str(bad), "--out", str(out)], capsys)
    assert "env_kwargs" in err and "step_heigth_range" in err and "step_height_range" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "setting",
    [
        "env_kwargs.step_height_range=[0.3, 0.1]",
        "frame_stack=1",
        "n_envs=0",
        "algo=DQN",
        "env_id=CartPole-v1",
        "env_id=Nope-v0",
        "learning_rate=cos_3e-4",
    ],
)
def test_a_bad_value_is_one_line_and_writes_nothing(setting, tmp_path, capsys):
    out = tmp_path / "run"
    err = _refused(["--config", str(SMOKE), "--out", str(out), "--set", setting], capsys)
    assert setting.split("=")[0].split(".")[-1] in err or "algo" in err
    assert not out.exists()


def test_a_short_run_says_its_rounding_and_still_evaluates_and_saves(tmp_path, capsys):
    out = tmp_path / "run"
    capsys.readouterr()
    summary = train_cli.main(
        [
            "--config",
            str(SMOKE),
            "--out",
            str(out),
            "--total-timesteps",
            "1500",
            "--no-progress-bar",
            "--set",
            "eval.eval_freq=100000",
            "--set",
            "checkpoint.save_freq=100000",
        ]
    )
    said = capsys.readouterr().out
    assert "total_timesteps 1500: training ends at 2048 steps (whole rollouts of n_steps 128 x n_envs 8)" in said
    assert summary["num_timesteps"] == 2048 and summary["last_eval"]["num_timesteps"] == 2048
    with np.load(out / "eval" / "evaluations.npz") as ev:
        assert list(ev["timesteps"]) == [2048]  # eval_freq (100k) never came: the end-of-run evaluation
    assert [s for s, _, _ in train.find_checkpoints(out)] == [2048]
    assert (out / "model.zip").is_file() and (out / "vecnormalize.pkl").is_file()
    assert not list(out.rglob("*.tmp"))
    # Resuming a complete run at its length trains nothing, evaluates nothing new and keeps the files valid.
    again = train_cli.main(["--resume", "--out", str(out), "--total-timesteps", "2048", "--no-progress-bar"])
    assert again["session_steps"] == 0 and again["resumed_from_steps"] == 2048
    with np.load(out / "eval" / "evaluations.npz") as ev:
        assert list(ev["timesteps"]) == [2048]


# -------------------------------------------------------------------------------- algorithms, history, callbacks
# SAC (off-policy: replay buffer checkpointed and resumed) in the fast tier; the other two algorithms' runs are slow.
@pytest.mark.parametrize(
    "name", [pytest.param("recurrent_ppo", marks=pytest.mark.slow), "sac", pytest.param("tqc", marks=pytest.mark.slow)]
)
def test_smoke_training_of_each_algorithm(name, tmp_path):
    cfg = train.load_config(ROOT / "configs" / f"{name}_smoke.yaml")
    out = tmp_path / name
    summary = train.train(cfg, out)
    assert summary["algo"] == cfg["algo"] and summary["num_timesteps"] >= cfg["total_timesteps"]
    assert summary["last_eval"]["num_timesteps"] == summary["num_timesteps"]
    cls = train.algo_class(cfg["algo"])
    model = cls.load(out / "model.zip")
    assert type(model).__name__ == cfg["algo"] and model.num_timesteps == summary["num_timesteps"]
    obs = _obs(4)
    act, _ = model.predict(obs, deterministic=True)
    assert act.shape == (4, 1) and np.all(np.abs(act) <= 1)
    assert list((out / "tb").glob(f"{cfg['algo']}_1/events.out.tfevents.*"))
    if name != "recurrent_ppo":  # off-policy: the replay buffer is checkpointed (asked for) and reloaded
        steps = summary["num_timesteps"]
        assert (out / "checkpoints" / f"rl_model_replay_buffer_{steps}_steps.pkl").is_file()
        more = train.train({**cfg, "total_timesteps": steps + 256}, out, resume=True)
        assert more["resumed_from_steps"] == steps and more["num_timesteps"] == steps + 256


def test_hyperparameters_are_checked_against_the_chosen_algorithm(tmp_path):
    raw = yaml.safe_load((ROOT / "configs" / "sac_smoke.yaml").read_text())
    with pytest.raises(ValueError, match=r"unknown config key\(s\) \['n_epochs'\].*SAC hyperparameters"):
        train.resolve_config({**raw, "n_epochs": 3})
    with pytest.raises(ValueError, match="policy must be one of"):
        train.resolve_config({**raw, "policy": "MlpLstmPolicy"})
    assert train.resolve_config({**raw, "algo": "tqc"})["algo"] == "TQC"  # case-insensitive, Zoo names
    ppo = yaml.safe_load(SMOKE.read_text())
    assert train.resolve_config({**ppo, "algo": "ppo_lstm", "policy": "MlpLstmPolicy"})["algo"] == "RecurrentPPO"


def test_frame_stack_gives_the_policy_an_observation_history(tmp_path):
    out = tmp_path / "run"
    argv = ["--config", str(SMOKE), "--out", str(out), "--total-timesteps", "1024"]
    train_cli.main([*argv, "--set", "frame_stack=3", "--no-progress-bar"])
    model = train.algo_class("PPO").load(out / "model.zip")
    single = _obs(1).shape[1]
    assert model.observation_space.shape == (3 * single,)
    assert yaml.safe_load((out / "config.yaml").read_text())["frame_stack"] == 3


def test_callbacks_report_after_each_evaluation_and_can_stop(tmp_path):
    records = []
    summary = train.train(train.load_config(SMOKE), tmp_path / "a", callbacks=[records.append])
    with np.load(tmp_path / "a" / "eval" / "evaluations.npz") as ev:
        logged = [int(t) for t in ev["timesteps"]]
    assert [r["num_timesteps"] for r in records] == [1024, 2048] == logged
    assert all(r["eval_success_rate"] is not None and r["wall_time_s"] > 0 for r in records)
    assert records[-1]["eval_mean_reward"] == pytest.approx(summary["last_eval"]["mean_reward"])
    # A report returning False (a pruned trial) stops the run; it still ends saved.
    stopped = train.train(
        train.load_config(SMOKE, {"total_timesteps": 8192}), tmp_path / "b", callbacks=[lambda r: False]
    )
    assert stopped["num_timesteps"] == 1024 and (tmp_path / "b" / "model.zip").is_file()


def test_env_ids_come_from_the_registry(tmp_path):
    """A variant registered with kwargs (as CrawlerStepRandomized-v0 is) trains with its kwargs under env_kwargs,
    and its constructor's signature is what env_kwargs are checked against."""
    import gymnasium as gym

    spec = gym.spec("CrawlerStep-v0")
    vid = "CrawlerStepTrainTestVariant-v0"
    if vid not in gym.registry:
        gym.register(
            vid,
            entry_point=spec.entry_point,
            vector_entry_point=spec.vector_entry_point,
            max_episode_steps=400,
            kwargs={"step_height_range": (0.11, 0.12)},
        )
    cfg = train.load_config(SMOKE, {"env_id": vid, "env_kwargs": {}})
    venv = train.make_env(cfg, 2, seed=0)
    native = venv.venv.venv
    assert native.config.step_height_range == (0.11, 0.12) and native.max_episode_steps == 400
    venv.reset()
    _, _, _, infos = venv.step(np.zeros((2, 1), np.float32))
    assert set(infos[0]) == {"is_success", "TimeLimit.truncated"}  # TRAIN_INFO_KEYS (no curriculum: no level)
    venv.close()
    venv = train.make_env(cfg, 2, seed=0, env_kwargs={"step_height_range": [0.15, 0.16]})  # config over registry
    assert venv.venv.venv.config.step_height_range == (0.15, 0.16)
    venv.close()
    with pytest.raises(ValueError, match="step_hieght_range"):
        train.load_config(SMOKE, {"env_id": vid, "env_kwargs": {"step_hieght_range": [0.1, 0.2]}})


def test_config_inheritance_and_fingerprint(tmp_path):
    child = train.load_config(RECURRENT_SMOKE)
    base = train.load_config(SMOKE)
    assert child["algo"] == "RecurrentPPO" and child["n_steps"] == base["n_steps"]
    assert child["policy_kwargs"] == {**base["policy_kwargs"], "lstm_hidden_size": 16}
    from crawler_gym.training.config import fingerprint

    assert fingerprint(base) == fingerprint(train.load_config(SMOKE, {"total_timesteps": 99, "verbose": 2}))
    assert fingerprint(base) != fingerprint(train.load_config(SMOKE, {"eval.n_envs": 4}))


def test_the_randomized_variant_trains_with_its_registered_randomization(tmp_path):
    import gymnasium as gym

    assert "CrawlerStepRandomized-v0" in gym.registry, "CrawlerStepRandomized-v0 is not registered"
    out = tmp_path / "run"
    argv = ["--config", str(SMOKE), "--out", str(out), "--total-timesteps", "1024"]
    train_cli.main([*argv, "--no-progress-bar", "--set", "env_id=CrawlerStepRandomized-v0"])
    venv = train.make_env(train.load_config(out / "config.yaml"), 2, seed=0)
    assert venv.venv.venv.config.randomization == gym.spec("CrawlerStepRandomized-v0").kwargs["randomization"]
    venv.close()
    assert train.run_status(out)["env_id"] == "CrawlerStepRandomized-v0"


def test_thread_settings_are_validated_and_recorded(tmp_path):
    """numba_threads / torch_threads must be ints >= 1 (one line naming the key); a run records what it used and
    leaves the process's numba thread count as it found it."""
    import numba

    from crawler_gym.training.config import load_config
    from crawler_gym.training.train import train

    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="numba_threads must be an int >= 1"):
            load_config("configs/ppo_smoke.yaml", {"numba_threads": bad})
    before = numba.get_num_threads()
    summary = train(load_config("configs/ppo_smoke.yaml", {"total_timesteps": 512}), tmp_path / "run")
    assert summary["threads"]["numba_threads"] == 1 and summary["threads"]["OMP_WAIT_POLICY"]
    assert numba.get_num_threads() == before


def test_warm_start_log_std_is_checked_and_applied(tmp_path):
    """The config key is validated; the warm start sets the policy's log std to it (and keeps the saved one
    without it)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from crawler_gym.training.callbacks import WarmStartCallback

    raw = yaml.safe_load((ROOT / "configs" / "ppo_smoke.yaml").read_text())
    for bad in ("x", True, 5.0):
        with pytest.raises(ValueError, match=r"warm_start_log_std must be null or a number in \[-20, 2\]"):
            train.resolve_config({**raw, "warm_start_log_std": bad})
    assert train.resolve_config({**raw, "warm_start_log_std": -2.3})["warm_start_log_std"] == -2.3
    # Its default leaves the fingerprint of a config from before the key (runs made then still resume).
    from crawler_gym.training.config import fingerprint

    cfg = train.resolve_config(raw)
    older = {k: v for k, v in cfg.items() if k != "warm_start_log_std"}
    assert fingerprint(cfg) == fingerprint(older) != fingerprint({**cfg, "warm_start_log_std": -2.3})

    def model():
        venv = VecNormalize(DummyVecEnv([lambda: gym.make("CrawlerStep-v0")]))
        return PPO("MlpPolicy", venv, device="cpu", seed=0)

    src = model()
    with torch.no_grad():
        src.policy.log_std.fill_(-4.0)
    src.save(tmp_path / "model.zip")
    src.get_vec_normalize_env().save(str(tmp_path / "vecnormalize.pkl"))
    for log_std, expect in ((None, -4.0), (-2.3, -2.3)):
        new = model()
        new._setup_learn(1)
        cb = WarmStartCallback(tmp_path, log_std=log_std)
        cb.init_callback(new)
        cb.on_training_start({}, {})
        assert new.policy.log_std.detach().numpy() == pytest.approx([expect])
