"""Training throughput: env steps per wall second of PPO variants on CrawlerStep-v0, against plain SB3 in one run.

    python benchmarks/bench_training.py [--steps 400000] [--repeats 2] [--variants reference,envs256x64]
        [--side-by-side]

Each variant trains a fresh PPO (the default recipe's network, 64x64 tanh) in its own subprocess, so that thread
settings apply as a user's run would get them; after one warm-up update (JIT-compiled kernel, torch graphs) it
times ``learn(--steps)``. Variants run alternately, ``--repeats`` times each, and the table prints each one's
median env steps per second and its ratio to ``reference`` measured in the same minutes (a host's load moves both).

- ``reference``: plain SB3 as a user would set it up: ``CrawlerVecEnv`` (64 envs) -> ``VecMonitor`` ->
  ``VecNormalize``, PPO with 64 envs x 256 steps, batch 4096, 5 epochs, one torch and one numba thread.
- the others vary one thing each (rollout shape, threads, epochs per update), to show where the time goes; the
  recipes run ``reference``'s shape and threads.
- ``sbx_*``: SBX (``sbx-rl``, SB3's JAX twin: the same ``VecNormalize`` env and PPO settings, the update and the
  rollout's forward pass jit-compiled by XLA, one XLA thread); ``rsl_*``: rsl-rl-lib's PPO (legged_gym's, made for
  massively parallel envs; the native vector env behind its ``VecEnv`` interface, its own observation
  normalization, no reward normalization, 4 minibatches of the same 16,384 samples). Both are optional: install
  ``sbx-rl`` / ``rsl-rl-lib`` to run them.

``--side-by-side`` runs two copies of each variant at once (two seeds on a 2-core machine, the common case) and
prints their mean rate: the check that the thread choice does not collapse when the cores are shared.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from statistics import median
from typing import Any

#: name -> rollout shape, epochs, thread counts and backend (``sb3``, ``sbx`` or ``rsl``).
VARIANTS: dict[str, dict] = {
    "reference": {"n_envs": 64, "n_steps": 256, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "reference_2threads": {"n_envs": 64, "n_steps": 256, "batch_size": 4096, "n_epochs": 5, "numba": 2, "torch": 2},
    "envs256x64": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "envs256x64_2threads": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "numba": 2, "torch": 2},
    "envs1024x16": {"n_envs": 1024, "n_steps": 16, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "envs1024x16_2threads": {"n_envs": 1024, "n_steps": 16, "batch_size": 4096, "n_epochs": 5, "numba": 2, "torch": 2},
    "envs256x64_3epochs": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 3, "numba": 1, "torch": 1},
    "envs256x64_2epochs": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 2, "numba": 1, "torch": 1},
    "sbx_64x256": {"n_envs": 64, "n_steps": 256, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "sbx_256x64": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "sbx_1024x16": {"n_envs": 1024, "n_steps": 16, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "rsl_64x256": {"n_envs": 64, "n_steps": 256, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "rsl_256x64": {"n_envs": 256, "n_steps": 64, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
    "rsl_1024x16": {"n_envs": 1024, "n_steps": 16, "batch_size": 4096, "n_epochs": 5, "numba": 1, "torch": 1},
}


def _backend(name: str) -> str:
    """``sbx`` / ``rsl`` for the variants named after them, else ``sb3``."""
    prefix = name.split("_")[0]
    return prefix if prefix in ("sbx", "rsl") else "sb3"


#: The PPO settings every backend shares (the bench's; the recipes' gamma is theirs).
_GAMMA = 0.995
_MAX_EPISODE_STEPS = 1000


def _timed(learn_one: Any, learn: Any) -> dict[str, float]:
    """``learn_one``: a warm-up rollout and update (JIT compilation); then ``learn``, timed, returning its env steps."""
    learn_one()
    t0 = time.perf_counter()
    done = learn()
    wall = time.perf_counter() - t0
    return {"steps": done, "wall_s": wall, "steps_per_s": done / wall}


def _child_sb3(spec: dict) -> dict[str, float]:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from crawler_gym.sb3 import make_sb3_vec_env

    torch.set_num_threads(spec["torch"])
    venv = VecNormalize(
        VecMonitor(
            make_sb3_vec_env(spec["n_envs"], seed=0, max_episode_steps=_MAX_EPISODE_STEPS, info_keys=("is_success",))
        ),
        clip_obs=10.0,
    )
    if spec["backend"] == "sbx":
        import flax.linen as nn
        from sbx import PPO as SbxPPO

        algo, act, kwargs = SbxPPO, nn.tanh, {}
    else:
        algo, act, kwargs = PPO, torch.nn.Tanh, {"device": "cpu"}
    model = algo(
        "MlpPolicy",
        venv,
        n_steps=spec["n_steps"],
        batch_size=spec["batch_size"],
        n_epochs=spec["n_epochs"],
        gamma=_GAMMA,
        policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "activation_fn": act},
        seed=0,
        verbose=0,
        **kwargs,
    )
    rollout = spec["n_envs"] * spec["n_steps"]

    def learn() -> int:
        model.learn(spec["steps"], reset_num_timesteps=False)
        return model.num_timesteps - rollout

    return _timed(lambda: model.learn(rollout), learn)


def _child_rsl(spec: dict) -> dict[str, float]:
    import gymnasium as gym
    import numpy as np
    import torch
    from rsl_rl.env import VecEnv
    from rsl_rl.runners import OnPolicyRunner
    from tensordict import TensorDict

    import crawler_gym  # noqa: F401  (registers the envs)

    torch.set_num_threads(spec["torch"])
    n = spec["n_envs"]

    class NativeVecEnv(VecEnv):  # the native vector env behind rsl-rl's interface
        def __init__(self) -> None:
            self.venv = gym.make_vec(
                "CrawlerStep-v0",
                num_envs=n,
                vectorization_mode="vector_entry_point",
                max_episode_steps=_MAX_EPISODE_STEPS,
            )
            self.num_envs, self.num_actions, self.max_episode_length = n, 1, _MAX_EPISODE_STEPS
            self.episode_length_buf = torch.zeros(n, dtype=torch.long)
            self.device, self.cfg = "cpu", {}
            obs, _ = self.venv.reset(seed=0)
            self._obs = TensorDict({"policy": torch.from_numpy(obs.copy())}, batch_size=[n])

        def get_observations(self) -> TensorDict:
            return self._obs

        def step(self, actions: torch.Tensor):
            obs, rew, term, trunc, _ = self.venv.step(actions.numpy().clip(-1.0, 1.0))
            done = term | trunc
            self.episode_length_buf += 1
            self.episode_length_buf[torch.from_numpy(done)] = 0
            self._obs = TensorDict({"policy": torch.from_numpy(obs.copy())}, batch_size=[n])
            extras = {"time_outs": torch.from_numpy(trunc & ~term)}
            return self._obs, torch.from_numpy(rew.astype(np.float32)), torch.from_numpy(done), extras

    rollout = n * spec["n_steps"]
    net = {"class_name": "MLPModel", "hidden_dims": [64, 64], "activation": "tanh", "obs_normalization": True}
    cfg = {
        "num_steps_per_env": spec["n_steps"],
        "save_interval": 10**9,
        "check_for_nan": False,
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": spec["n_epochs"],
            "num_mini_batches": max(1, rollout // spec["batch_size"]),
            "learning_rate": 3e-4,
            "schedule": "fixed",
            "gamma": _GAMMA,
            "lam": 0.95,
            "entropy_coef": 0.0,
            "value_loss_coef": 0.5,
            "max_grad_norm": 0.5,
            "clip_param": 0.2,
        },
        "actor": dict(net, distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0}),
        "critic": dict(net),
    }
    runner = OnPolicyRunner(NativeVecEnv(), cfg, log_dir=None, device="cpu")
    iters = max(1, spec["steps"] // rollout)

    def learn() -> int:
        runner.learn(iters)
        return iters * rollout

    return _timed(lambda: runner.learn(1), learn)


def _start(name: str, steps: int) -> subprocess.Popen:
    spec = dict(VARIANTS[name], steps=steps, backend=_backend(name))
    env = dict(
        os.environ,
        NUMBA_NUM_THREADS=str(spec["numba"]),
        OMP_NUM_THREADS=str(spec["torch"]),
        XLA_FLAGS=f"--xla_cpu_multi_thread_eigen={'true' if spec['torch'] > 1 else 'false'} "
        f"intra_op_parallelism_threads={spec['torch']}",
    )
    return subprocess.Popen(
        [sys.executable, __file__, "--child", json.dumps(spec)], env=env, stdout=subprocess.PIPE, text=True
    )


def _finish(proc: subprocess.Popen) -> float:
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"a benchmark child failed with exit status {proc.returncode}")
    return float(json.loads(out.strip().splitlines()[-1])["steps_per_s"])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=400_000, help="timed env steps per run (after the warm-up)")
    ap.add_argument("--repeats", type=int, default=2, help="runs of each variant (alternated)")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, from {', '.join(VARIANTS)}")
    ap.add_argument("--side-by-side", action="store_true", help="two copies of each variant at once")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:  # one timed run in this process (started by the parent)
        spec = json.loads(args.child)
        result = _child_rsl(spec) if spec["backend"] == "rsl" else _child_sb3(spec)
        print(json.dumps(result))
        return
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = [n for n in names if n not in VARIANTS]
    if bad or "reference" not in names:
        ap.error(f"--variants must include reference and only names from {', '.join(VARIANTS)}, got {args.variants}")
    for backend, module in (("sbx", "sbx"), ("rsl", "rsl_rl")):
        if any(_backend(n) == backend for n in names) and importlib.util.find_spec(module) is None:
            ap.error(f"--variants {backend}_*: install {'sbx-rl' if backend == 'sbx' else 'rsl-rl-lib'} to run them")
    rates: dict[str, list[float]] = {n: [] for n in names}
    t0 = time.perf_counter()
    for r in range(args.repeats):
        for name in names:
            copies = 2 if args.side_by_side else 1
            procs = [_start(name, args.steps) for _ in range(copies)]
            vals = [_finish(p) for p in procs]
            rates[name].append(sum(vals) / copies)
            print(f"  repeat {r + 1} {name}: {rates[name][-1]:,.0f} env steps/s per run", file=sys.stderr, flush=True)
    ref = median(rates["reference"])
    mode = "two side by side, per run" if args.side_by_side else "alone"
    print(f"\nPPO on CrawlerStep-v0, {args.steps:,} timed steps a run, {args.repeats} repeats, {mode}")
    print(f"{'variant':24s} {'envs x steps':>13s} {'threads n/t':>11s} {'env steps/s':>12s} {'x reference':>11s}")
    for name in names:
        v = VARIANTS[name]
        med = median(rates[name])
        print(
            f"{name:24s} {v['n_envs']:>6d} x {v['n_steps']:<4d} {v['numba']:>5d}/{v['torch']:<5d} {med:>12,.0f} "
            f"{med / ref:>10.2f}x"
        )
    print(f"(wall {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
