"""Train a PPO policy on CrawlerStep-v0 (Stable-Baselines3, native batched env).

    python -m training.train --config configs/ppo.yaml [--total-timesteps N] [--out DIR] [--resume] [--seed S]

The config is RL-Zoo style YAML (see ``configs/ppo.yaml``): ``env_id``, ``env_kwargs``, ``n_envs``, ``seed``,
``total_timesteps``, ``policy``, ``policy_kwargs``, the PPO hyperparameters as top-level keys (``n_steps``,
``batch_size``, ``gamma``, ..., ``learning_rate`` may be ``lin_3e-4`` for a linear decay), ``normalize``
(``VecNormalize`` kwargs), ``eval`` (``EvalCallback`` settings and the eval env's ``env_kwargs`` overrides) and
``checkpoint`` (``save_freq`` in env steps).

The crawlers of all ``n_envs`` run in one physics batch (``crawler_gym.sb3.CrawlerVecEnv`` over the native
``CrawlerStepVectorEnv``), wrapped in ``VecMonitor`` and ``VecNormalize``. The run directory gets:

    config.yaml              the resolved config (CLI overrides applied)
    model.zip                the final model, vecnormalize.pkl beside it
    best_model/              EvalCallback's best model (by mean eval reward) with its vecnormalize.pkl
    checkpoints/             rl_model_<steps>_steps.zip + rl_model_vecnormalize_<steps>_steps.pkl (atomic writes)
    eval/evaluations.npz     EvalCallback log (rewards, lengths, successes)
    tb/                      TensorBoard logs
    training_summary.json    versions, steps, wall time, fps, last eval success rate

``--resume`` continues from the newest checkpoint of the run directory (model and VecNormalize statistics,
``reset_num_timesteps=False``: the step count, the checkpoint names and the TensorBoard curves continue).
"""

from __future__ import annotations

import argparse
import copy
import inspect
import json
import os
import platform
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: Files of a finished run (beside each other, as ``crawler_gym.policies.load_policy`` expects them).
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.yaml"
SUMMARY_FILE = "training_summary.json"
CHECKPOINT_DIR = "checkpoints"
CHECKPOINT_PREFIX = "rl_model"
PROGRESS_FILE = "progress.json"

ENV_IDS = ("CrawlerStep-v0", "crawler_gym:CrawlerStep-v0")

#: Top-level config keys besides the PPO hyperparameters, with their defaults.
DEFAULTS: dict[str, Any] = {
    "env_id": "CrawlerStep-v0",
    "env_kwargs": {},
    "max_episode_steps": None,  # None: the registered limit (1500)
    "n_envs": 64,
    "seed": 0,
    "total_timesteps": 1_000_000,
    "policy": "MlpPolicy",
    "policy_kwargs": {},
    "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
    "eval": {
        "n_envs": 32,
        "n_eval_episodes": 128,
        "eval_freq": 100_000,  # env steps (summed over the envs)
        "deterministic": True,
        "seed": None,  # None: seed + 10_000
        "env_kwargs": {},  # overrides of env_kwargs for the eval env
    },
    "checkpoint": {"save_freq": 100_000},  # env steps (summed over the envs)
    "progress_bar": True,
    "device": "cpu",
    "torch_threads": 1,
    "verbose": 1,
}
#: PPO constructor arguments a config may set (everything but policy, env and the ones set here).
_NOT_HYPERPARAMS = {
    "self",
    "policy",
    "env",
    "policy_kwargs",
    "tensorboard_log",
    "seed",
    "device",
    "verbose",
    "_init_setup_model",
    "stats_window_size",
}


def ppo_hyperparameter_names() -> set[str]:
    from stable_baselines3 import PPO

    return set(inspect.signature(PPO.__init__).parameters) - _NOT_HYPERPARAMS


# ------------------------------------------------------------------------------------------------------ config
def load_config(path: str | Path) -> dict[str, Any]:
    """The YAML config at ``path`` merged over ``DEFAULTS`` (nested dicts ``normalize``, ``eval``, ``checkpoint``
    key by key) and validated."""
    with open(path) as fh:
        raw = yaml.safe_load(fh) or {}
    if not isinstance(raw, dict):
        raise ValueError(f"config {path}: expected a mapping at the top level, got {type(raw).__name__}")
    return resolve_config(raw, source=str(path))


def resolve_config(raw: dict[str, Any], source: str = "config") -> dict[str, Any]:
    cfg = copy.deepcopy(DEFAULTS)
    hyper = ppo_hyperparameter_names()
    unknown = sorted(set(raw) - set(DEFAULTS) - hyper)
    if unknown:
        raise ValueError(
            f"{source}: unknown config keys {unknown}; allowed: {sorted(DEFAULTS)} and the PPO hyperparameters "
            f"{sorted(hyper)}"
        )
    for key, value in raw.items():
        if key in ("normalize", "eval", "checkpoint") and value is not None:
            if not isinstance(value, dict):
                raise ValueError(f"{source}: {key} must be a mapping, got {value!r}")
            extra = sorted(set(value) - set(cfg[key])) if key != "normalize" else []
            if extra:
                raise ValueError(f"{source}: unknown {key} keys {extra}; allowed: {sorted(cfg[key])}")
            cfg[key].update(value)
        else:
            cfg[key] = value
    if cfg["env_id"] not in ENV_IDS:
        raise ValueError(
            f"{source}: env_id must be one of {ENV_IDS} (the adapter is CrawlerStep's), got {cfg['env_id']!r}"
        )
    for key in ("n_envs", "total_timesteps"):
        v = cfg[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{source}: {key} must be a positive int, got {v!r}")
    for key in ("env_kwargs", "policy_kwargs"):
        if not isinstance(cfg[key] or {}, dict):
            raise ValueError(f"{source}: {key} must be a mapping, got {cfg[key]!r}")
        cfg[key] = dict(cfg[key] or {})
    return cfg


def _schedule(value: Any, name: str) -> Any:
    """``lin_X`` (RL Zoo notation): linear decay from X to 0 over training; numbers pass through."""
    if isinstance(value, str):
        m = re.fullmatch(r"lin_([0-9.eE+-]+)", value.strip())
        if not m:
            raise ValueError(f"{name} must be a number or 'lin_<number>', got {value!r}")
        start = float(m.group(1))
        return lambda progress_remaining: progress_remaining * start
    return value


def _policy_kwargs(cfg: dict[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    kw = copy.deepcopy(cfg["policy_kwargs"])
    act = kw.get("activation_fn")
    if isinstance(act, str):
        names = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU}
        if act.lower() not in names:
            raise ValueError(f"policy_kwargs.activation_fn must be one of {sorted(names)}, got {act!r}")
        kw["activation_fn"] = names[act.lower()]
    return kw


def ppo_kwargs(cfg: dict[str, Any]) -> dict[str, Any]:
    """The PPO hyperparameters of ``cfg`` (schedules resolved)."""
    hyper = ppo_hyperparameter_names()
    kw = {k: v for k, v in cfg.items() if k in hyper}
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kw:
            kw[key] = _schedule(kw[key], key)
    return kw


# -------------------------------------------------------------------------------------------------------- envs
def make_env(cfg: dict[str, Any], n_envs: int, seed: int | None, env_kwargs: dict[str, Any] | None = None):
    """``VecMonitor(CrawlerVecEnv(n_envs))``: one physics batch, episode statistics for the logger."""
    from stable_baselines3.common.vec_env import VecMonitor

    from crawler_gym.envs.crawler_step import MAX_EPISODE_STEPS
    from crawler_gym.sb3 import make_sb3_vec_env

    kw = dict(cfg["env_kwargs"] if env_kwargs is None else env_kwargs)
    for key, value in list(kw.items()):
        if isinstance(value, list):
            kw[key] = tuple(value)  # YAML lists -> the env's (low, high) pairs
    steps = cfg["max_episode_steps"] or MAX_EPISODE_STEPS
    venv = make_sb3_vec_env(n_envs, seed=seed, max_episode_steps=int(steps), **kw)
    return VecMonitor(venv, info_keywords=("is_success",))


def eval_env_kwargs(cfg: dict[str, Any]) -> dict[str, Any]:
    return {**cfg["env_kwargs"], **(cfg["eval"].get("env_kwargs") or {})}


# -------------------------------------------------------------------------------------------------- callbacks
def _atomic(save, path: str | Path) -> None:
    """Run ``save(tmp)`` then move ``tmp`` over ``path`` (same folder: an atomic rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        save(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _save_model(model, path: str | Path) -> None:
    def save(tmp: str) -> None:
        with open(tmp, "wb") as fh:  # a file object: SB3 must not append ".zip" to the temporary name
            model.save(fh)

    _atomic(save, path)


def _callbacks():
    """The callback classes (imported lazily: SB3 and torch load only when training)."""
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class AtomicCheckpointCallback(CheckpointCallback):
        """SB3's ``CheckpointCallback`` writing each file to a temporary name first and renaming it, VecNormalize
        statistics before the model, so a kill never leaves a truncated checkpoint and every model checkpoint has
        its statistics. Also records the cumulative wall time per checkpoint (``progress.json``) for resumes."""

        def __init__(self, *args, wall_offset: float = 0.0, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.wall_offset = wall_offset
            self.t_start = time.perf_counter()

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                vn = self.model.get_vec_normalize_env()
                if self.save_vecnormalize and vn is not None:
                    _atomic(vn.save, self._checkpoint_path("vecnormalize_", extension="pkl"))
                _save_model(self.model, self._checkpoint_path(extension="zip"))
                progress_path = Path(self.save_path) / PROGRESS_FILE
                progress = json.loads(progress_path.read_text()) if progress_path.is_file() else {}
                progress[str(self.num_timesteps)] = self.wall_offset + time.perf_counter() - self.t_start
                _atomic(lambda p: Path(p).write_text(json.dumps(progress, indent=1)), progress_path)
                if self.verbose >= 2:
                    print(f"Saved checkpoint at {self.num_timesteps} steps")
            return True

    class SaveVecNormalizeCallback(BaseCallback):
        """``callback_on_new_best`` of ``EvalCallback``: the VecNormalize statistics beside ``best_model.zip``
        (SB3 saves only the model there)."""

        def __init__(self, save_path: str | Path) -> None:
            super().__init__()
            self.save_path = Path(save_path)

        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                self.save_path.mkdir(parents=True, exist_ok=True)
                _atomic(vn.save, self.save_path / VECNORMALIZE_FILE)
            return True

    return AtomicCheckpointCallback, SaveVecNormalizeCallback


# ----------------------------------------------------------------------------------------------------- resume
_CKPT_RE = re.compile(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip")


def find_checkpoints(run_dir: str | Path) -> list[tuple[int, Path, Path]]:
    """(steps, model zip, vecnormalize pkl) of every complete checkpoint in ``run_dir``, oldest first."""
    ckpt = Path(run_dir) / CHECKPOINT_DIR
    out = []
    for p in ckpt.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip") if ckpt.is_dir() else ():
        m = _CKPT_RE.fullmatch(p.name)
        if m:
            steps = int(m.group(1))
            vn = ckpt / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl"
            if vn.is_file():
                out.append((steps, p, vn))
    return sorted(out)


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import crawler_gym

    return {
        "crawler_gym": crawler_gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


# ------------------------------------------------------------------------------------------------------- train
def train(cfg: dict[str, Any], out: str | Path, resume: bool = False) -> dict[str, Any]:
    """Train (or resume) PPO with ``cfg`` into ``out``; returns the training summary."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(cfg["torch_threads"]))
    n_envs, seed, total = cfg["n_envs"], cfg["seed"], cfg["total_timesteps"]
    tb_dir = out / "tb"
    checkpoints = find_checkpoints(out) if resume else []
    if resume and not checkpoints:
        print(f"--resume: no checkpoint in {out / CHECKPOINT_DIR}: starting a new run", file=sys.stderr)

    venv = make_env(cfg, n_envs, seed)
    wall_offset = 0.0
    resumed_from = None
    if checkpoints:
        steps, model_path, vn_path = checkpoints[-1]
        env = VecNormalize.load(str(vn_path), venv)
        env.training = True
        model = PPO.load(str(model_path), env=env, device=cfg["device"], tensorboard_log=str(tb_dir))
        # PPO.load restores the model's seed-free state; reseed the env stream so a resumed run does not replay the
        # first episodes of the original one.
        venv.seed(seed + steps)
        resumed_from = steps
        progress_path = out / CHECKPOINT_DIR / PROGRESS_FILE
        if progress_path.is_file():
            wall_offset = float(json.loads(progress_path.read_text()).get(str(steps), 0.0))
        print(f"resuming from {model_path.name} ({steps} steps)")
    else:
        env = VecNormalize(venv, **{"gamma": cfg.get("gamma", 0.99), **cfg["normalize"]})
        model = PPO(
            cfg["policy"],
            env,
            policy_kwargs=_policy_kwargs(cfg),
            tensorboard_log=str(tb_dir),
            seed=seed,
            device=cfg["device"],
            verbose=int(cfg["verbose"]),
            **ppo_kwargs(cfg),
        )
    with open(out / CONFIG_FILE, "w") as fh:
        yaml.safe_dump(cfg, fh, sort_keys=False)

    # Evaluation: its own env batch and VecNormalize (statistics synced from training at each evaluation, frozen).
    ev = cfg["eval"]
    eval_seed = ev["seed"] if ev["seed"] is not None else seed + 10_000
    eval_venv = VecNormalize(
        make_env(cfg, int(ev["n_envs"]), eval_seed, eval_env_kwargs(cfg)),
        training=False,
        norm_reward=False,
        **{k: v for k, v in cfg["normalize"].items() if k not in ("norm_reward", "training")},
    )
    AtomicCheckpointCallback, SaveVecNormalizeCallback = _callbacks()
    eval_cb = EvalCallback(
        eval_venv,
        n_eval_episodes=int(ev["n_eval_episodes"]),
        eval_freq=max(int(ev["eval_freq"]) // n_envs, 1),
        log_path=str(out / "eval"),
        best_model_save_path=str(out / "best_model"),
        deterministic=bool(ev["deterministic"]),
        callback_on_new_best=SaveVecNormalizeCallback(out / "best_model"),
        verbose=int(cfg["verbose"]),
    )
    if resumed_from is not None:
        _restore_eval_history(eval_cb, out / "eval" / "evaluations.npz", resumed_from)
    ckpt_cb = AtomicCheckpointCallback(
        save_freq=max(int(cfg["checkpoint"]["save_freq"]) // n_envs, 1),
        save_path=str(out / CHECKPOINT_DIR),
        name_prefix=CHECKPOINT_PREFIX,
        save_vecnormalize=True,
        wall_offset=wall_offset,
    )
    start_steps = int(model.num_timesteps)
    t_learn = time.perf_counter()
    if start_steps < total:
        model.learn(
            total_timesteps=total - start_steps,
            callback=CallbackList([ckpt_cb, eval_cb]),
            reset_num_timesteps=resumed_from is None,
            progress_bar=bool(cfg["progress_bar"]),
            tb_log_name="PPO",
        )
    learn_wall = time.perf_counter() - t_learn
    _save_model(model, out / MODEL_FILE)
    _atomic(model.get_vec_normalize_env().save, out / VECNORMALIZE_FILE)

    session_wall = time.perf_counter() - t0
    steps_done = int(model.num_timesteps)
    successes = eval_cb.evaluations_successes
    summary = {
        "env_id": cfg["env_id"],
        "versions": _versions(),
        "seed": seed,
        "n_envs": n_envs,
        "total_timesteps_requested": total,
        "num_timesteps": steps_done,
        "resumed_from_steps": resumed_from,
        "wall_time_s": wall_offset + session_wall,
        "session_wall_time_s": session_wall,
        "session_steps": steps_done - start_steps,
        "fps": (steps_done - start_steps) / learn_wall if learn_wall > 0 else None,
        "last_eval": {
            "num_timesteps": eval_cb.evaluations_timesteps[-1] if eval_cb.evaluations_timesteps else None,
            "mean_reward": float(np.mean(eval_cb.evaluations_results[-1])) if eval_cb.evaluations_results else None,
            "success_rate": float(np.mean(successes[-1])) if successes else None,
        },
        "best_eval_mean_reward": None if not np.isfinite(eval_cb.best_mean_reward) else eval_cb.best_mean_reward,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "note": "wall_time_s counts earlier sessions up to the checkpoint resumed from (progress.json)",
    }
    (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2))
    print(f"trained {steps_done} steps in {summary['wall_time_s']:.0f} s -> {out / MODEL_FILE}")
    venv.close()
    eval_venv.close()
    return summary


def _restore_eval_history(eval_cb, path: Path, upto: int) -> None:
    """Carry EvalCallback's log (and its best mean reward) over a resume, keeping evaluations up to ``upto``."""
    if not path.is_file():
        return
    with np.load(path, allow_pickle=True) as data:
        keep = np.asarray(data["timesteps"]) <= upto
        eval_cb.evaluations_timesteps = [int(t) for t in np.asarray(data["timesteps"])[keep]]
        eval_cb.evaluations_results = [list(r) for r in np.asarray(data["results"])[keep]]
        eval_cb.evaluations_length = [list(r) for r in np.asarray(data["ep_lengths"])[keep]]
        if "successes" in data:
            eval_cb.evaluations_successes = [list(s) for s in np.asarray(data["successes"])[keep]]
    if eval_cb.evaluations_results:
        eval_cb.best_mean_reward = float(max(np.mean(r) for r in eval_cb.evaluations_results))


# --------------------------------------------------------------------------------------------------------- cli
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m training.train", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML config (default with --resume: the run directory's config.yaml)")
    ap.add_argument("--total-timesteps", type=int, help="override total_timesteps")
    ap.add_argument("--out", help="run directory (default: runs/<config name>)")
    ap.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    ap.add_argument("--seed", type=int, help="override seed")
    ap.add_argument("--n-envs", type=int, help="override n_envs")
    ap.add_argument("--no-progress-bar", action="store_true", help="no tqdm/rich progress bar")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = build_parser()
    args = ap.parse_args(argv)
    config_path = args.config
    if config_path is None:
        if not (args.resume and args.out and (Path(args.out) / CONFIG_FILE).is_file()):
            ap.error("--config is required (without it, --resume --out DIR reads DIR/config.yaml)")
        config_path = Path(args.out) / CONFIG_FILE
    try:
        cfg = load_config(config_path)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        ap.error(f"--config {config_path}: {exc}")
    for key, value in (("total_timesteps", args.total_timesteps), ("seed", args.seed), ("n_envs", args.n_envs)):
        if value is not None:
            if key != "seed" and value < 1:
                ap.error(f"--{key.replace('_', '-')} must be >= 1, got {value}")
            cfg[key] = value
    if args.no_progress_bar:
        cfg["progress_bar"] = False
    out = Path(args.out) if args.out else Path("runs") / Path(config_path).stem
    return train(cfg, out, resume=args.resume)


if __name__ == "__main__":
    main()
