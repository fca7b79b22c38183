"""Policies for ``CrawlerStep-v0`` with Stable-Baselines3's ``predict`` signature.

- ``ConstantSpeedPolicy``: the paper's experiment, a constant belt speed (default ``params.baseline_speed``,
  0.12 m/s): the reference a learned policy has to beat.
- ``load_policy(path)``: a trained SB3 / sb3-contrib model (``.zip``; PPO unless the run's ``config.yaml`` names
  another ``algo``), with the observation normalisation of a ``VecNormalize`` saved beside it as
  ``vecnormalize.pkl`` and the config's ``frame_stack`` history applied inside ``predict``, so it acts on the raw
  observations of the env. Where SB3 (or torch) cannot be imported it runs the model's numpy export instead
  (``crawler_gym.inference.NumpyPolicy``); every shipped model carries one.
- ``load_sb3(path)``: the SB3 model and its ``VecNormalize`` for code that uses SB3's own API.
- ``DelayedActionPolicy(policy, steps)``: another policy's actions, ``steps`` control steps late (actuation
  latency on the evaluation side).

All take one observation ``(9,)`` (returning an action ``(1,)``) or a batch ``(n, 9)`` (returning ``(n, 1)``).

Numpy exports: ``crawler_gym.inference`` runs them (``NumpyPolicy``, numpy only) and ``crawler_gym.policy_export``
writes them (``export_policy``, needs SB3); the names of ``crawler_gym.inference`` that callers use are re-exported
here.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from .inference import EXPORT_FORMAT as EXPORT_FORMAT
from .inference import EXPORT_SUFFIX as EXPORT_SUFFIX
from .inference import EXPORT_TOLERANCE as EXPORT_TOLERANCE
from .inference import EXPORT_VERSION as EXPORT_VERSION
from .inference import VECNORMALIZE_FILE as VECNORMALIZE_FILE
from .inference import FrameStack as FrameStack
from .inference import NumpyPolicy as NumpyPolicy
from .inference import export_path as export_path
from .inference import max_action_difference as max_action_difference
from .physics import DEFAULT_PARAMS, CrawlerParams
from .physics.parameters import check_range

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
    observations as that wrapper does (``FrameStack``: oldest first; zeros before the episode's first observation;
    a row restarts where ``episode_start`` is True, or when the batch size changes)."""

    def __init__(self, model: Any, vecnormalize: Any | None = None, frame_stack: int | None = None) -> None:
        if frame_stack is not None and (isinstance(frame_stack, bool) or int(frame_stack) < 1):
            raise ValueError(f"frame_stack must be None or an int >= 1, got {frame_stack!r}")
        self.model = model
        self.vecnormalize = vecnormalize
        self.frame_stack = int(frame_stack) if frame_stack and int(frame_stack) > 1 else None
        self._stacker = FrameStack(self.frame_stack) if self.frame_stack else None

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32)
        vn = self.vecnormalize
        if vn is None or not getattr(vn, "norm_obs", False):
            return obs
        return np.asarray(vn.normalize_obs(obs), dtype=np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = self.normalize(observation)
        if self._stacker is not None:
            obs = self._stacker(obs, episode_start)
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


def _algo_module(name: str) -> Any:
    """The module that defines algorithm ``name`` (sb3_contrib or stable_baselines3); raises ``ImportError`` when
    it (or torch) is not installed."""
    import importlib

    return importlib.import_module("sb3_contrib" if name in CONTRIB_ALGOS else "stable_baselines3")


def _missing_sb3(name: str) -> str:
    module = "sb3-contrib" if name in CONTRIB_ALGOS else "stable-baselines3"
    return f"algo {name} needs {module}: pip install 'crawler_gym[train]'"


def _algo_class(name: str, mod: Any = None) -> Any:
    if mod is None:
        try:
            mod = _algo_module(name)
        except ImportError:
            raise ValueError(_missing_sb3(name)) from None
    cls = getattr(mod, name, None)
    if cls is None:
        raise ValueError(f"algo must name a stable_baselines3 or sb3_contrib algorithm (e.g. 'PPO'), got {name!r}")
    return cls


def _model_file(path: str | os.PathLike[str]) -> Path:
    """The model zip ``path`` names: the file, ``path.zip``, or in a folder ``best_model.zip``, ``model.zip`` or
    its one zip."""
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
    return p


def _load_vecnormalize(model_path: Path) -> Any | None:
    """The ``vecnormalize.pkl`` beside ``model_path`` (unpickling it needs SB3), set to evaluation; None if absent."""
    vn_path = model_path.parent / VECNORMALIZE_FILE
    if not vn_path.is_file():
        return None
    with open(vn_path, "rb") as fh:
        vn = pickle.load(fh)  # a VecNormalize without its venv: normalize_obs needs only its statistics
    vn.training = False
    vn.norm_reward = False
    return vn


#: ``load_policy``'s backends: "auto" (SB3 if it imports, else the numpy export), "sb3" or "numpy".
BACKENDS = ("auto", "sb3", "numpy")


def load_policy(
    path: str | os.PathLike[str],
    algo: str | None = None,
    device: str = "cpu",
    frame_stack: int | None = None,
    backend: Literal["auto", "sb3", "numpy"] = "auto",
) -> SB3Policy | NumpyPolicy:
    """Load an SB3 model zip (a file, or a folder holding ``best_model.zip``, ``model.zip`` or one zip) and the
    ``vecnormalize.pkl`` beside it if present.

    Args:
        path: the model zip or its folder (or, for the numpy backend, the ``.npz`` export itself).
        algo: the algorithm class name that saved it (``PPO``, ``SAC``, ``RecurrentPPO``, ``TQC``, ...); None: the
            ``algo`` of the run's ``config.yaml`` (beside the model or one folder up), else "PPO".
        device: torch device for the policy (default "cpu": inference of a small MLP); unused by numpy.
        frame_stack: the ``VecFrameStack`` depth it was trained with; None: the config's ``frame_stack`` (the
            export's, for numpy), else none.
        backend: "sb3" loads the zip with SB3 (``SB3Policy``); "numpy" runs the export ``<stem>.npz`` beside it
            (``NumpyPolicy``: the same actions within float32 rounding, no torch); "auto"
            is "sb3" when SB3 (and for its algorithms sb3-contrib) can be imported, else "numpy" if the export
            exists.

    Raises:
        FileNotFoundError: no such model.
        ValueError: an unknown algo or backend; SB3 missing and no export beside the zip; an export made from
            another model.zip or vecnormalize.pkl than the ones beside it.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if Path(path).suffix == EXPORT_SUFFIX and Path(path).is_file():
        if backend == "sb3":
            raise ValueError(f"backend 'sb3' needs the model zip, not its numpy export {path}")
        return NumpyPolicy.load(path, algo=algo, frame_stack=frame_stack)
    p = _model_file(path)
    cfg = _run_config(p) if algo is None or frame_stack is None else {}
    named = algo or cfg.get("algo")  # an export records its algorithm: check it only against a stated one
    wanted = _ALGO_NAMES.get(str(named).lower(), str(named)) if named else None
    name = wanted or "PPO"
    if backend == "numpy":
        return NumpyPolicy.load(export_path(p), algo=wanted, frame_stack=frame_stack)
    try:
        mod = _algo_module(name)
    except ImportError:
        npz = export_path(p)
        if backend == "auto" and npz.is_file():
            # No SB3 or torch here (a plain install): the shipped numpy export acts the same.
            return NumpyPolicy.load(npz, algo=wanted, frame_stack=frame_stack)
        hint = f"; or, where SB3 is installed, export it to {npz.name}: crawler_gym.policy_export.export_policy('{p}')"
        raise ValueError(_missing_sb3(name) + ("" if backend == "sb3" else hint)) from None
    cls = _algo_class(name, mod)
    model = cls.load(str(p), device=device)
    vn = _load_vecnormalize(p)
    stack = frame_stack if frame_stack is not None else cfg.get("frame_stack")
    return SB3Policy(model, vn, frame_stack=stack)


def load_sb3(
    path: str | os.PathLike[str], env: Any = None, algo: str | None = None, device: str = "cpu"
) -> tuple[Any, Any]:
    """The SB3 model of a run folder or shipped model and its saved ``VecNormalize``, for code that uses SB3's own
    API (``model.predict``, ``evaluate_policy``, ``model.learn`` to fine-tune).

    Why it is needed: every shipped policy was trained behind ``VecNormalize``, so the network expects observations
    shifted and scaled by the training statistics in ``vecnormalize.pkl``; ``PPO.load("model.zip")`` alone knows
    nothing of them, and on the raw observations the shipped step policies still climb a 100 mm step but wait in
    front of a 170 mm one until the time limit.
    (``load_policy`` applies the statistics inside ``predict`` and needs none of this.)

    Args:
        path: the model zip or its folder (as ``load_policy`` takes it).
        env: None, or an env to wrap: a ``VecEnv`` or a Gymnasium env (put in a ``DummyVecEnv``); it becomes
            ``VecNormalize(env)`` with the saved statistics, then ``VecFrameStack`` if the run's config has a
            ``frame_stack``, and is attached to the model (``model.get_env()``).
        algo: as ``load_policy``'s (None: the run config's, else PPO).
        device: torch device.

    Returns ``(model, vecnormalize)``. Without ``env``, ``vecnormalize`` is the saved statistics object (None
    when there is no ``vecnormalize.pkl`` beside the model): call ``vecnormalize.normalize_obs(obs)`` on each raw
    observation before ``model.predict`` (and stack frames yourself for a frame-stacked run). With ``env``, it is
    the wrapped ``VecEnv`` to step: its observations come out normalised (and stacked). The statistics are frozen
    either way: ``training=False`` (evaluation must not move them) and ``norm_reward=False`` (rewards are the env's).
    """
    p = _model_file(path)
    cfg = _run_config(p)
    name = algo or str(cfg.get("algo") or "PPO")
    name = _ALGO_NAMES.get(name.lower(), name)
    cls = _algo_class(name)
    if env is None:
        return cls.load(str(p), device=device), _load_vecnormalize(p)
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecFrameStack, VecNormalize

    venv = env if isinstance(env, VecEnv) else DummyVecEnv([lambda: env])
    wrapped: Any = venv
    vn_path = p.parent / VECNORMALIZE_FILE
    if vn_path.is_file():
        wrapped = VecNormalize.load(str(vn_path), venv)
        wrapped.training = False
        wrapped.norm_reward = False
    if cfg.get("frame_stack") and int(cfg["frame_stack"]) > 1:
        wrapped = VecFrameStack(wrapped, n_stack=int(cfg["frame_stack"]))
    # load(env=...), not set_env: the env may have another number of sub-envs than the training one.
    return cls.load(str(p), env=wrapped, device=device), wrapped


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
