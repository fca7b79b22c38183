"""Train a policy on a crawler_gym env (Stable-Baselines3 / sb3-contrib, native batched env): the experiment.

The config (``configs/*.yaml``, see ``crawler_gym.training.config``) names the algorithm (``algo``: PPO,
RecurrentPPO, SAC or TQC), the env id (any registered crawler_gym id; its registered ``kwargs`` apply under
``env_kwargs``), the algorithm's hyperparameters as top-level keys (``learning_rate`` may be ``lin_3e-4`` for a
linear decay to 0, as in the RL Zoo, or ``lin_3e-4_1e-4`` from one rate to another), ``normalize`` (``VecNormalize``
arguments), an optional ``frame_stack`` (observation history through ``VecFrameStack``), ``eval`` and
``checkpoint``. Every key is validated against the class that takes it before anything is written: a typo is one
line naming the key and the allowed ones.

The crawlers of all ``n_envs`` run in one physics batch (``crawler_gym.sb3.CrawlerVecEnv`` over the id's native
vector env), wrapped in ``VecMonitor``, ``VecNormalize`` and (if asked) ``VecFrameStack``. What the run folder gets
is in ``crawler_gym.training.run_folder``; the callbacks that write it are in ``crawler_gym.training.callbacks``;
the command line (``python -m training.train``, ``crawler-gym train``) is ``crawler_gym.training.cli``, which
imports this module (never the reverse).
``total_timesteps`` is reached in whole rollouts (on-policy: ``n_steps x n_envs``); the rounding is printed first.
"""

from __future__ import annotations

import copy
import json
import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..runtime import configure_threads, set_numba_threads
from .config import (
    DEFAULTS,
    ConfigError,
    algo_class,
    effective_timesteps,
    env_constructor,
    env_spec,
    fingerprint,
    hyperparameter_names,
    load_config,
    parse_schedule,
    resolve_config,
    rollout_size,
    tuples,
)
from .run_folder import (
    BEST_MODEL_DIR,
    CHECKPOINT_DIR,
    CHECKPOINT_PREFIX,
    CONFIG_FILE,
    EVAL_DIR,
    EVALUATIONS_FILE,
    MODEL_FILE,
    PROGRESS_FILE,
    RUN_FILE,
    SUMMARY_FILE,
    TENSORBOARD_DIR,
    VECNORMALIZE_FILE,
    RunFolderError,
    atomic,
    check_run_folder,
    clear_run_folder,
    find_checkpoints,
    read_progress,
    replay_buffer_path,
    run_status,
    save_model,
    versions,
    write_config,
    write_text,
)

__all__ = [
    "DEFAULTS",
    "train",
    "load_config",
    "resolve_config",
    "find_checkpoints",
    "run_status",
    "algo_kwargs",
    "make_env",
    "ConfigError",
    "RunFolderError",
    # the run folder's layout (crawler_gym.training.run_folder), re-exported where it used to live
    "MODEL_FILE",
    "VECNORMALIZE_FILE",
    "CONFIG_FILE",
    "SUMMARY_FILE",
    "RUN_FILE",
    "CHECKPOINT_DIR",
    "CHECKPOINT_PREFIX",
    "PROGRESS_FILE",
]

#: A callback of ``train(callbacks=...)``: called after every evaluation with its record; False stops training.
EvalReport = Callable[[dict[str, Any]], Any]


def ppo_hyperparameter_names() -> set[str]:
    """PPO's constructor arguments a config may set (kept for callers of the PPO-only trainer)."""
    return hyperparameter_names("PPO")


# ------------------------------------------------------------------------------------------------------ config
def _schedule(value: Any, name: str) -> Any:
    """``lin_X`` (RL Zoo notation): linear decay from X to 0 over training, ``lin_X_Y`` from X to Y; numbers pass
    through."""
    linear = parse_schedule(value, name)
    if linear is None:
        return value
    start, end = linear
    if end == 0.0:  # the RL Zoo's own form, term for term
        return lambda progress_remaining: progress_remaining * start
    return lambda progress_remaining: end + (start - end) * progress_remaining


def _policy_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    kw = copy.deepcopy(dict(cfg["policy_kwargs"]))
    act = kw.get("activation_fn")
    if isinstance(act, str):
        names = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU}
        if act.lower() not in names:
            raise ValueError(f"policy_kwargs.activation_fn must be one of {sorted(names)}, got {act!r}")
        kw["activation_fn"] = names[act.lower()]
    return kw


def algo_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The hyperparameters of ``cfg`` for its algorithm (schedules resolved, YAML lists made tuples)."""
    hyper = hyperparameter_names(cfg.get("algo", "PPO"))
    kw = {k: v for k, v in cfg.items() if k in hyper}
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kw:
            kw[key] = _schedule(kw[key], key)
    if isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])
    return kw


ppo_kwargs = algo_kwargs  # the name of the PPO-only trainer


# -------------------------------------------------------------------------------------------------------- envs
#: The step info keys training reads: VecMonitor's and EvalCallback's ``is_success``, the curriculum logger's
#: ``level``. Per-env dicts of every info key would cost a large share of a step at a 256-env batch
#: (``CrawlerVecEnv(info_keys=...)``).
TRAIN_INFO_KEYS = ("is_success", "level")


def make_env(cfg: Mapping[str, Any], n_envs: int, seed: int | None, env_kwargs: Mapping[str, Any] | None = None):
    """``VecMonitor(CrawlerVecEnv)`` over ``n_envs`` crawlers of ``cfg["env_id"]`` (its registered vector entry point
    with the registered kwargs under ``env_kwargs``): one physics batch, episode statistics for the logger."""
    from stable_baselines3.common.vec_env import VecMonitor

    from crawler_gym.envs.crawler_step import MAX_EPISODE_STEPS
    from crawler_gym.sb3 import CrawlerVecEnv

    spec = env_spec(cfg["env_id"])
    kw = {**(spec.kwargs or {}), **tuples(dict(cfg["env_kwargs"] if env_kwargs is None else env_kwargs))}
    steps = cfg["max_episode_steps"] or spec.max_episode_steps or MAX_EPISODE_STEPS
    native = env_constructor(spec.id)(num_envs=int(n_envs), max_episode_steps=int(steps), **kw)
    return VecMonitor(CrawlerVecEnv(env=native, seed=seed, info_keys=TRAIN_INFO_KEYS), info_keywords=("is_success",))


def eval_env_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The eval env's kwargs: ``env_kwargs`` with ``eval.env_kwargs`` over them."""
    return {**cfg["env_kwargs"], **(cfg["eval"].get("env_kwargs") or {})}


def _wrap(venv, cfg: Mapping[str, Any], training: bool, vecnormalize_path: Path | None = None):
    """``VecNormalize`` (new, or loaded from ``vecnormalize_path``) then ``VecFrameStack`` if ``frame_stack``. The
    training and eval envs get the same wrapper chain, which ``sync_envs_normalization`` needs."""
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecFrameStack, VecNormalize

    env: VecEnvWrapper
    if vecnormalize_path is not None:
        env = VecNormalize.load(str(vecnormalize_path), venv)
        env.training = training
    else:
        kw = {"gamma": cfg.get("gamma", 0.99), **cfg["normalize"]}
        if not training:
            kw.update(training=False, norm_reward=False)
        env = VecNormalize(venv, **kw)
    if cfg["frame_stack"]:
        env = VecFrameStack(env, n_stack=int(cfg["frame_stack"]))
    return env


def _close(*venvs: Any) -> None:
    for v in venvs:
        if v is not None:
            v.close()


# ------------------------------------------------------------------------------------------------------- train
def train(
    cfg: Mapping[str, Any],
    out: str | Path,
    resume: bool = False,
    overwrite: bool = False,
    callbacks: Sequence[EvalReport | Any] = (),
) -> dict[str, Any]:
    """Train (or resume) ``cfg["algo"]`` with ``cfg`` into the run folder ``out``; returns the training summary.

    Args:
        cfg: a config (``load_config`` / ``resolve_config``; validated again here).
        out: the run folder. Not empty: refused unless ``resume`` or ``overwrite`` (``run_folder``).
        resume: continue from the newest checkpoint of ``out`` (which must be this config's run).
        overwrite: delete what ``out`` holds first (only once the config and the envs have been built).
        callbacks: functions called after every evaluation with a record (``num_timesteps``, ``eval_mean_reward``,
            ``eval_success_rate``, ``eval_index``, ``wall_time_s``), e.g. a Ray Tune report; one returning False
            stops training (the run still ends with an evaluation and a save). SB3 ``BaseCallback`` instances are
            added to ``learn()``'s callbacks as they are.
    """
    configure_threads()  # before torch starts its OpenMP runtime and before any parallel kernel call (runtime.py)
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from .callbacks import (
        AtomicCheckpointCallback,
        FinalEvalCallback,
        ReportCallback,
        SaveBestCallback,
        restore_eval_history,
    )

    t0 = time.perf_counter()
    try:
        cfg = resolve_config(cfg, source="config")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    fp = fingerprint(cfg)
    out = Path(out)
    mode, checkpoint = check_run_folder(out, cfg, fp, resume, overwrite)
    algo = cfg["algo"]
    cls = algo_class(algo)
    torch.set_num_threads(int(cfg["torch_threads"]))
    import numba

    threads_before = numba.get_num_threads()  # restored when the run ends: the setting is the process's
    numba_threads = set_numba_threads(int(cfg["numba_threads"]))
    n_envs, seed, total = cfg["n_envs"], cfg["seed"], cfg["total_timesteps"]
    tb_dir = out / TENSORBOARD_DIR

    # Build everything in memory first: a bad value (an env range, batch_size vs n_steps, ...) fails here, before
    # the run folder is touched.
    venv = eval_venv = None
    try:
        venv = make_env(cfg, n_envs, seed)
        ev = cfg["eval"]
        eval_seed = ev["seed"] if ev["seed"] is not None else seed + 10_000
        eval_venv = make_env(cfg, int(ev["n_envs"]), eval_seed, eval_env_kwargs(cfg))
        wall_offset = 0.0
        resumed_from = None
        if checkpoint is not None:
            steps, model_path, vn_path = checkpoint
            env = _wrap(venv, cfg, training=True, vecnormalize_path=vn_path)
            model = cls.load(str(model_path), env=env, device=cfg["device"], tensorboard_log=str(tb_dir))
            buffer = replay_buffer_path(model_path, steps)
            if hasattr(model, "load_replay_buffer") and buffer.is_file():
                model.load_replay_buffer(str(buffer))
            # load() restores the model's seed-free state; reseed the env stream so a resumed run does not replay
            # the first episodes of the original one.
            venv.seed(seed + steps)
            resumed_from = steps
            wall_offset = float(read_progress(out)[str(steps)]["wall_time_s"])
        else:
            env = _wrap(venv, cfg, training=True)
            model = cls(
                cfg["policy"],
                env,
                policy_kwargs=_policy_kwargs(cfg),
                tensorboard_log=str(tb_dir),
                seed=seed,
                device=cfg["device"],
                verbose=int(cfg["verbose"]),
                **algo_kwargs(cfg),
            )
        eval_env = _wrap(eval_venv, cfg, training=False)
    except (ValueError, TypeError, AssertionError) as exc:  # SB3 asserts some hyperparameter combinations
        _close(venv, eval_venv)
        raise ConfigError(f"config value refused: {' '.join(str(exc).split())}") from None
    except BaseException:
        _close(venv, eval_venv)
        raise

    start_steps = int(model.num_timesteps)
    end_steps = effective_timesteps(cfg, start_steps)
    _, unit_text = rollout_size(cfg)
    if end_steps != max(total, start_steps):
        shown = end_steps if end_steps is not None else "a whole number of episodes past it"
        print(f"total_timesteps {total}: training ends at {shown} steps ({unit_text})")

    # Nothing was written before this point.
    if mode in ("overwrite", "restart"):
        clear_run_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    write_config(out, cfg)
    run_info = {
        "fingerprint": fp,
        "status": "running",
        "algo": algo,
        "env_id": cfg["env_id"],
        "seed": seed,
        "total_timesteps": total,
        "num_timesteps": start_steps,
    }
    write_text(out / RUN_FILE, json.dumps(run_info, indent=1))

    reports = [c for c in callbacks if not isinstance(c, BaseCallback)]
    sb3_callbacks = [c for c in callbacks if isinstance(c, BaseCallback)]
    curriculum_cb = None
    if cfg["env_kwargs"].get("curriculum"):  # terrain levels: their mean to TensorBoard after every rollout
        from crawler_gym.envs.curriculum import CurriculumLogCallback

        curriculum_cb = CurriculumLogCallback()
        sb3_callbacks.append(curriculum_cb)
    eval_cb = FinalEvalCallback(
        eval_env,
        n_eval_episodes=int(ev["n_eval_episodes"]),
        eval_freq=max(int(ev["eval_freq"]) // n_envs, 1),
        log_path=str(out / EVAL_DIR),
        best_model_save_path=None,  # SaveBestCallback writes best_model/ (atomically, with its statistics)
        deterministic=bool(ev["deterministic"]),
        callback_on_new_best=SaveBestCallback(out / BEST_MODEL_DIR),
        callback_after_eval=ReportCallback(reports, wall_offset) if reports else None,
        verbose=int(cfg["verbose"]),
    )
    if resumed_from is not None:
        restore_eval_history(eval_cb, out / EVAL_DIR / EVALUATIONS_FILE, resumed_from)
    ckpt_cb = AtomicCheckpointCallback(
        save_freq=max(int(cfg["checkpoint"]["save_freq"]) // n_envs, 1),
        save_path=str(out / CHECKPOINT_DIR),
        name_prefix=CHECKPOINT_PREFIX,
        save_vecnormalize=True,
        save_replay_buffer=bool(cfg["checkpoint"]["save_replay_buffer"]),
        wall_offset=wall_offset,
        run_fingerprint=fp,
    )
    t_learn = time.perf_counter()
    if start_steps < total:
        model.learn(
            total_timesteps=total - start_steps,
            callback=CallbackList([ckpt_cb, eval_cb, *sb3_callbacks]),
            reset_num_timesteps=resumed_from is None,
            progress_bar=bool(cfg["progress_bar"]),
            tb_log_name=algo,
        )
    learn_wall = time.perf_counter() - t_learn
    steps_done = int(model.num_timesteps)

    # Every run ends evaluated and saved, whatever its eval_freq / save_freq.
    if getattr(eval_cb, "model", None) is None:  # learn() did not run (a resume at or past total_timesteps)
        eval_cb.init_callback(model)
        ckpt_cb.init_callback(model)
    if not eval_cb.evaluations_timesteps or eval_cb.evaluations_timesteps[-1] != steps_done:
        eval_cb.evaluate_now()
    if not find_checkpoints(out) or find_checkpoints(out)[-1][0] != steps_done:
        ckpt_cb.save_now()
    vn = model.get_vec_normalize_env()
    if vn is None:
        raise RuntimeError("the trained model's env has no VecNormalize (train wraps every env in one)")
    atomic(vn.save, out / VECNORMALIZE_FILE)
    save_model(model, out / MODEL_FILE)

    session_wall = time.perf_counter() - t0
    successes = eval_cb.evaluations_successes
    summary = {
        "algo": algo,
        "env_id": cfg["env_id"],
        "fingerprint": fp,
        "versions": versions(),
        "seed": seed,
        "n_envs": n_envs,
        "frame_stack": cfg["frame_stack"],
        "total_timesteps_requested": total,
        "num_timesteps": steps_done,
        "resumed_from_steps": resumed_from,
        "wall_time_s": wall_offset + session_wall,
        "session_wall_time_s": session_wall,
        "session_steps": steps_done - start_steps,
        "fps": (steps_done - start_steps) / learn_wall if learn_wall > 0 and steps_done > start_steps else None,
        "last_eval": {
            "num_timesteps": eval_cb.evaluations_timesteps[-1] if eval_cb.evaluations_timesteps else None,
            "mean_reward": float(np.mean(eval_cb.evaluations_results[-1])) if eval_cb.evaluations_results else None,
            "success_rate": float(np.mean(successes[-1])) if successes else None,
        },
        "best_eval_mean_reward": None if not np.isfinite(eval_cb.best_mean_reward) else eval_cb.best_mean_reward,
        # (steps, mean terrain level over the training envs) after each rollout of this session; None without one.
        "curriculum_mean_level": None
        if curriculum_cb is None
        else [[int(t), float(m)] for t, m in curriculum_cb.history],
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "threads": {"numba_threads": numba_threads, "torch_threads": int(cfg["torch_threads"]), **configure_threads()},
        "note": "wall_time_s counts earlier sessions up to the checkpoint resumed from (checkpoints/progress.json)",
    }
    write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2))
    done = {**run_info, "status": "complete", "num_timesteps": steps_done, "last_eval": summary["last_eval"]}
    write_text(out / RUN_FILE, json.dumps(done, indent=1))
    if int(cfg["verbose"]) >= 0:
        print(f"trained {algo} {steps_done} steps in {summary['wall_time_s']:.0f} s -> {out / MODEL_FILE}")
    venv.close()
    eval_venv.close()
    numba.set_num_threads(threads_before)
    return summary
