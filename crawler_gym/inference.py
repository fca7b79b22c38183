"""Numpy inference of the shipped policies: ``NumpyPolicy`` runs a model's numpy export without torch or SB3.

An SB3 ``ActorCriticPolicy`` (PPO, A2C) with an MLP on a flat ``Box`` observation and a ``Box`` action space acts
deterministically (``predict(obs, deterministic=True)`` behind its ``VecNormalize``) as

    x = clip((o - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)      (VecNormalize.normalize_obs, float32)
    a = clip(action_net(policy_net(x)), low, high)                      (policy.predict for a Box action space)

with ``policy_net`` the Linear + activation stack of ``mlp_extractor.policy_net`` (an MLP policy's features
extractor only flattens); a model trained on ``VecFrameStack(n)`` sees the last ``n`` normalised observations,
oldest first (``FrameStack``), and a gSDE policy with ``squash_output`` takes ``tanh`` of the mean and rescales it to
the bounds instead of clipping. ``crawler_gym.policy_export.export_policy`` writes those arrays beside the model zip
as ``<stem>.npz`` (``model.zip`` -> ``model.npz``, ``export_path``) with a JSON header inside: the layers'
activations, the normalisation constants, the frame-stack depth and the SHA-256 of the zip and of
``vecnormalize.pkl`` they came from, so that an export left behind by a retrained model is refused rather than
silently used. This module needs numpy only. (The shipped exports are written by ``tools/export_policies.py``;
``crawler_gym.policies.load_policy`` loads them.)
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: File name of the VecNormalize statistics that ``load_policy`` looks for beside the model (and that an export
#: records the SHA-256 of).
VECNORMALIZE_FILE = "vecnormalize.pkl"

#: File suffix of an export; it sits beside its model zip with the zip's stem.
EXPORT_SUFFIX = ".npz"
#: The header's ``format`` and ``version``: a reader refuses files of another format or a newer version.
EXPORT_FORMAT = "crawler_gym.numpy_policy"
EXPORT_VERSION = 1
#: Largest |action difference| between SB3 and the export that ``export_policy`` accepts (float32 rounding of two
#: forward passes that sum in different orders is ~1e-7).
EXPORT_TOLERANCE = 1e-5


def export_path(model_zip: str | os.PathLike[str]) -> Path:
    """Where the export of ``model_zip`` lives: beside it, ``<stem>.npz``."""
    return Path(model_zip).with_suffix(EXPORT_SUFFIX)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class FrameStack:
    """The last ``depth`` observations of each batch row, flattened oldest first, as ``VecFrameStack`` stacks
    them: zeros before a row's first observation; a row restarts where ``episode_start`` is True, and every row
    restarts when the batch size or the observation size changes."""

    def __init__(self, depth: int) -> None:
        if isinstance(depth, bool) or int(depth) < 2:
            raise ValueError(f"frame stack depth must be an int >= 2, got {depth!r}")
        self.depth = int(depth)
        self._stack: np.ndarray | None = None  # (n, depth, obs_dim)

    def __call__(self, obs: np.ndarray, episode_start: np.ndarray | None = None) -> np.ndarray:
        single = obs.ndim == 1
        o = obs[None] if single else obs
        st = self._stack
        if st is None or st.shape[0] != o.shape[0] or st.shape[2] != o.shape[1]:
            st = self._stack = np.zeros((o.shape[0], self.depth, o.shape[1]), dtype=np.float32)
        elif episode_start is not None:
            st[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0.0
        st[:, :-1] = st[:, 1:].copy()
        st[:, -1] = o
        flat = st.reshape(o.shape[0], -1).copy()
        return flat[0] if single else flat


# ---------------------------------------------------------------------------------------------- activations
def _activation(spec: Mapping[str, Any]) -> Callable[[np.ndarray], np.ndarray]:
    """The numpy function of a torch activation module, by class name (with its parameters)."""
    name = spec["name"]
    if name == "Identity":
        return lambda x: x
    if name == "Tanh":
        return np.tanh
    if name == "ReLU":
        return lambda x: np.maximum(x, np.float32(0.0))
    if name == "LeakyReLU":
        slope = np.float32(spec.get("negative_slope", 0.01))
        return lambda x: np.where(x >= 0, x, slope * x)
    if name == "ELU":
        alpha = np.float32(spec.get("alpha", 1.0))
        return lambda x: np.where(x > 0, x, alpha * np.expm1(x))
    if name == "Sigmoid":
        return lambda x: (np.float32(1.0) / (np.float32(1.0) + np.exp(-x))).astype(x.dtype)
    if name == "SiLU":
        return lambda x: (x / (np.float32(1.0) + np.exp(-x))).astype(x.dtype)
    raise ValueError(f"activation {name!r} has no numpy form (known: {', '.join(_ACTIVATION_PARAMS)})")


#: Torch activation modules the export knows, with the attributes that parameterise them.
_ACTIVATION_PARAMS: dict[str, tuple[str, ...]] = {
    "Identity": (),
    "Tanh": (),
    "ReLU": (),
    "LeakyReLU": ("negative_slope",),
    "ELU": ("alpha",),
    "Sigmoid": (),
    "SiLU": (),
}


# -------------------------------------------------------------------------------------------------- policy
class NumpyPolicy:
    """A deterministic MLP actor with its observation normalisation and frame stacking, SB3's ``predict`` signature
    (one observation ``(obs_dim,)`` -> ``(action_dim,)``, a batch ``(n, obs_dim)`` -> ``(n, action_dim)``; float32).

    Args:
        weights, biases: the Linear layers, first to last (the last is SB3's ``action_net``); ``weights[i]`` is
            torch's ``(out, in)`` matrix.
        activations: one per layer, ``{"name": <torch module class>, ...parameters}`` (see ``_ACTIVATION_PARAMS``).
        action_low, action_high: the action space bounds.
        obs_mean, obs_var, epsilon, clip_obs: ``VecNormalize``'s ``obs_rms`` and constants; None: no normalisation.
        frame_stack: the ``VecFrameStack`` depth (None or 1: none).
        unscale: SB3's ``squash_output``: map the last layer's output from [-1, 1] to the bounds instead of clipping.
        log_std: the Gaussian's log standard deviations (for ``deterministic=False``); None: deterministic only.
        seed: seed of the generator ``deterministic=False`` samples from.
        header: the export's header (kept for ``repr`` and provenance).
    """

    def __init__(
        self,
        weights: Sequence[np.ndarray],
        biases: Sequence[np.ndarray],
        activations: Sequence[Mapping[str, Any]],
        action_low: np.ndarray,
        action_high: np.ndarray,
        *,
        obs_mean: np.ndarray | None = None,
        obs_var: np.ndarray | None = None,
        epsilon: float = 1e-8,
        clip_obs: float = 10.0,
        frame_stack: int | None = None,
        unscale: bool = False,
        log_std: np.ndarray | None = None,
        seed: int | None = None,
        header: Mapping[str, Any] | None = None,
    ) -> None:
        if not (len(weights) == len(biases) == len(activations) >= 1):
            raise ValueError("weights, biases and activations need one entry per layer (at least the action layer)")
        self.weights = [np.asarray(w, dtype=np.float32) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float32) for b in biases]
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            prev = self.weights[i - 1].shape[0] if i else w.shape[1]
            if w.ndim != 2 or b.shape != (w.shape[0],) or w.shape[1] != prev:
                raise ValueError(f"layer {i}: weight {w.shape} and bias {b.shape} do not chain")
        self.activations = [dict(a) for a in activations]
        self._act = [_activation(a) for a in self.activations]
        self.action_low = np.asarray(action_low, dtype=np.float32)
        self.action_high = np.asarray(action_high, dtype=np.float32)
        self.action_dim = self.weights[-1].shape[0]
        if self.action_low.shape != (self.action_dim,) or self.action_high.shape != (self.action_dim,):
            raise ValueError(f"action bounds must have shape ({self.action_dim},)")
        self.frame_stack = int(frame_stack) if frame_stack and int(frame_stack) > 1 else None
        depth = self.frame_stack or 1
        if self.weights[0].shape[1] % depth:
            raise ValueError(f"frame_stack {depth} does not divide the network's input of {self.weights[0].shape[1]}")
        self.obs_dim = self.weights[0].shape[1] // depth
        if (obs_mean is None) != (obs_var is None):
            raise ValueError("give both obs_mean and obs_var, or neither")
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = None if obs_var is None else np.asarray(obs_var, dtype=np.float64)
        if self.obs_mean is not None and self.obs_mean.shape != (self.obs_dim,):
            raise ValueError(f"obs_mean has shape {self.obs_mean.shape}, the network takes ({self.obs_dim},) a frame")
        self.epsilon = float(epsilon)
        self.clip_obs = float(clip_obs)
        self.unscale = bool(unscale)
        self.log_std = None if log_std is None else np.asarray(log_std, dtype=np.float32)
        self.header = dict(header or {})
        self._rng = np.random.default_rng(seed)
        self._stacker = FrameStack(self.frame_stack) if self.frame_stack else None

    # ------------------------------------------------------------------------------------------ loading
    @classmethod
    def from_arrays(
        cls, header: Mapping[str, Any], arrays: Mapping[str, np.ndarray], frame_stack: int | None = None
    ) -> NumpyPolicy:
        """The policy of an export's header and arrays (``frame_stack``: override the header's depth)."""
        n = int(header["n_layers"])
        norm = bool(header["norm_obs"])
        return cls(
            [arrays[f"weight_{i}"] for i in range(n)],
            [arrays[f"bias_{i}"] for i in range(n)],
            header["activations"],
            arrays["action_low"],
            arrays["action_high"],
            obs_mean=arrays["obs_mean"] if norm else None,
            obs_var=arrays["obs_var"] if norm else None,
            epsilon=float(header["epsilon"]) if norm else 1e-8,
            clip_obs=float(header["clip_obs"]) if norm else 10.0,
            frame_stack=int(header["frame_stack"]) if frame_stack is None else frame_stack,
            unscale=bool(header["unscale"]),
            log_std=arrays.get("log_std"),
            header=header,
        )

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], algo: str | None = None, frame_stack: int | None = None, verify: bool = True
    ) -> NumpyPolicy:
        """Read an export (``<stem>.npz``).

        Args:
            path: the export.
            algo: the algorithm the caller expects (None: any); an export of another one is refused.
            frame_stack: override the export's frame-stack depth (None: the export's).
            verify: refuse an export whose recorded model zip or ``vecnormalize.pkl`` differs from the one now
                beside it (a model retrained or replaced after the export).

        Raises ``FileNotFoundError`` (no export) or ``ValueError`` (not an export, another algorithm, stale)."""
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(
                f"no numpy export {p}: write it where SB3 is installed, with "
                f"crawler_gym.policy_export.export_policy('{p.with_suffix('.zip')}')"
            )
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        try:
            header = json.loads(str(arrays.pop("header")))
        except (KeyError, ValueError):
            raise ValueError(f"{p} is not a crawler_gym policy export (no JSON header)") from None
        if header.get("format") != EXPORT_FORMAT or int(header.get("version", 0)) > EXPORT_VERSION:
            raise ValueError(f"{p}: format {header.get('format')!r} version {header.get('version')!r} is not readable")
        if algo is not None and algo.lower() != str(header["algo"]).lower():
            raise ValueError(f"{p} is an export of a {header['algo']} model, not {algo}")
        if verify:
            _verify_sources(p, header)
        return cls.from_arrays(header, arrays, frame_stack=frame_stack)

    # ----------------------------------------------------------------------------------------- evaluation
    def seed(self, seed: int | None = None) -> None:
        """Reseed the generator that ``predict(..., deterministic=False)`` draws the action noise from."""
        self._rng = np.random.default_rng(seed)

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """``VecNormalize.normalize_obs`` (float64 arithmetic, float32 result, as SB3 computes it)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_mean is None or self.obs_var is None:
            return obs
        z = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def forward(self, x: np.ndarray) -> np.ndarray:
        """The last layer's output (the Gaussian's mean) for network inputs ``x`` ``(n, input)``, float32."""
        h = np.asarray(x, dtype=np.float32)
        for w, b, act in zip(self.weights, self.biases, self._act, strict=True):
            h = act(h @ w.T + b)
        return h

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape == (self.obs_dim,):
            batched = False
        elif obs.ndim == 2 and obs.shape[1] == self.obs_dim:
            batched = True
        else:
            raise ValueError(f"observation must have shape ({self.obs_dim},) or (n, {self.obs_dim}), got {obs.shape}")
        x = self.normalize(obs)
        if self._stacker is not None:
            x = self._stacker(x, episode_start)
        out = self.forward(x if batched else x[None])
        if not deterministic:
            if self.log_std is None:
                raise ValueError("this export has no action noise (gSDE or no log_std): use deterministic=True")
            noise = self._rng.standard_normal(out.shape).astype(np.float32)
            out = (out + np.exp(self.log_std) * noise).astype(np.float32)
        if self.unscale:
            act = self.action_low + np.float32(0.5) * (out + np.float32(1.0)) * (self.action_high - self.action_low)
        else:
            act = np.clip(out, self.action_low, self.action_high)
        act = act.astype(np.float32)
        return (act if batched else act[0]), state

    def __repr__(self) -> str:
        sizes = [self.weights[0].shape[1], *(w.shape[0] for w in self.weights)]
        norm = "with VecNormalize" if self.obs_mean is not None else "no VecNormalize"
        stack = f", frame_stack={self.frame_stack}" if self.frame_stack else ""
        return f"NumpyPolicy({self.header.get('algo', 'MLP')} {'-'.join(map(str, sizes))}, {norm}{stack})"


def _verify_sources(path: Path, header: Mapping[str, Any]) -> None:
    """Refuse an export whose model zip or VecNormalize statistics are not the files beside it now."""
    sources = header.get("sources") or {}
    model = sources.get("model")
    if model:
        zp = path.parent / model["file"]
        if zp.is_file() and _sha256(zp) != model["sha256"]:
            raise ValueError(
                f"{path} was exported from another {model['file']} than the one beside it: re-export it with "
                f"crawler_gym.policy_export.export_policy('{zp}')"
            )
    vn = sources.get("vecnormalize")
    vp = path.parent / VECNORMALIZE_FILE
    if vn is None and vp.is_file():
        raise ValueError(f"{path} was exported without VecNormalize statistics, but {vp.name} is beside it: re-export")
    if vn is not None and vp.is_file() and _sha256(vp) != vn["sha256"]:
        raise ValueError(f"{path} was exported with other statistics than the {vp.name} beside it: re-export it")


def max_action_difference(
    reference: Any, candidate: Any, observations: np.ndarray, episode_start: np.ndarray | None = None
) -> float:
    """Largest |action difference| of two policies' deterministic ``predict`` on the same observations.

    Args:
        reference, candidate: policies with SB3's ``predict``; each is called once per time step.
        observations: ``(T, n, obs_dim)`` (a sequence of batches: frame stacks build up across it) or
            ``(n, obs_dim)`` (one batch).
        episode_start: ``(T, n)`` bool; None: True at the first step only.
    """
    obs = np.asarray(observations, dtype=np.float32)
    if obs.ndim == 2:
        obs = obs[None]
    if obs.ndim != 3:
        raise ValueError(f"observations must be (T, n, obs_dim) or (n, obs_dim), got shape {obs.shape}")
    if episode_start is None:
        starts = np.zeros(obs.shape[:2], dtype=bool)
        starts[0] = True
    else:
        starts = np.asarray(episode_start, dtype=bool).reshape(obs.shape[:2])
    worst = 0.0
    for o, s in zip(obs, starts, strict=True):
        a = np.asarray(reference.predict(o, episode_start=s, deterministic=True)[0], dtype=np.float64)
        b = np.asarray(candidate.predict(o, episode_start=s, deterministic=True)[0], dtype=np.float64)
        if a.shape != b.shape:
            raise ValueError(f"the policies' actions differ in shape: {a.shape} and {b.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            return float("inf")
        worst = max(worst, float(np.max(np.abs(a - b), initial=0.0)))
    return worst
