"""Writing the numpy export of an SB3 model (``export_policy``; see ``crawler_gym.inference`` for the format and
``NumpyPolicy``, which runs it). Needs SB3 and torch (the ``train`` extra) when called; importing it needs numpy
only.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .inference import (
    _ACTIVATION_PARAMS,
    EXPORT_FORMAT,
    EXPORT_SUFFIX,
    EXPORT_TOLERANCE,
    EXPORT_VERSION,
    VECNORMALIZE_FILE,
    NumpyPolicy,
    _sha256,
    export_path,
    max_action_difference,
)
from .policies import SB3Policy, _model_file, load_policy


def _export_arrays(policy: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Header and arrays of an ``SB3Policy`` whose model is an MLP ``ActorCriticPolicy`` with a Box action space.

    Raises ``ValueError`` for anything the numpy form cannot reproduce (a recurrent or CNN policy, a discrete
    action space, dict observations, an activation without a numpy form)."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution, StateDependentNoiseDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor

    model = policy.model
    pol = model.policy
    what = f"{type(model).__name__} with {type(pol).__name__}"
    if not isinstance(pol, ActorCriticPolicy) or any(isinstance(m, torch.nn.RNNBase) for m in pol.modules()):
        raise ValueError(f"{what}: only a feed-forward ActorCriticPolicy (PPO, A2C) can be exported")
    if not isinstance(pol.action_space, spaces.Box) or len(pol.action_space.shape) != 1:
        raise ValueError(f"{what}: the action space must be a flat Box, got {pol.action_space}")
    if not isinstance(pol.observation_space, spaces.Box) or len(pol.observation_space.shape) != 1:
        raise ValueError(f"{what}: the observation space must be a flat Box, got {pol.observation_space}")
    if not isinstance(pol.pi_features_extractor, FlattenExtractor):
        raise ValueError(f"{what}: the actor's features extractor must be FlattenExtractor (an MLP policy)")
    dist = pol.action_dist
    if not isinstance(dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
        raise ValueError(f"{what}: the action distribution must be Gaussian, got {type(dist).__name__}")

    weights: list[np.ndarray] = []
    biases: list[np.ndarray] = []
    activations: list[dict[str, Any]] = []

    def linear(m: torch.nn.Linear) -> None:
        weights.append(m.weight.detach().cpu().numpy().astype(np.float32))
        bias = m.bias.detach().cpu().numpy() if m.bias is not None else np.zeros(m.out_features)
        biases.append(bias.astype(np.float32))
        activations.append({"name": "Identity"})

    for m in pol.mlp_extractor.policy_net:
        if isinstance(m, torch.nn.Linear):
            linear(m)
        elif type(m).__name__ in _ACTIVATION_PARAMS and activations and activations[-1]["name"] == "Identity":
            name = type(m).__name__
            activations[-1] = {"name": name, **{k: float(getattr(m, k)) for k in _ACTIVATION_PARAMS[name]}}
        else:
            raise ValueError(f"{what}: layer {m!r} of mlp_extractor.policy_net has no numpy form")
    if not isinstance(pol.action_net, torch.nn.Linear):
        raise ValueError(f"{what}: action_net must be a Linear layer, got {pol.action_net!r}")
    linear(pol.action_net)
    # gSDE with squash_output takes tanh of the mean (its bijector) before predict rescales it to the bounds.
    if getattr(dist, "bijector", None) is not None:
        activations[-1] = {"name": "Tanh"}

    net_in = weights[0].shape[1]
    if net_in != pol.observation_space.shape[0]:
        raise ValueError(f"{what}: the network takes {net_in} inputs, the observations are {pol.observation_space}")
    depth = policy.frame_stack or 1
    if net_in % depth:
        raise ValueError(f"{what}: frame_stack {depth} does not divide the observation size {net_in}")
    arrays: dict[str, np.ndarray] = {}
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        arrays[f"weight_{i}"], arrays[f"bias_{i}"] = w, b
    arrays["action_low"] = np.asarray(pol.action_space.low, dtype=np.float32)
    arrays["action_high"] = np.asarray(pol.action_space.high, dtype=np.float32)
    if isinstance(dist, DiagGaussianDistribution):
        arrays["log_std"] = pol.log_std.detach().cpu().numpy().astype(np.float32)

    vn = policy.vecnormalize
    norm = vn is not None and bool(getattr(vn, "norm_obs", False))
    if norm:
        rms = vn.obs_rms
        if isinstance(rms, dict):
            raise ValueError(f"{what}: dict observation statistics cannot be exported")
        arrays["obs_mean"] = np.asarray(rms.mean, dtype=np.float64)
        arrays["obs_var"] = np.asarray(rms.var, dtype=np.float64)
        if arrays["obs_mean"].shape != (net_in // depth,):
            raise ValueError(
                f"{what}: VecNormalize statistics of shape {arrays['obs_mean'].shape} for a network input of {net_in} "
                f"with frame_stack {depth}"
            )
    import stable_baselines3

    header: dict[str, Any] = {
        "format": EXPORT_FORMAT,
        "version": EXPORT_VERSION,
        "algo": type(model).__name__,
        "policy": type(pol).__name__,
        "n_layers": len(weights),
        "layer_sizes": [net_in, *(int(w.shape[0]) for w in weights)],
        "activations": activations,
        "obs_dim": net_in // depth,
        "frame_stack": depth,
        "action_dim": int(weights[-1].shape[0]),
        "unscale": bool(pol.squash_output),
        "norm_obs": norm,
        "epsilon": float(vn.epsilon) if norm else None,
        "clip_obs": float(vn.clip_obs) if norm else None,
        "exported_with": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__},
    }
    return header, arrays


def from_sb3(policy: Any) -> NumpyPolicy:
    """The numpy copy of a ``crawler_gym.policies.SB3Policy`` (its model, VecNormalize and frame stack), as
    ``NumpyPolicy``."""
    header, arrays = _export_arrays(policy)
    return NumpyPolicy.from_arrays(header, arrays)


def _check_observations(policy: Any, n: int = 256, steps: int = 4, seed: int = 0) -> np.ndarray:
    """``(steps, n, obs_dim)`` synthetic observations for an ``SB3Policy``: the VecNormalize statistics' mean
    plus Gaussian spreads of 0.5-3 standard deviations, and one row in eight far enough out (20 std) that
    normalisation clips it."""
    rng = np.random.default_rng(seed)
    vn = policy.vecnormalize
    space = policy.model.observation_space
    depth = policy.frame_stack or 1
    dim = space.shape[0] // depth
    if vn is not None and getattr(vn, "norm_obs", False):
        mean, std = np.asarray(vn.obs_rms.mean), np.sqrt(np.asarray(vn.obs_rms.var) + vn.epsilon)
    else:
        mean, std = np.zeros(dim), np.ones(dim)
    spread = rng.uniform(0.5, 3.0, size=(steps, n, 1))
    spread[:, ::8] = 20.0
    return (mean + std * spread * rng.standard_normal((steps, n, dim))).astype(np.float32)


def export_policy(
    path: str | os.PathLike[str], algo: str | None = None, tolerance: float = EXPORT_TOLERANCE
) -> tuple[Path, float]:
    """Write the numpy export of a model zip (or its folder) beside it and check it against SB3.

    The check runs SB3's ``predict`` (through ``load_policy``'s ``SB3Policy``: the saved VecNormalize, the
    config's frame stack) and the export on ``_check_observations`` and keeps the file only if no action differs by
    more than ``tolerance``. Needs SB3 and torch (the ``train`` extra).

    Returns (the export's path, the largest |action difference| found)."""
    zp = _model_file(path)
    sb3 = load_policy(zp, algo=algo, backend="sb3")
    assert isinstance(sb3, SB3Policy)
    header, arrays = _export_arrays(sb3)
    vp = zp.parent / VECNORMALIZE_FILE
    header["sources"] = {
        "model": {"file": zp.name, "sha256": _sha256(zp)},
        "vecnormalize": {"file": vp.name, "sha256": _sha256(vp)} if vp.is_file() else None,
    }
    out = export_path(zp)
    tmp = out.with_name(f"{out.stem}.partial{EXPORT_SUFFIX}")
    # Plain numeric arrays and the header as a unicode string array: np.load(allow_pickle=False) reads it all.
    payload: dict[str, Any] = {"header": np.array(json.dumps(header, sort_keys=True)), **arrays}
    np.savez(tmp, **payload)
    try:
        diff = max_action_difference(sb3, NumpyPolicy.load(tmp), _check_observations(sb3))
        if not diff <= tolerance:
            raise ValueError(f"{zp}: the export's actions differ from SB3's by {diff:.3g} > {tolerance:g}")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out, diff
