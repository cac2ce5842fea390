"""The training losses of the field, each with its gradient: colour MSE and depth Huber."""

from __future__ import annotations

import numpy as np


def rgb_loss(pred: np.ndarray, gt: np.ndarray, weight: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """Mean squared colour error of a batch: ``(loss, pred - gt, dloss/dpred)``. ``weight`` (per
    ray, >= 0; None: 1) scales each ray's squared error; the mean still divides by every ray."""
    diff = pred - gt
    if weight is None:
        return float(np.mean(diff**2)), diff, (2.0 / diff.size) * diff
    w = np.asarray(weight, diff.dtype)[:, None]
    return float(np.mean(w * diff**2)), diff, (2.0 / diff.size) * w * diff


def depth_huber_loss(depth: np.ndarray, target: np.ndarray, weight: float, sigma: float,
                     confidence: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """``weight`` times the mean Huber loss of ``(depth - target) / sigma`` over the rays with a target
    (``target > 0``; the mean divides by at least 1): quadratic within one sigma, linear beyond, so
    rays whose expected depth is still far off (background not yet learned) do not dominate.
    ``confidence`` (per ray, in [0, 1]; estimated depth's) scales each ray's term; None: 1.
    Returns ``(loss, dloss/ddepth)`` (float32)."""
    valid = target > 0
    nv = max(int(valid.sum()), 1)
    r = np.where(valid, (depth - target) / sigma, 0.0)
    ar = np.abs(r)
    per_ray = np.where(ar <= 1, 0.5 * r * r, ar - 0.5)
    g = np.clip(r, -1.0, 1.0)
    if confidence is not None:
        per_ray = per_ray * confidence
        g = g * confidence
    loss = weight * float(np.sum(per_ray)) / nv
    grad = (weight / nv / sigma * g).astype(np.float32)
    return loss, grad
