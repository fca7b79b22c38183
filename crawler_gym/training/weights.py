"""Warm starts: a trained policy's weights loaded into a new model of the same algorithm, on the same observation,
on a frame stack of it or on an extension of it (``python -m training.recipes train --init``,
``callbacks.WarmStartCallback``).

Nothing here imports SB3 or torch: the functions act on the models they are given.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .run_folder import MODEL_FILE


def load_weights(model: Any, zip_path: str | Path, extended: bool = False) -> str:
    """Load the weights of the SB3 model saved at ``zip_path`` into ``model`` (same algorithm); returns what was
    loaded. Same observation size: weights and optimizer state, exactly. A ``model`` on a k-frame stack of the
    saved model's observation: the first layer of each network gets the saved weights on the newest frame
    (``VecFrameStack`` puts it last) and zeros on the k - 1 older ones, the rest is copied, the optimizer starts
    fresh; the new policy then acts (and values) exactly as the saved one. ``extended``: the new observation is the
    saved one with columns appended (e.g. ``privileged_obs``): the saved weights on the first columns, zeros on the
    new ones, so again the same actions and values at the start. Anything else: ValueError."""
    n_new = int(np.prod(model.observation_space.shape))
    src_model = type(model).load(str(zip_path), device=model.device)
    n_old = int(np.prod(src_model.observation_space.shape))
    if n_new == n_old:
        model.set_parameters(str(zip_path), exact_match=True, device=model.device)
        return "weights, optimizer"
    if extended and n_new < n_old or not extended and n_new % n_old:
        raise ValueError(
            f"--init {zip_path}: its observation has {n_old} values, the new policy's {n_new} "
            + ("(fewer: the new observation must extend it)" if extended else "(neither equal nor a frame stack of it)")
        )
    state = model.policy.state_dict()
    for key, value in src_model.policy.state_dict().items():
        if state[key].shape == value.shape:
            state[key] = value.clone()
        elif value.ndim == 2 and tuple(state[key].shape) == (value.shape[0], n_new) and value.shape[1] == n_old:
            w = state[key].new_zeros(state[key].shape)
            if extended:
                w[:, :n_old] = value  # the saved observation's columns come first
            else:
                w[:, -n_old:] = value  # the newest frame
            state[key] = w
        else:
            raise ValueError(
                f"--init {zip_path}: parameter {key} has shape {tuple(value.shape)}, the new "
                f"policy's {tuple(state[key].shape)}"
            )
    model.policy.load_state_dict(state)
    if extended:
        return f"weights onto the first {n_old} of {n_new} observation columns, a fresh optimizer"
    return f"weights onto the newest of {n_new // n_old} frames, a fresh optimizer"


def extend_statistics(src: Any, fresh: Any, count: float | None = None) -> Any:
    """The saved ``RunningMeanStd`` ``src`` extended to the shape of ``fresh`` (a warm start on an extended
    observation): ``src``'s mean and variance on its columns, ``fresh``'s on the appended ones (what the new env's
    first observations showed), and the count capped at ``count`` (default: ``src``'s). One count weighs every column
    alike: capped at a rollout's samples, the next rollouts bring the appended columns to their data's statistics
    within a few updates (a whole training run's count would hold them where the first observations put them),
    while the saved columns, measured on the same world, move little."""
    n_old = int(np.prod(src.mean.shape))
    out = fresh.__class__(shape=fresh.mean.shape)
    out.mean[:n_old], out.var[:n_old] = src.mean, src.var
    out.mean[n_old:], out.var[n_old:] = fresh.mean[n_old:], fresh.var[n_old:]
    out.count = src.count if count is None else min(float(src.count), float(count))
    return out


def init_model_path(init: str | Path) -> Path:
    """The model zip a warm start from ``init`` (a run folder or a model zip) loads."""
    init = Path(init)
    return init / MODEL_FILE if init.is_dir() else init
