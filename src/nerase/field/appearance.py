"""Per-image appearance codes: an affine colour transform per training image (exposure, white balance).

Rendered colour c becomes ``A_i c + b_i`` for image i before the loss, so the field itself learns
the scene's colour and the per-image drift goes into (A_i, b_i). Initialised to the identity and
optimised with Adam alongside the field; held-out views are rendered with the identity. A
checkpoint keeps each training image's code by its name (``appearance``); :func:`apply_code`
puts one on a rendered image, so a training view is scored against its photo as it was fitted.
"""

from __future__ import annotations

import numpy as np


def code_matrices(codes) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of codes (..., 12): the 3x3 offset from the identity, row-major, then the bias; the one
    reading of the code layout, for training (:meth:`AppearanceCodes.matrices`) and scoring."""
    codes = np.asarray(codes, np.float64)
    return codes[..., :9].reshape(*codes.shape[:-1], 3, 3) + np.eye(3), codes[..., 9:]


def apply_code(rgb: np.ndarray, code) -> np.ndarray:
    """``rgb`` (..., 3) through one image's code, as :meth:`AppearanceCodes.apply` does in training."""
    a, b = code_matrices(code)
    return (np.asarray(rgb, np.float64) @ a.T + b).astype(np.float32)


class AppearanceCodes:
    def __init__(self, n_images: int, lr: float = 1e-3, beta1: float = 0.9, beta2: float = 0.99, eps: float = 1e-8):
        self.params = np.zeros((n_images, 12), np.float64)  # 3x3 (offset from identity) + 3 bias
        self.m1 = np.zeros_like(self.params)
        self.m2 = np.zeros_like(self.params)
        self.lr, self.beta1, self.beta2, self.eps = lr, beta1, beta2, eps
        self.step_count = 0

    def matrices(self, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return code_matrices(self.params[images])

    def apply(self, rgb: np.ndarray, images: np.ndarray) -> np.ndarray:
        a, b = self.matrices(images)
        return (np.einsum("nij,nj->ni", a, rgb) + b).astype(np.float32)

    def backward(self, rgb: np.ndarray, images: np.ndarray, grad_out: np.ndarray) -> np.ndarray:
        """Accumulate dL/d(codes); return dL/d(rendered rgb)."""
        a, _ = self.matrices(images)
        g_a = np.einsum("ni,nj->nij", grad_out, rgb).reshape(-1, 9)
        grad = np.zeros_like(self.params)
        np.add.at(grad, images, np.concatenate([g_a, grad_out], axis=1))
        self._adam(grad, np.unique(images))
        return np.einsum("nji,nj->ni", a, grad_out).astype(np.float32)

    def _adam(self, grad: np.ndarray, rows: np.ndarray) -> None:
        self.step_count += 1
        g = grad[rows]
        self.m1[rows] = self.beta1 * self.m1[rows] + (1 - self.beta1) * g
        self.m2[rows] = self.beta2 * self.m2[rows] + (1 - self.beta2) * g * g
        mh = self.m1[rows] / (1 - self.beta1**self.step_count)
        vh = self.m2[rows] / (1 - self.beta2**self.step_count)
        self.params[rows] -= self.lr * mh / (np.sqrt(vh) + self.eps)
