"""The climb criterion: has a crawler climbed the step (its whole belt beyond the face and on the top, level and
settled)? Shared by ``BatchSimulator.climbed``, ``simulate`` and the terrain task.
"""

from __future__ import annotations

import math

import numpy as np


def climb_criterion(
    outline: np.ndarray,
    x: np.ndarray,
    z: np.ndarray,
    pitch: np.ndarray,
    vz: np.ndarray,
    omega: np.ndarray,
    step_x: np.ndarray | float,
    step_height: np.ndarray | float,
    tol: float = 0.03,
    offset: np.ndarray | None = None,
) -> np.ndarray:
    """(R,) bool: every point of the body-frame ``outline`` ((R, K, 2) or (1, K, 2), plus ``offset`` (R, 2) if
    given) at the poses (x, z, pitch) is beyond the step face and above ``step_height - tol``, level (|pitch| < 6 deg)
    and settled (|omega| < 0.3 rad/s, |vz| < 0.05 m/s), on a real step (height > 0). Shared by
    ``BatchSimulator.climbed`` and ``simulate``."""
    level = np.abs(pitch) < math.radians(6.0)
    settled = (np.abs(omega) < 0.3) & (np.abs(vz) < 0.05)
    ok = level & settled & (step_height > 0)
    if ok.any():  # a necessary condition first: one outline point beyond the face (cheap, rules out the approach)
        one = outline[..., 0, :] if offset is None else outline[..., 0, :] + offset
        ok &= x + np.cos(pitch) * one[..., 0] - np.sin(pitch) * one[..., 1] > step_x
    idx = np.flatnonzero(ok)
    if idx.size == 0:  # the full outline test is the costly part: only on the rows where the rest holds
        return ok
    rows = outline[idx] if outline.shape[0] > 1 else outline
    if offset is not None:
        rows = rows + offset[idx, None]
    c, s = np.cos(pitch[idx])[:, None], np.sin(pitch[idx])[:, None]
    wx = x[idx, None] + c * rows[..., 0] - s * rows[..., 1]
    wz = z[idx, None] + s * rows[..., 0] + c * rows[..., 1]
    sx, sh = np.broadcast_to(step_x, ok.shape)[idx], np.broadcast_to(step_height, ok.shape)[idx]  # scalars or (R,)
    ok[idx] = (wx.min(axis=1) > sx) & (wz.min(axis=1) > sh - tol)
    return ok
