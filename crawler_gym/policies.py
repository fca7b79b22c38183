"""Policies for ``CrawlerStep-v0`` with Stable-Baselines3's ``predict`` signature.

- ``ConstantSpeedPolicy``: the paper's experiment, a constant belt speed (default ``params.baseline_speed``,
  0.12 m/s): the reference a learned policy has to beat.
- ``load_policy(path)``: a trained SB3 / sb3-contrib model (``.zip``; PPO unless the run's ``config.yaml`` names
  another ``algo``), with the observation normalisation of a ``VecNormalize`` saved beside it as
  ``vecnormalize.pkl`` and the config's ``frame_stack`` history applied inside ``predict``, so it acts on the raw
  observations of the env.
- ``DelayedActionPolicy(policy, steps)``: another policy's actions, ``steps`` control steps late (actuation
  latency on the evaluation side).

Both take one observation ``(9,)`` (returning an action ``(1,)``) or a batch ``(n, 9)`` (returning ``(n, 1)``).
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .physics import DEFAULT_PARAMS, CrawlerParams
from .physics.parameters import check_range

#: File name of the VecNormalize statistics that ``load_policy`` looks for beside the model.
VECNORMALIZE_FILE = "vecnormalize.pkl"
#: The policies shipped inside the package (installed with it as package data), one folder each.
MODELS_DIR = Path(__file__).resolve().parent / "models"


#: Shipped model names that are gone, with where their policy went (one home per model: none is shipped twice).
RENAMED_MODELS = {"ppo_crawler_step_tall": "ppo_crawler_step"}


def shipped_model(name: str = "ppo_crawler_step") -> Path:
    """Path of the shipped model ``name`` (``crawler_gym/models/<name>/model.zip``); it may not exist.

    Raises:
        ValueError: ``name`` is a removed name (``RENAMED_MODELS``); the message names the model that replaced it.
    """
    if name in RENAMED_MODELS:
        # An error, not a silent alias: the old default's name now means another policy, so a caller of the old
        # tall name should learn that it is now the default rather than keep a name that no folder carries.
        raise ValueError(
            f"shipped model {name!r} is now the default {RENAMED_MODELS[name]!r}: "
            f"use shipped_model({RENAMED_MODELS[name]!r})"
        )
    return MODELS_DIR / name / "model.zip"


class Policy(Protocol):
    """What the envs' users call on a policy: SB3's ``predict`` (a model of SB3 or sb3-contrib, or any policy of
    this module)."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class ConstantSpeedPolicy:
    """Command ``speed`` [m/s] all the time (as the normalised action ``speed / max_speed``).

    Args:
        speed: belt speed [m/s] in [-max_speed, max_speed]; None: ``params.baseline_speed`` (0.12 m/s).
        params: physics parameters giving ``max_speed`` and ``baseline_speed`` (default ``DEFAULT_PARAMS``).
    """

    def __init__(self, speed: float | None = None, params: CrawlerParams | None = None) -> None:
        p = params or DEFAULT_PARAMS
        umax = p.motor.max_speed
        self.speed = check_range("speed", p.baseline_speed if speed is None else speed, -umax, umax)
        self.action_value = np.float32(self.speed / umax)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        shape = (obs.shape[0], 1) if obs.ndim == 2 else (1,)
        return np.full(shape, self.action_value, dtype=np.float32), state

    def __repr__(self) -> str:
        return f"ConstantSpeedPolicy(speed={self.speed:g})"


class SB3Policy:
    """An SB3 model whose ``predict`` first applies the saved ``VecNormalize`` observation normalisation and, for a
    model trained on ``VecFrameStack(n_stack=frame_stack)``, stacks the last ``frame_stack`` normalised
    observations as that wrapper does (oldest first; zeros before the episode's first observation; a row restarts
    where ``episode_start`` is True, or when the batch size changes)."""

    def __init__(self, model: Any, vecnormalize: Any | None = None, frame_stack: int | None = None) -> None:
        if frame_stack is not None and (isinstance(frame_stack, bool) or int(frame_stack) < 1):
            raise ValueError(f"frame_stack must be None or an int >= 1, got {frame_stack!r}")
        self.model = model
        self.vecnormalize = vecnormalize
        self.frame_stack = int(frame_stack) if frame_stack and int(frame_stack) > 1 else None
        self._stack: np.ndarray | None = None  # (n, frame_stack, obs_dim)

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32)
        vn = self.vecnormalize
        if vn is None or not getattr(vn, "norm_obs", False):
            return obs
        return np.asarray(vn.normalize_obs(obs), dtype=np.float32)

    def _stacked(self, obs: np.ndarray, episode_start: np.ndarray | None, depth: int) -> np.ndarray:
        """``obs`` with the previous ``depth - 1`` normalised observations of its row before it."""
        single = obs.ndim == 1
        o = obs[None] if single else obs
        st = self._stack
        if st is None or st.shape[0] != o.shape[0] or st.shape[2] != o.shape[1]:
            st = self._stack = np.zeros((o.shape[0], depth, o.shape[1]), dtype=np.float32)
        elif episode_start is not None:
            st[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0.0
        st[:, :-1] = st[:, 1:].copy()
        st[:, -1] = o
        flat = st.reshape(o.shape[0], -1).copy()
        return flat[0] if single else flat

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = self.normalize(observation)
        if self.frame_stack:
            obs = self._stacked(obs, episode_start, self.frame_stack)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)

    def __repr__(self) -> str:
        norm = "with VecNormalize" if self.vecnormalize is not None else "no VecNormalize"
        stack = f", frame_stack={self.frame_stack}" if self.frame_stack else ""
        return f"SB3Policy({type(self.model).__name__}, {norm}{stack})"


#: Algorithms ``load_policy`` knows by name: stable_baselines3's, and sb3-contrib's RecurrentPPO and TQC.
CONTRIB_ALGOS = ("RecurrentPPO", "TQC", "ARS", "CrossQ", "MaskablePPO", "QRDQN", "TRPO")
#: Case-insensitive spellings (the RL Zoo's ``ppo_lstm`` is RecurrentPPO).
_ALGO_NAMES = {n.lower(): n for n in ("PPO", "A2C", "SAC", "TD3", "DDPG", "DQN", *CONTRIB_ALGOS)}
_ALGO_NAMES.update(ppo_lstm="RecurrentPPO", recurrent_ppo="RecurrentPPO")


def _run_config(model_path: Path) -> dict[str, Any]:
    """The ``config.yaml`` of the run a model belongs to: beside it (the run folder's model.zip) or one folder up
    (best_model/, checkpoints/); {} if there is none."""
    import yaml

    for folder in (model_path.parent, model_path.parent.parent):
        cfg = folder / "config.yaml"
        if cfg.is_file():
            data = yaml.safe_load(cfg.read_text()) or {}
            return data if isinstance(data, dict) else {}
    return {}


def _algo_class(name: str) -> Any:
    import importlib

    module = "sb3_contrib" if name in CONTRIB_ALGOS else "stable_baselines3"
    try:
        mod = importlib.import_module(module)
    except ImportError:
        raise ValueError(f"algo {name} needs {module.replace('_', '-')}: pip install 'crawler_gym[train]'") from None
    cls = getattr(mod, name, None)
    if cls is None:
        raise ValueError(f"algo must name a stable_baselines3 or sb3_contrib algorithm (e.g. 'PPO'), got {name!r}")
    return cls


def load_policy(
    path: str | os.PathLike[str], algo: str | None = None, device: str = "cpu", frame_stack: int | None = None
) -> SB3Policy:
    """Load an SB3 model zip (a file, or a folder holding ``best_model.zip``, ``model.zip`` or one zip) and the
    ``vecnormalize.pkl`` beside it if present.

    Args:
        path: the model zip or its folder.
        algo: the algorithm class name that saved it (``PPO``, ``SAC``, ``RecurrentPPO``, ``TQC``, ...); None: the
            ``algo`` of the run's ``config.yaml`` (beside the model or one folder up), else "PPO".
        device: torch device for the policy (default "cpu": inference of a small MLP).
        frame_stack: the ``VecFrameStack`` depth it was trained with; None: the config's ``frame_stack``, else
            none.
    """
    p = Path(path)
    if p.is_dir():
        zips = sorted(p.glob("*.zip"))
        named = [p / n for n in ("best_model.zip", "model.zip") if (p / n).is_file()]
        if named:
            p = named[0]
        elif len(zips) == 1:
            p = zips[0]
        else:
            raise ValueError(f"policy folder {path} must hold best_model.zip, model.zip or exactly one .zip")
    elif not p.is_file() and p.with_suffix(".zip").is_file():
        p = p.with_suffix(".zip")
    if not p.is_file():
        raise FileNotFoundError(f"policy file not found: {path}")
    cfg = _run_config(p) if algo is None or frame_stack is None else {}
    name = algo or str(cfg.get("algo") or "PPO")
    cls = _algo_class(_ALGO_NAMES.get(name.lower(), name))
    model = cls.load(str(p), device=device)
    vn = None
    vn_path = p.parent / VECNORMALIZE_FILE
    if vn_path.is_file():
        with open(vn_path, "rb") as fh:
            vn = pickle.load(fh)  # a VecNormalize without its venv: normalize_obs needs only its statistics
        vn.training = False
    stack = frame_stack if frame_stack is not None else cfg.get("frame_stack")
    return SB3Policy(model, vn, frame_stack=stack)


class DelayedActionPolicy:
    """Wrap a policy so that its actions reach the env ``steps`` control steps late (an actuation latency of
    ``steps * frame_skip * dt``, 20 ms a step at the default 50 Hz); until then the command is ``initial``
    (0: the belt stays stopped, as at rest).

    The delay line of each batch row restarts where ``episode_start`` is True (a row without ``episode_start``
    information restarts on the first call or when the batch size changes). An evaluation-side stand-in for
    the env's own latency randomization: the observation's command channel then shows the applied command.
    """

    def __init__(self, policy: Any, steps: int, initial: float = 0.0) -> None:
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 0 <= steps <= 1000:
            raise ValueError(f"steps must be an int in [0, 1000], got {steps!r}")
        self.policy = policy
        self.steps = int(steps)
        self.initial = float(check_range("initial", initial, -1.0, 1.0))
        self._queue: np.ndarray | None = None  # (steps, n, action_dim), oldest first

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        act, state = self.policy.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        act = np.asarray(act, dtype=np.float32)
        if self.steps == 0:
            return act, state
        single = act.ndim == 1
        a = act[None] if single else act
        q = self._queue
        if q is None or q.shape[1:] != a.shape:
            q = self._queue = np.full((self.steps, *a.shape), self.initial, dtype=np.float32)
        elif episode_start is not None:
            q[:, np.asarray(episode_start, dtype=bool).reshape(-1)] = self.initial
        out = q[0].copy()
        q[:-1] = q[1:]
        q[-1] = a
        return (out[0] if single else out), state

    def __repr__(self) -> str:
        return f"DelayedActionPolicy({self.policy!r}, steps={self.steps})"
