"""Policies for ``CrawlerStep-v0`` with Stable-Baselines3's ``predict`` signature.

- ``ConstantSpeedPolicy``: the paper's experiment, a constant belt speed (default ``params.baseline_speed``,
  0.12 m/s): the reference a learned policy has to beat.
- ``load_policy(path)``: a trained SB3 PPO model (``.zip``), with the observation normalisation of a
  ``VecNormalize`` saved beside it as ``vecnormalize.pkl`` applied inside ``predict``, so it acts on the raw
  observations of the env.

Both take one observation ``(9,)`` (returning an action ``(1,)``) or a batch ``(n, 9)`` (returning ``(n, 1)``).
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from .physics import DEFAULT_PARAMS, CrawlerParams
from .physics.parameters import check_range

#: File name of the VecNormalize statistics that ``load_policy`` looks for beside the model.
VECNORMALIZE_FILE = "vecnormalize.pkl"
#: The policies shipped inside the package (installed with it as package data), one folder each.
MODELS_DIR = Path(__file__).resolve().parent / "models"


def shipped_model(name: str = "ppo_crawler_step") -> Path:
    """Path of the shipped model ``name`` (``crawler_gym/models/<name>/model.zip``); it may not exist."""
    return MODELS_DIR / name / "model.zip"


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
    """An SB3 model whose ``predict`` first applies the saved ``VecNormalize`` observation normalisation."""

    def __init__(self, model: Any, vecnormalize: Any | None = None) -> None:
        self.model = model
        self.vecnormalize = vecnormalize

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
        return self.model.predict(
            self.normalize(observation), state=state, episode_start=episode_start, deterministic=deterministic
        )

    def __repr__(self) -> str:
        norm = "with VecNormalize" if self.vecnormalize is not None else "no VecNormalize"
        return f"SB3Policy({type(self.model).__name__}, {norm})"


def load_policy(path: str | Path, algo: str = "PPO", device: str = "cpu") -> SB3Policy:
    """Load an SB3 model zip (a file, or a folder holding ``best_model.zip``, ``model.zip`` or one zip) and the
    ``vecnormalize.pkl`` beside it if present.

    Args:
        path: the model zip or its folder.
        algo: the stable_baselines3 algorithm class name that saved it (default "PPO").
        device: torch device for the policy (default "cpu": inference of a small MLP).
    """
    import stable_baselines3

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
    cls = getattr(stable_baselines3, algo, None)
    if cls is None:
        raise ValueError(f"algo must name a stable_baselines3 algorithm (e.g. 'PPO'), got {algo!r}")
    model = cls.load(str(p), device=device)
    vn = None
    vn_path = p.parent / VECNORMALIZE_FILE
    if vn_path.is_file():
        with open(vn_path, "rb") as fh:
            vn = pickle.load(fh)  # a VecNormalize without its venv: normalize_obs needs only its statistics
        vn.training = False
    return SB3Policy(model, vn)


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
        act, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                         deterministic=deterministic)  # fmt: skip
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
