"""Training configs: one YAML source plus overrides, validated against the classes that consume it.

A config (``configs/*.yaml``) is a flat mapping of top-level keys (``DEFAULTS``), the chosen algorithm's
constructor arguments as top-level keys (``n_steps``, ``gamma``, ... for ``algo: PPO``), and three sections
(``normalize``, ``eval``, ``checkpoint``). ``resolve_config`` checks every key against its consumer *before*
anything is built or written:

- top-level hyperparameters against ``inspect.signature`` of the algorithm class (``ALGOS``);
- ``env_kwargs`` (and ``eval.env_kwargs``) against the constructor of the env id's registered vector entry point
  (read from the gymnasium registry, so every registered crawler_gym id works, including variants registered
  with ``kwargs=``);
- ``normalize`` against ``VecNormalize``; ``policy_kwargs`` against the policy class;
- ``eval`` and ``checkpoint`` against their fixed key sets (``DEFAULTS``).

A wrong key is a one-line ``ValueError`` naming it and the allowed ones. A config may start from another one
(``base: ppo.yaml``, relative to the file) and write only what differs; ``apply_overrides`` takes dotted keys
(``{"eval.n_envs": 8, "gamma": 0.99}``), the form a Ray Tune ``param_space`` produces; ``fingerprint`` hashes the
parts of a resolved config that define a run (everything except the length and the console/device settings) so
a resume can check that a run folder's checkpoints belong to the config it is asked to continue.
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import inspect
import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ..protocol import DEFAULT_ENV_ID

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

#: Algorithm name -> (module, class, default policy). RecurrentPPO and TQC come from sb3-contrib.
ALGOS: dict[str, tuple[str, str, str]] = {
    "PPO": ("stable_baselines3", "PPO", "MlpPolicy"),
    "RecurrentPPO": ("sb3_contrib", "RecurrentPPO", "MlpLstmPolicy"),
    "SAC": ("stable_baselines3", "SAC", "MlpPolicy"),
    "TQC": ("sb3_contrib", "TQC", "MlpPolicy"),
}
#: Accepted spellings (case-insensitive), including the RL Zoo's names (``ppo_lstm`` is its RecurrentPPO).
ALGO_ALIASES = {
    "ppo": "PPO",
    "recurrentppo": "RecurrentPPO",
    "recurrent_ppo": "RecurrentPPO",
    "ppo_lstm": "RecurrentPPO",
    "sac": "SAC",
    "tqc": "TQC",
}
ON_POLICY = frozenset({"PPO", "RecurrentPPO"})

#: Top-level keys besides the algorithm's hyperparameters, with their defaults.
DEFAULTS: dict[str, Any] = {
    "algo": "PPO",
    "env_id": DEFAULT_ENV_ID,
    "env_kwargs": {},
    "max_episode_steps": None,  # None: the registered limit
    "n_envs": 64,
    "seed": 0,
    "total_timesteps": 1_000_000,
    "policy": None,  # None: the algorithm's MLP policy (ALGOS)
    "policy_kwargs": {},
    "frame_stack": None,  # None or an int >= 2: observation history through SB3's VecFrameStack
    # A warm start's action noise: None keeps the initial policy's; a number resets its log std to it (a converged
    # policy explores little, too little to learn what a new observation column is worth).
    "warm_start_log_std": None,
    "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
    "eval": {
        "n_envs": 32,
        "n_eval_episodes": 128,
        "eval_freq": 100_000,  # env steps (summed over the envs)
        "deterministic": True,
        "seed": None,  # None: seed + 10_000
        "env_kwargs": {},  # overrides of env_kwargs for the eval env
    },
    # env steps (summed over the envs); the replay buffer of SAC/TQC only on request (it is large).
    "checkpoint": {"save_freq": 100_000, "save_replay_buffer": False},
    "progress_bar": True,
    "device": "cpu",
    "torch_threads": 1,
    # The kernel's numba threads while training: one, because torch and a second run on the same cores make a
    # parallel kernel wait for its slowest thread (benchmarks/bench_threads.py measures both choices side by side).
    "numba_threads": 1,
    "verbose": 1,
}
SECTIONS = ("normalize", "eval", "checkpoint")
#: Keys that do not define a run: a resume may change them (a longer run, another console or device).
NOT_IN_FINGERPRINT = ("total_timesteps", "progress_bar", "verbose", "device", "torch_threads", "numba_threads")
#: Constructor arguments that train() sets itself.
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
#: Env constructor arguments that come from elsewhere (the batch size, the top-level max_episode_steps).
_NOT_ENV_KWARGS = {"self", "num_envs", "max_episode_steps"}


class ConfigError(ValueError):
    """A config, its values or the run folder cannot be used: raised before anything is written (one line)."""


# ------------------------------------------------------------------------------------------------ introspection
def canonical_algo(name: Any) -> str:
    """``"ppo"`` -> ``"PPO"``, ``"ppo_lstm"`` -> ``"RecurrentPPO"``; a one-line ValueError otherwise."""
    if isinstance(name, str):
        if name in ALGOS:
            return name
        if name.lower() in ALGO_ALIASES:
            return ALGO_ALIASES[name.lower()]
    raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {name!r}")


def algo_class(name: str) -> type[BaseAlgorithm]:
    module, cls, _ = ALGOS[canonical_algo(name)]
    try:
        return getattr(importlib.import_module(module), cls)
    except ImportError as exc:
        raise ValueError(f"algo {name} needs {module} (pip install 'crawler_gym[train]'): {exc}") from None


def _params(fn: Any) -> tuple[set[str], bool]:
    """Named parameters of ``fn`` and whether it also takes ``**kwargs``."""
    sig = inspect.signature(fn)
    names = {p.name for p in sig.parameters.values() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}
    return names, any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values())


def hyperparameter_names(algo: str) -> set[str]:
    """The constructor arguments of ``algo`` a config may set as top-level keys."""
    return _params(algo_class(algo).__init__)[0] - _NOT_HYPERPARAMS


def env_spec(env_id: str):
    """The registry entry of ``env_id`` (``"crawler_gym:CrawlerStep-v0"`` imports the module first)."""
    import gymnasium as gym

    import crawler_gym  # noqa: F401  (registers the ids)

    try:
        spec = gym.spec(env_id)
    except Exception as exc:  # gymnasium raises its own Error subclasses (NameNotFound, VersionNotFound, ...)
        ids = sorted(k for k, s in gym.registry.items() if str(s.entry_point).startswith("crawler_gym"))
        raise ValueError(f"env_id {env_id!r} is not registered ({exc}); crawler_gym ids: {ids}") from None
    if not str(spec.entry_point).startswith("crawler_gym"):
        raise ValueError(f"env_id {env_id!r} is no crawler_gym env (entry point {spec.entry_point})")
    if spec.vector_entry_point is None:
        raise ValueError(f"env_id {env_id!r} has no vector_entry_point; training needs a native batched env")
    return spec


def env_constructor(env_id: str):
    """The vector env class (or factory) registered for ``env_id``."""
    from gymnasium.envs.registration import load_env_creator

    ep = env_spec(env_id).vector_entry_point
    return load_env_creator(ep) if isinstance(ep, str) else ep


def env_kwarg_names(env_id: str) -> set[str] | None:
    """The keyword arguments ``env_kwargs`` may set for ``env_id`` (None: the constructor takes ``**kwargs``)."""
    names, var_kw = _params(env_constructor(env_id))
    return None if var_kw else names - _NOT_ENV_KWARGS


def tuples(value: Any) -> Any:
    """YAML lists -> tuples, recursively (the envs take (low, high) pairs)."""
    if isinstance(value, list):
        return tuple(tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: tuples(v) for k, v in value.items()}
    return value


def _probe_env(spec, env_kwargs: Mapping[str, Any], where: str, source: str) -> None:
    """Build one crawler of ``spec`` with ``env_kwargs`` (over the registered kwargs): the env's own one-line
    error for an unknown key or a bad value, as a config error naming the section."""
    try:
        env = env_constructor(spec.id)(num_envs=1, **{**(spec.kwargs or {}), **tuples(dict(env_kwargs))})
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{source}: {where}: {' '.join(str(exc).split())}") from None
    env.close()


def _check_keys(given: Mapping[str, Any], allowed: set[str] | None, where: str, source: str) -> None:
    if allowed is None:
        return
    unknown = sorted(set(given) - allowed)
    if unknown:
        raise ValueError(f"{source}: unknown {where} key(s) {unknown}; allowed: {sorted(allowed)}")


def _mapping(value: Any, where: str, source: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{source}: {where} must be a mapping, got {value!r}")
    return dict(value)


#: ``lin_X`` (RL Zoo notation: linear from X at the start of the run to 0 at its end) or ``lin_X_Y`` (from X to Y:
#: a decay planned over a longer run and cut short, as a stage of a recipe does).
_LINEAR_SCHEDULE = re.compile(r"lin_([0-9.eE+-]+)(?:_([0-9.eE+-]+))?")
#: The hyperparameters that may be schedules.
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")


def parse_schedule(value: Any, name: str) -> tuple[float, float] | None:
    """(start, end) of a linear schedule ``lin_X`` / ``lin_X_Y``; None for anything else but a string (numbers pass
    through); a one-line ValueError for any other string."""
    if not isinstance(value, str):
        return None
    m = _LINEAR_SCHEDULE.fullmatch(value.strip())
    try:
        if m:
            return float(m.group(1)), float(m.group(2) or 0.0)
    except ValueError:
        pass
    raise ValueError(f"{name} must be a number, 'lin_<start>' or 'lin_<start>_<end>', got {value!r}")


def _positive_int(value: Any, where: str, source: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{source}: {where} must be an int >= {minimum}, got {value!r}")
    return value


# ------------------------------------------------------------------------------------------------------ resolve
#: A ``stages`` item that stands for the base recipe's stages (in order), so a recipe can continue another.
BASE_STAGES = "base"


def read_config(path: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The raw mapping of the YAML config at ``path``. A ``base: other.yaml`` key (relative to ``path``) loads that
    config first and merges this one over it, mappings key by key (legged_gym-style inheritance: a variant
    writes only what differs). Lists are replaced, except that the item ``base`` in a recipe's ``stages`` stands for
    the base recipe's stages: ``stages: [base, {name: more, ...}]`` continues it."""
    path = Path(path)
    with open(path) as fh:
        raw = yaml.safe_load(fh) or {}
    if not isinstance(raw, dict):
        raise ValueError(f"config {path}: expected a mapping at the top level, got {type(raw).__name__}")
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ValueError(f"config {path}: base must be a path to another config, got {base!r}")
    base_path = (path.parent / base).resolve()
    if base_path in _seen:
        raise ValueError(f"config {path}: base {base} includes itself")
    parent = read_config(base_path, (*_seen, path.resolve()))
    stages = raw.get("stages")
    if isinstance(stages, list) and BASE_STAGES in stages:
        # A recipe that goes on from its base recipe: ``stages: [base, {...}, ...]`` runs the base's stages first.
        if not isinstance(parent.get("stages"), list):
            raise ValueError(f"config {path}: stages names {BASE_STAGES!r}, but its base {base} has no stages")
        raw["stages"] = [item for s in stages for item in (parent["stages"] if s == BASE_STAGES else [s])]
    return merge(parent, raw)


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` merged over ``base`` (copies): mappings key by key, anything else replaced."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The YAML config at ``path`` (its ``base`` chain, then dotted-key ``overrides``) merged over ``DEFAULTS`` and
    validated."""
    raw = read_config(path)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return resolve_config(raw, source=str(path))


def apply_overrides(raw: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``raw`` with dotted keys set: ``{"eval.n_envs": 8}`` sets ``raw["eval"]["n_envs"]`` (a copy)."""
    out = copy.deepcopy(dict(raw))
    for dotted, value in overrides.items():
        node = out
        *parents, leaf = str(dotted).split(".")
        for key in parents:
            child = node.get(key)
            if child is None:
                child = node[key] = {}
            if not isinstance(child, dict):
                raise ValueError(f"override {dotted}: {key} is not a mapping")
            node = child
        node[leaf] = copy.deepcopy(value)
    return out


def resolve_config(raw: Mapping[str, Any], source: str = "config") -> dict[str, Any]:
    """``raw`` merged over ``DEFAULTS`` (sections key by key) and validated; raises a one-line ValueError."""
    raw = dict(raw)
    if "stages" in raw:
        raise ValueError(
            f"{source}: a recipe (it has stages:) is no single config: run it with crawler-gym train or "
            "crawler_gym.training.stage_runner.run_recipe"
        )
    cfg = copy.deepcopy(DEFAULTS)
    algo = canonical_algo(raw.get("algo", cfg["algo"]))
    hyper = hyperparameter_names(algo)
    unknown = sorted(set(raw) - set(DEFAULTS) - hyper)
    if unknown:
        raise ValueError(
            f"{source}: unknown config key(s) {unknown}; allowed: {sorted(DEFAULTS)} and the {algo} "
            f"hyperparameters {sorted(hyper)}"
        )
    for key, value in raw.items():
        if key in SECTIONS:
            section = _mapping(value, key, source)
            if key != "normalize":  # normalize is checked against VecNormalize below
                _check_keys(section, set(cfg[key]), key, source)
            cfg[key].update(section)
        else:
            cfg[key] = value
    cfg["algo"] = algo

    spec = env_spec(cfg["env_id"])
    cfg["env_id"] = spec.id  # "crawler_gym:CrawlerStep-v0" -> "CrawlerStep-v0" (the module is imported by now)
    env_names = env_kwarg_names(spec.id)
    cfg["env_kwargs"] = _mapping(cfg["env_kwargs"], "env_kwargs", source)
    _check_keys(cfg["env_kwargs"], env_names, "env_kwargs", source)
    cfg["eval"]["env_kwargs"] = _mapping(cfg["eval"]["env_kwargs"], "eval.env_kwargs", source)
    _check_keys(cfg["eval"]["env_kwargs"], env_names, "eval.env_kwargs", source)
    if env_names is None:
        # The constructor takes **kwargs (CrawlerStepVectorEnv passes them to its validated config): its
        # signature cannot name the allowed keys, the constructor itself can (one crawler is cheap to build).
        _probe_env(spec, cfg["env_kwargs"], "env_kwargs", source)
        _probe_env(spec, {**cfg["env_kwargs"], **cfg["eval"]["env_kwargs"]}, "eval.env_kwargs", source)

    from stable_baselines3.common.vec_env import VecNormalize

    _check_keys(cfg["normalize"], _params(VecNormalize.__init__)[0] - {"self", "venv", "training"}, "normalize", source)
    cls = algo_class(algo)
    if cfg["policy"] is None:
        cfg["policy"] = ALGOS[algo][2]
    if not isinstance(cfg["policy"], str) or cfg["policy"] not in cls.policy_aliases:
        raise ValueError(
            f"{source}: policy must be one of {sorted(cls.policy_aliases)} for {algo}, got {cfg['policy']!r}"
        )
    cfg["policy_kwargs"] = _mapping(cfg["policy_kwargs"], "policy_kwargs", source)
    pol_names, pol_var_kw = _params(cls.policy_aliases[cfg["policy"]].__init__)
    _check_keys(
        cfg["policy_kwargs"],
        None if pol_var_kw else pol_names - {"self", "observation_space", "action_space", "lr_schedule"},
        "policy_kwargs",
        source,
    )

    for key in ("n_envs", "total_timesteps", "torch_threads", "numba_threads"):
        _positive_int(cfg[key], key, source)
    if cfg["max_episode_steps"] is not None:
        _positive_int(cfg["max_episode_steps"], "max_episode_steps", source)
    if cfg["frame_stack"] is not None:
        _positive_int(cfg["frame_stack"], "frame_stack", source, minimum=2)
    if isinstance(cfg["seed"], bool) or not isinstance(cfg["seed"], int) or cfg["seed"] < 0:
        raise ValueError(f"{source}: seed must be an int >= 0, got {cfg['seed']!r}")
    ls = cfg["warm_start_log_std"]
    if ls is not None and (isinstance(ls, bool) or not isinstance(ls, (int, float)) or not -20.0 <= ls <= 2.0):
        raise ValueError(f"{source}: warm_start_log_std must be null or a number in [-20, 2], got {ls!r}")
    ev = cfg["eval"]
    for key in ("n_envs", "n_eval_episodes", "eval_freq"):
        _positive_int(ev[key], f"eval.{key}", source)
    if ev["seed"] is not None:
        _positive_int(ev["seed"], "eval.seed", source, minimum=0)
    _positive_int(cfg["checkpoint"]["save_freq"], "checkpoint.save_freq", source)
    for key in SCHEDULE_KEYS:
        if key in cfg:
            try:
                parse_schedule(cfg[key], key)
            except ValueError as exc:
                raise ValueError(f"{source}: {exc}") from None
    for key in ("n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts", "gradient_steps"):
        if key in cfg and not (algo not in ON_POLICY and key == "gradient_steps" and cfg[key] == -1):
            _positive_int(cfg[key], key, source, minimum=0 if key == "learning_starts" else 1)
    return cfg


# --------------------------------------------------------------------------------------------- derived numbers
#: Keys added after runs were made, at the value that leaves a run as it was before them: left out of the
#: fingerprint at that value, so that those runs still resume and shipped configs still compare equal.
NEUTRAL_DEFAULTS: dict[str, Any] = {"warm_start_log_std": None}


def defining(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """What defines the run: ``cfg`` without ``NOT_IN_FINGERPRINT`` and without ``NEUTRAL_DEFAULTS`` at their value."""
    return {
        k: v
        for k, v in cfg.items()
        if k not in NOT_IN_FINGERPRINT and not (k in NEUTRAL_DEFAULTS and v == NEUTRAL_DEFAULTS[k])
    }


def fingerprint(cfg: Mapping[str, Any]) -> str:
    """A hash of what defines the run (``defining``): equal configs, equal runs."""
    core = defining(cfg)
    blob = json.dumps(core, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def config_diff(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two resolved configs (sections compared key by key)."""
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key), b.get(key)
        if isinstance(va, Mapping) and isinstance(vb, Mapping):
            out += config_diff(va, vb, f"{prefix}{key}.")
        elif va != vb:
            out.append(f"{prefix}{key}")
    return out


def rollout_size(cfg: Mapping[str, Any]) -> tuple[int | None, str]:
    """Env steps per learn() iteration (the granularity of ``total_timesteps``) and what it is made of."""
    n_envs = int(cfg["n_envs"])
    if cfg["algo"] in ON_POLICY:
        n_steps = int(cfg.get("n_steps", inspect.signature(algo_class(cfg["algo"])).parameters["n_steps"].default))
        return n_steps * n_envs, f"whole rollouts of n_steps {n_steps} x n_envs {n_envs}"
    tf = cfg.get("train_freq", inspect.signature(algo_class(cfg["algo"])).parameters["train_freq"].default)
    freq, unit = (tf, "step") if isinstance(tf, int) else (int(tf[0]), str(tf[1]))
    if unit != "step":
        return None, f"whole collections of {freq} episode(s) per env"
    return freq * n_envs, f"whole collections of train_freq {freq} x n_envs {n_envs}"


def effective_timesteps(cfg: Mapping[str, Any], start: int = 0) -> int | None:
    """The step count learn() ends at when asked for ``total_timesteps`` from ``start`` (None: episode-based)."""
    unit, _ = rollout_size(cfg)
    total = int(cfg["total_timesteps"])
    if unit is None:
        return None
    if start >= total:
        return start
    return start + math.ceil((total - start) / unit) * unit
