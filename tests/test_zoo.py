"""RL Zoo: hyperparams/*.yml (the Zoo's format) agree with configs/*.yaml, and ``python -m rl_zoo3.train`` trains
with our entry (64 envs, VecNormalize, our env kwargs), not its generic defaults (1 env, no normalisation); with its
evaluation on, ``rl_zoo3.enjoy`` and ``--optimize`` too, each within a timeout (an episode limit that the Zoo's
Monitor cannot see makes its evaluation wait forever)."""

import csv
import importlib.util
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch.nn as nn
import yaml

import crawler_gym  # noqa: F401  (registers the ids)
from crawler_gym.training import train
from crawler_gym.training.config import hyperparameter_names

# rl_zoo3 is only ever imported in the Zoo's own processes: importing it patches gymnasium's TimeLimit for the whole
# interpreter (rl_zoo3/gym_patches.py adds "TimeLimit.truncated" to every info), which would leak into other tests.
needs_zoo = pytest.mark.skipif(
    importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 is not installed (pip install 'crawler_gym[zoo]')"
)
# The tests that run the Zoo's own processes (python -m rl_zoo3.train / enjoy: a training each, 10-30 s) are marked
# slow; the entries' agreement with our configs and the episode limit inside the Zoo's Monitor are the fast tier's.

ROOT = Path(__file__).resolve().parent.parent
#: hyperparams file -> (the Zoo's --algo, our config); the Zoo calls RecurrentPPO ppo_lstm.
PAIRS = {
    "ppo": ("ppo", "ppo"),
    "ppo_history": ("ppo", "ppo_history"),
    "ppo_lstm": ("ppo_lstm", "recurrent_ppo"),
    "sac": ("sac", "sac"),
    "tqc": ("tqc", "tqc"),
}
ENV_IDS = ("CrawlerStep-v0", "CrawlerStepRandomized-v0")
#: Zoo keys that are not constructor arguments of the algorithm.
ZOO_ONLY = {
    "n_envs",
    "n_timesteps",
    "policy",
    "env_kwargs",
    "normalize",
    "monitor_kwargs",
    "policy_kwargs",
    "frame_stack",
}


def _entry(zoo_algo: str, env_id: str) -> dict:
    with open(ROOT / "hyperparams" / f"{zoo_algo}.yml") as fh:
        return yaml.safe_load(fh)[env_id]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("name", sorted(PAIRS))
def test_zoo_entries_match_our_configs(name, env_id):
    zoo_algo, config = PAIRS[name]
    entry = _entry(name, env_id)
    ours = train.load_config(ROOT / "configs" / f"{config}.yaml")
    assert train.algo_class(ours["algo"]).__name__ == train.algo_class(zoo_algo).__name__
    assert entry["n_envs"] == ours["n_envs"]
    assert int(entry["n_timesteps"]) == ours["total_timesteps"]
    assert entry["policy"] == ours["policy"]
    # The episode limit is an env kwarg (gym.make's TimeLimit, inside the Zoo's Monitor), never an env_wrapper.
    assert entry["env_kwargs"] == {**ours["env_kwargs"], "max_episode_steps": ours["max_episode_steps"]}
    assert "env_wrapper" not in entry
    assert eval(entry["normalize"]) == ours["normalize"]
    assert eval(entry["monitor_kwargs"]) == {"info_keywords": ("is_success",)}
    assert eval(entry["policy_kwargs"], {"nn": nn}) == train._policy_kwargs(ours)
    hyper = hyperparameter_names(ours["algo"])
    zoo_hyper = {k: v for k, v in entry.items() if k not in ZOO_ONLY}
    assert set(zoo_hyper) <= hyper
    assert zoo_hyper == {k: v for k, v in ours.items() if k in hyper}
    assert entry.get("frame_stack") == ours["frame_stack"]


def _run(module: str, args: list[str], timeout: float) -> str:
    """``python -m module args`` (a Zoo script) in the repository; its stdout. A hang fails after ``timeout`` s."""
    cmd = [sys.executable, "-m", module, *args]
    try:
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        tail = (exc.stdout or b"")[-3000:]
        pytest.fail(f"{module} did not finish within {timeout} s: {tail!r}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def _zoo(
    algo: str,
    env_id: str,
    steps: int,
    log: Path,
    conf: str | None = None,
    extra: tuple[str, ...] = ("--eval-freq", "-1"),
    timeout: float = 300,
) -> str:
    args = [
        "--algo",
        algo,
        "--env",
        env_id,
        "--gym-packages",
        "crawler_gym",
        "-conf",
        str(ROOT / "hyperparams" / f"{conf or algo}.yml"),
        "-n",
        str(steps),
        "--log-folder",
        str(log),
        "--seed",
        "0",
        "--num-threads",
        "1",
        "--verbose",
        "1",
        *extra,
    ]
    return _run("rl_zoo3.train", args, timeout)


def _load(algo: str, path: Path):
    """A model the Zoo saved, its schedules left unpickled: they are rl_zoo3's (``lin_3.0e-4``), and unpickling
    them would import rl_zoo3 here (see ``needs_zoo``). The tests read the other attributes only."""
    schedules = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    return train.algo_class(algo).load(path, custom_objects=schedules)


@pytest.mark.slow
@needs_zoo
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_zoo_trains_ppo_with_our_entry(env_id, tmp_path):
    assert env_id in gym.registry, f"{env_id} is not registered (crawler_gym/__init__.py)"
    out = _zoo("ppo", env_id, 4096, tmp_path)
    entry = _entry("ppo", env_id)
    assert "Using 64 environments" in out and "Using 'default' hyperparameters" not in out
    assert "Normalization activated: {'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0, 'gamma': 0.995}" in out
    run = tmp_path / "ppo" / f"{env_id}_1"
    model = _load("PPO", run / f"{env_id}.zip")
    # Our entry, not the Zoo's PPO defaults (1 env, n_steps 2048, gamma 0.99, 64x64 tanh from SB3).
    assert model.n_envs == 64 and model.n_steps == 256 and model.gamma == 0.995 and model.batch_size == 4096
    assert model.num_timesteps == 64 * 256  # -n 4096 rounds up to one whole rollout of our entry
    with open(run / env_id / "vecnormalize.pkl", "rb") as fh:
        vn = pickle.load(fh)
    assert vn.norm_obs and vn.norm_reward and vn.clip_obs == 10.0 and vn.gamma == 0.995
    saved = yaml.unsafe_load((run / env_id / "config.yml").read_text())  # the Zoo's OrderedDict dump
    assert dict(saved)["env_kwargs"] == entry["env_kwargs"]
    assert len(list(run.glob("*.monitor.csv"))) == 64


@pytest.mark.slow
@needs_zoo
@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_zoo_reads_our_off_policy_entries(algo, tmp_path):
    """A few hundred steps (before learning_starts): the entry loads and builds the envs it names."""
    out = _zoo(algo, "CrawlerStep-v0", 800, tmp_path)
    assert "Using 32 environments" in out and "'norm_reward': False" in out
    model = _load(algo, tmp_path / algo / "CrawlerStep-v0_1" / "CrawlerStep-v0.zip")
    assert model.n_envs == 32 and model.gamma == 0.995 and model.batch_size == 256 and model.gradient_steps == 2


@pytest.mark.slow
@needs_zoo
def test_the_zoo_stacks_frames_with_our_history_entry(tmp_path):
    out = _zoo("ppo", "CrawlerStep-v0", 4096, tmp_path, conf="ppo_history")
    assert "Stacking 4 frames" in out and "Using 64 environments" in out
    model = _load("PPO", tmp_path / "ppo" / "CrawlerStep-v0_1" / "CrawlerStep-v0.zip")
    single = gym.spec("CrawlerStep-v0").make().observation_space.shape[0]
    assert model.observation_space.shape == (4 * single,)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("name", sorted(PAIRS))
def test_the_episode_limit_sits_inside_the_zoos_monitor(name, env_id):
    """The envs as the Zoo builds them (ExperimentManager.create_envs: the spec's make with env_kwargs, Monitor,
    then any env_wrapper): Monitor sees the 1000-step episodes end, so the Zoo's evaluation counts them."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.monitor import Monitor

    entry = _entry(name, env_id)
    venv = make_vec_env(gym.spec(env_id).make, n_envs=1, seed=0, env_kwargs=entry["env_kwargs"])
    try:
        (monitor,) = venv.envs
        assert isinstance(monitor, Monitor) and isinstance(monitor.env, gym.wrappers.TimeLimit)
        assert monitor.env.spec.max_episode_steps == 1000
        venv.reset()
        for _ in range(1000):  # the belt held still: no climb, tip or back-off, the time limit ends the episode
            _, _, done, infos = venv.step(np.zeros((1, 1), dtype=np.float32))
        assert done[0] and infos[0]["episode"]["l"] == 1000 and infos[0]["TimeLimit.truncated"]
    finally:
        venv.close()


#: The budget of an --optimize trial: the sampled n_steps (2**5-2**12) round it up to one or two rollouts of 1 env,
#: and its one evaluation comes at the end (--n-evaluations 1).
OPTIMIZE_STEPS = 2048
#: The entry at a size for a test (its 64 envs x 256 steps per rollout are not); every other value is the entry's.
SMALL = ("-params", "n_envs:2", "n_steps:64", "batch_size:64")


@pytest.mark.slow
@needs_zoo
def test_the_zoo_evaluates_and_enjoys_our_entry(tmp_path):
    """The Zoo's evaluation on (EvalCallback every 64 steps of the 2 envs, 2 episodes): training finishes, and
    enjoy runs the best model that the evaluation kept."""
    extra = ("--eval-freq", "128", "--eval-episodes", "2", *SMALL)
    _zoo("ppo", "CrawlerStep-v0", 256, tmp_path, extra=extra, timeout=60)
    run = tmp_path / "ppo" / "CrawlerStep-v0_1"
    with np.load(run / "evaluations.npz") as evaluations:
        lengths = evaluations["ep_lengths"]
    # The Zoo builds its evaluation env from --eval-env-kwargs / --env-kwargs only, never from the entry's env_kwargs:
    # here the registered env, whose 1500-step TimeLimit gym.make puts inside Monitor too.
    assert lengths.shape == (2, 2) and (lengths > 0).all() and (lengths <= 1500).all()
    assert (run / "best_model.zip").is_file() and (run / "CrawlerStep-v0" / "vecnormalize.pkl").is_file()
    args = ["--algo", "ppo", "--env", "CrawlerStep-v0", "--gym-packages", "crawler_gym", "-f", str(tmp_path)]
    args += ["--exp-id", "1", "--load-best", "-n", "1000", "--no-render", "--num-threads", "1", "--seed", "0"]
    out = _run("rl_zoo3.enjoy", args, timeout=60)
    # 1000 steps: at least one episode ends (by the time limit at the latest), each within the entry's 1000 steps.
    ends = [int(line.split()[-1]) for line in out.splitlines() if line.startswith("Episode Length")]
    assert ends and all(0 < n <= 1000 for n in ends), out[-2000:]


@pytest.mark.slow
@needs_zoo
def test_the_zoo_optimizes_our_entry(tmp_path):
    """Two random trials of a tiny budget, each evaluated once over 2 episodes, finish and are reported."""
    extra = ("-optimize", "--n-trials", "2", "--n-jobs", "1", "--sampler", "random", "--pruner", "none")
    extra += ("--n-evaluations", "1", "--eval-episodes", "2", "--no-optim-plots", "-params", "n_envs:1")
    _zoo("ppo", "CrawlerStep-v0", OPTIMIZE_STEPS, tmp_path, extra=extra, timeout=60)
    (report,) = (tmp_path / "ppo").glob("report_CrawlerStep-v0_2-trials-*.csv")
    with open(report, newline="") as fh:
        trials = list(csv.DictReader(fh))
    assert [t["state"] for t in trials] == ["COMPLETE", "COMPLETE"]
