"""Distillation: a student that acts on what a real crawler senses and its recent history, taught by a teacher that
acts on the privileged observation (``privileged_obs=True``: the true state, the crawler's draws, latency, frictions).

DAgger (Ross et al. 2011) as in privileged learning for legged robots (Lee et al. 2020): the student drives a batch
of crawlers (at first mixed with the teacher: each step is the teacher's with probability ``beta``, which falls
linearly to 0), the teacher labels every state visited with its action, and the student is regressed on all labels
gathered so far (a bounded buffer of the newest). The student is an SB3 ``PPO`` ``MlpPolicy`` on a
``VecFrameStack`` of the 9 sensed columns, normalised with the teacher's statistics of those columns: saved as a
run folder (``model.zip``, ``vecnormalize.pkl``, ``config.yaml`` with its ``frame_stack``), it loads with
``load_policy`` like any trained policy (the history handled inside the policy object), and a PPO run can
fine-tune it (``--init``).

    python -m training.distill --teacher runs/ppo_teacher --out runs/student
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from ..cli_args import fail
from ..inference import FrameStack
from .run_folder import CONFIG_FILE, MODEL_FILE, SUMMARY_FILE, VECNORMALIZE_FILE, atomic, save_model, write_text

#: The sensed observation's columns: the first ones of the privileged observation (``privileged.PRIVILEGED_OBS_NAMES``
#: follow them).
N_SENSED = 9
#: The round the student has reached, for a resume (written with the student, atomically, each round).
STATE_FILE = "distill_state.json"


@dataclass(frozen=True)
class DistillConfig:
    """The distillation's settings (the ``python -m training.distill`` options)."""

    #: 0.5 s of history at 50 Hz: longer than the latency (<= 60 ms) and the motor's response to a command.
    frame_stack: int = 25
    #: Crawlers driven at once (one physics batch).
    n_envs: int = 256
    #: Control steps per crawler per round: 16,384 labels a round at 256 crawlers.
    steps_per_round: int = 64
    rounds: int = 300
    #: Rounds over which the teacher's share of the steps falls from 1 to 0 (DAgger's beta).
    beta_rounds: int = 30
    #: Labels kept (the newest): 60 rounds' worth at the defaults.
    buffer_size: int = 1_000_000
    #: Minibatch gradient steps per round, on minibatches drawn from the buffer.
    updates_per_round: int = 64
    batch_size: int = 4096
    learning_rate: float = 1e-3
    #: The student's actor; larger than the teacher's 64 x 64: it must also infer the draws from the history.
    net_arch: tuple[int, ...] = (256, 256)
    seed: int = 0
    #: Env kwargs over the teacher run's (e.g. a narrower height band); ``privileged_obs`` is always on.
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, low in (
            ("frame_stack", 2),
            ("n_envs", 1),
            ("steps_per_round", 1),
            ("rounds", 1),
            ("beta_rounds", 0),
            ("buffer_size", 1),
            ("updates_per_round", 0),
            ("batch_size", 1),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
        if not 0.0 < float(self.learning_rate) <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate!r}")


def beta(round_index: int, beta_rounds: int) -> float:
    """The teacher's share of the steps in round ``round_index`` (0-based): 1 at the start, 0 from ``beta_rounds``."""
    return max(0.0, 1.0 - round_index / beta_rounds) if beta_rounds else 0.0


class LabelBuffer:
    """The newest ``size`` (history, teacher action) pairs, a ring."""

    def __init__(self, size: int, width: int) -> None:
        self.obs = np.zeros((size, width), dtype=np.float32)
        self.act = np.zeros(size, dtype=np.float32)
        self.size, self.count, self._next = size, 0, 0

    def add(self, obs: np.ndarray, act: np.ndarray) -> None:
        for start in range(0, len(obs), self.size):  # a batch larger than the ring keeps its newest rows
            o, a = obs[start : start + self.size], act[start : start + self.size]
            idx = (self._next + np.arange(len(o))) % self.size
            self.obs[idx], self.act[idx] = o, a
            self._next = int((self._next + len(o)) % self.size)
            self.count = min(self.size, self.count + len(o))

    def sample(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        idx = rng.integers(0, self.count, size=n)
        return self.obs[idx], self.act[idx]


def _teacher_run(teacher: Path) -> tuple[Path, dict[str, Any]]:
    """The teacher's model zip and its run's config (``config.yaml`` beside it or one folder up)."""
    zip_path = teacher / MODEL_FILE if teacher.is_dir() else teacher
    if not zip_path.is_file():
        raise ValueError(f"--teacher: no model at {zip_path}")
    for folder in (zip_path.parent, zip_path.parent.parent):
        if (folder / CONFIG_FILE).is_file():
            return zip_path, yaml.safe_load((folder / CONFIG_FILE).read_text()) or {}
    raise ValueError(f"--teacher: no {CONFIG_FILE} beside {zip_path} or one folder up")


def _student_vecnormalize(teacher_vn: Any, n_stack_env: Any) -> Any:
    """A ``VecNormalize`` of the sensed env carrying the teacher's statistics of the sensed columns."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import VecNormalize

    vn = VecNormalize(n_stack_env, norm_obs=True, norm_reward=teacher_vn.norm_reward, clip_obs=teacher_vn.clip_obs)
    rms: Any = RunningMeanStd(shape=(N_SENSED,))
    rms.mean, rms.var, rms.count = (
        teacher_vn.obs_rms.mean[:N_SENSED].copy(),
        teacher_vn.obs_rms.var[:N_SENSED].copy(),
        teacher_vn.obs_rms.count,
    )
    vn.obs_rms, vn.ret_rms = rms, teacher_vn.ret_rms
    vn.training = False
    return vn


def distill(
    teacher: str | Path, out: str | Path, config: DistillConfig, resume: bool = False, command: str | None = None
) -> dict[str, Any]:
    """Train a student of ``teacher`` (a run folder or model zip of a policy on the privileged observation) into
    the run folder ``out``; returns the summary (also ``out/training_summary.json``: ``num_timesteps`` are the env
    steps the student's batch took, each one labelled; ``command`` the command line that ran it). ``resume``
    continues a killed run of the same settings (``rounds`` may grow) from its last round (the label buffer starts
    empty: it refills within a few rounds)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    import crawler_gym  # noqa: F401  (registers the ids)
    from crawler_gym.policies import load_policy

    out = Path(out)
    zip_path, tcfg = _teacher_run(Path(teacher))
    env_id = tcfg.get("env_id", "CrawlerStepRandomized-v0")
    env_kwargs = {**(tcfg.get("env_kwargs") or {}), **config.env_kwargs, "privileged_obs": True}
    max_steps = int(tcfg.get("max_episode_steps", 1000))
    settings = {"teacher": str(zip_path), "env_id": env_id, "env_kwargs": env_kwargs, **asdict(config)}
    settings["net_arch"] = list(config.net_arch)
    state_path = out / STATE_FILE
    start_round, history = 0, []
    if out.is_dir() and any(out.iterdir()):
        if not resume:
            raise ValueError(f"--out {out} is not empty: pass --resume to continue that distillation or another --out")
        if not state_path.is_file():
            raise ValueError(f"--resume: {out} holds no distillation ({STATE_FILE} missing)")
        saved = json.loads(state_path.read_text())
        if {**saved["settings"], "rounds": None} != json.loads(json.dumps({**settings, "rounds": None})):
            raise ValueError(f"--resume: {out} was distilled with other settings; use another --out")
        start_round, history = int(saved["round"]), list(saved["history"])
    out.mkdir(parents=True, exist_ok=True)

    teacher_policy: Any = load_policy(zip_path, backend="sb3")
    tvn = teacher_policy.vecnormalize
    if tvn is None:
        raise ValueError(f"--teacher: no {VECNORMALIZE_FILE} beside {zip_path} (the student takes its statistics)")
    env: Any = gym.make_vec(env_id, num_envs=config.n_envs, max_episode_steps=max_steps, **env_kwargs)
    n_priv = int(env.single_observation_space.shape[0])
    sensed_space = gym.spaces.Box(
        env.single_observation_space.low[:N_SENSED], env.single_observation_space.high[:N_SENSED], dtype=np.float32
    )
    stacked_space = gym.spaces.Box(-np.inf, np.inf, shape=(N_SENSED * config.frame_stack,), dtype=np.float32)

    torch.manual_seed(config.seed)
    student = PPO(
        "MlpPolicy",
        DummyVecEnv([lambda: _Spaces(stacked_space, env.single_action_space)]),  # SB3 builds its nets from an env
        policy_kwargs={"net_arch": {"pi": list(config.net_arch), "vf": [64, 64]}, "activation_fn": torch.nn.Tanh},
        # The value net is not distilled: a PPO fine-tune (--init) trains it.
        seed=config.seed,
        device="cpu",
    )
    with torch.no_grad():  # the teacher's exploration noise: a PPO fine-tune starts where the teacher explored
        student.policy.log_std.copy_(teacher_policy.model.policy.log_std)
    if start_round:
        student.set_parameters(str(out / MODEL_FILE), exact_match=True, device="cpu")
    optim = torch.optim.Adam(student.policy.parameters(), lr=config.learning_rate)
    buffer = LabelBuffer(config.buffer_size, stacked_space.shape[0])
    rng = np.random.default_rng(config.seed + 1_000_003 * start_round)
    stack = FrameStack(config.frame_stack)

    def actor_mean(stacked: np.ndarray) -> Any:  # the Gaussian's mean: the deterministic action before the clip
        dist: Any = student.policy.get_distribution(torch.as_tensor(stacked))
        return dist.distribution.mean.reshape(-1)

    def student_action(stacked: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return np.clip(actor_mean(stacked).numpy(), -1.0, 1.0)

    obs, _ = env.reset(seed=config.seed + 7919 * start_round)
    start = np.ones(config.n_envs, dtype=bool)
    t0 = time.perf_counter() - (history[-1]["wall_s"] if history else 0.0)
    for r in range(start_round, config.rounds):
        b = beta(r, config.beta_rounds)
        ends = successes = 0
        for _ in range(config.steps_per_round):
            norm = np.asarray(tvn.normalize_obs(obs), dtype=np.float32)
            t_act = np.clip(teacher_policy.model.predict(norm, deterministic=True)[0].reshape(-1), -1.0, 1.0)
            hist = stack(norm[:, :N_SENSED], start)
            buffer.add(hist, t_act)
            act = np.where(rng.random(config.n_envs) < b, t_act, student_action(hist))
            obs, _, term, trunc, infos = env.step(act.reshape(-1, 1).astype(np.float32))
            start = term | trunc
            if start.any():
                ends += int(start.sum())
                final = infos.get("final_info", {})
                successes += int(np.sum(np.asarray(final.get("is_success", np.zeros(config.n_envs))) & start))
        losses = []
        for _ in range(config.updates_per_round):
            o, a = buffer.sample(config.batch_size, rng)
            loss = torch.mean((actor_mean(o) - torch.as_tensor(a)) ** 2)
            optim.zero_grad()
            loss.backward()
            optim.step()
            losses.append(loss.item())
        history.append(
            {
                "round": r + 1,
                "beta": b,
                "labels": (r + 1) * config.n_envs * config.steps_per_round,
                "loss": float(np.mean(losses)) if losses else None,
                "episodes": ends,
                "success_rate": successes / ends if ends else None,
                "wall_s": round(time.perf_counter() - t0, 1),
            }
        )
        print(json.dumps(history[-1]), flush=True)
        save_model(student, out / MODEL_FILE)
        write_text(state_path, json.dumps({"round": r + 1, "settings": settings, "history": history}))
    env.close()

    vn = _student_vecnormalize(tvn, DummyVecEnv([lambda: _Spaces(sensed_space, env.single_action_space)]))

    def dump(path: str) -> None:
        with open(path, "wb") as fh:
            pickle.dump(vn, fh)

    atomic(dump, out / VECNORMALIZE_FILE)
    sensed_kwargs = {k: v for k, v in env_kwargs.items() if k != "privileged_obs"}
    student_net = {"net_arch": {"pi": list(config.net_arch), "vf": [64, 64]}, "activation_fn": "tanh"}
    run_cfg = {
        **tcfg,
        "env_kwargs": sensed_kwargs,
        "frame_stack": config.frame_stack,
        "algo": "PPO",
        "policy_kwargs": student_net,
    }
    write_text(out / CONFIG_FILE, yaml.safe_dump(json.loads(json.dumps(run_cfg)), sort_keys=False))
    summary = {
        "teacher": str(zip_path),
        "privileged_columns": n_priv,
        "settings": settings,
        "rounds": len(history),
        "num_timesteps": history[-1]["labels"] if history else 0,
        "wall_time_s": history[-1]["wall_s"] if history else 0.0,
        "history": history,
        "command": command,
    }
    write_text(out / SUMMARY_FILE, json.dumps(summary, indent=1))
    return summary


class _Spaces(gym.Env):
    """A stand-in env of given spaces: what SB3 builds the student's networks and its ``VecNormalize`` on."""

    def __init__(self, observation_space: Any, action_space: Any) -> None:
        self.observation_space, self.action_space = observation_space, action_space
        self._zeros = np.zeros(observation_space.shape, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[np.ndarray, dict[str, Any]]:
        return self._zeros.copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        return self._zeros.copy(), 0.0, True, False, {}

    def close(self) -> None:
        pass


def build_parser() -> argparse.ArgumentParser:
    from ..cli_args import ArgumentParser

    p = ArgumentParser(prog="python -m training.distill", description=__doc__.split("\n\n")[0])
    p.add_argument("--teacher", required=True, help="run folder or model zip of a policy on the privileged observation")
    p.add_argument("--out", required=True, type=Path, help="the student's run folder")
    p.add_argument("--resume", action="store_true", help="continue a killed distillation in --out")
    for f in fields(DistillConfig):
        if f.name in ("env_kwargs", "net_arch"):
            continue
        p.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default)
    p.add_argument("--env-kwargs", metavar="JSON", help="env kwargs over the teacher run's, a JSON object")
    return p


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    try:
        kw = {f.name: getattr(args, f.name) for f in fields(DistillConfig) if f.name not in ("env_kwargs", "net_arch")}
        env_kwargs = json.loads(args.env_kwargs) if args.env_kwargs else {}
        if not isinstance(env_kwargs, dict):
            raise ValueError(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
        command = " ".join(["python -m training.distill", *(sys.argv[1:] if argv is None else argv)])
        cfg = DistillConfig(env_kwargs=env_kwargs, **kw)
        return distill(args.teacher, args.out, cfg, resume=args.resume, command=command)
    except (ValueError, json.JSONDecodeError) as exc:
        fail("python -m training.distill", str(exc))
    raise AssertionError("unreachable")


if __name__ == "__main__":
    main(sys.argv[1:])
