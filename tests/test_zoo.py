"""RL Zoo: hyperparams/*.yml (the Zoo's format) agree with configs/*.yaml, and ``python -m rl_zoo3.train`` trains
with our entry (64 envs, VecNormalize, our env kwargs), not its generic defaults (1 env, no normalisation)."""

import importlib.util
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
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
    "env_wrapper",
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
    assert entry["env_kwargs"] == ours["env_kwargs"]
    (wrapper,) = entry["env_wrapper"]
    assert wrapper == {"gymnasium.wrappers.TimeLimit": {"max_episode_steps": ours["max_episode_steps"]}}
    assert eval(entry["normalize"]) == ours["normalize"]
    assert eval(entry["monitor_kwargs"]) == {"info_keywords": ("is_success",)}
    assert eval(entry["policy_kwargs"], {"nn": nn}) == train._policy_kwargs(ours)
    hyper = hyperparameter_names(ours["algo"])
    zoo_hyper = {k: v for k, v in entry.items() if k not in ZOO_ONLY}
    assert set(zoo_hyper) <= hyper
    assert zoo_hyper == {k: v for k, v in ours.items() if k in hyper}
    assert entry.get("frame_stack") == ours["frame_stack"]


def _zoo(algo: str, env_id: str, steps: int, log: Path, conf: str | None = None) -> str:
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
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
        "--eval-freq",
        "-1",
        "--num-threads",
        "1",
        "--verbose",
        "1",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


@needs_zoo
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_zoo_trains_ppo_with_our_entry(env_id, tmp_path):
    if env_id not in gym.registry:
        pytest.skip(f"{env_id} is not registered in this checkout")
    out = _zoo("ppo", env_id, 4096, tmp_path)
    entry = _entry("ppo", env_id)
    assert "Using 64 environments" in out and "Using 'default' hyperparameters" not in out
    assert "Normalization activated: {'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0, 'gamma': 0.995}" in out
    run = tmp_path / "ppo" / f"{env_id}_1"
    model = train.algo_class("PPO").load(run / f"{env_id}.zip")
    # Our entry, not the Zoo's PPO defaults (1 env, n_steps 2048, gamma 0.99, 64x64 tanh from SB3).
    assert model.n_envs == 64 and model.n_steps == 256 and model.gamma == 0.995 and model.batch_size == 4096
    assert model.num_timesteps == 64 * 256  # -n 4096 rounds up to one whole rollout of our entry
    with open(run / env_id / "vecnormalize.pkl", "rb") as fh:
        vn = pickle.load(fh)
    assert vn.norm_obs and vn.norm_reward and vn.clip_obs == 10.0 and vn.gamma == 0.995
    saved = yaml.unsafe_load((run / env_id / "config.yml").read_text())  # the Zoo's OrderedDict dump
    assert dict(saved)["env_kwargs"] == entry["env_kwargs"]
    assert len(list(run.glob("*.monitor.csv"))) == 64


@needs_zoo
@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_zoo_reads_our_off_policy_entries(algo, tmp_path):
    """A few hundred steps (before learning_starts): the entry loads and builds the envs it names."""
    out = _zoo(algo, "CrawlerStep-v0", 800, tmp_path)
    assert "Using 32 environments" in out and "'norm_reward': False" in out
    model = train.algo_class(algo).load(tmp_path / algo / "CrawlerStep-v0_1" / "CrawlerStep-v0.zip")
    assert model.n_envs == 32 and model.gamma == 0.995 and model.batch_size == 256 and model.gradient_steps == 2


@needs_zoo
def test_the_zoo_stacks_frames_with_our_history_entry(tmp_path):
    out = _zoo("ppo", "CrawlerStep-v0", 4096, tmp_path, conf="ppo_history")
    assert "Stacking 4 frames" in out and "Using 64 environments" in out
    model = train.algo_class("PPO").load(tmp_path / "ppo" / "CrawlerStep-v0_1" / "CrawlerStep-v0.zip")
    single = gym.spec("CrawlerStep-v0").make().observation_space.shape[0]
    assert model.observation_space.shape == (4 * single,)
