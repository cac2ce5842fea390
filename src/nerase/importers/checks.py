"""Checks on camera parameters shared by every importer: finite, rigid poses and valid intrinsics."""

from __future__ import annotations

import numpy as np

from nerase.io import InputError

#: Largest allowed deviation of R^T R from the identity and of det(R) from +1.
RIGID_TOL = 1e-3


def check_pose(c2w: np.ndarray, where: str) -> np.ndarray:
    """Return ``c2w`` as a float64 4x4 matrix, or raise naming ``where`` when it is not a rigid pose."""
    m = np.asarray(c2w, dtype=np.float64)
    if m.shape == (3, 4):
        m = np.vstack([m, [0.0, 0.0, 0.0, 1.0]])
    if m.shape != (4, 4):
        raise InputError(f"{where}: pose must be 3x4 or 4x4, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise InputError(f"{where}: pose contains NaN or inf")
    if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
        raise InputError(f"{where}: last pose row must be [0 0 0 1], got {m[3].tolist()}")
    r = m[:3, :3]
    ortho = np.abs(r.T @ r - np.eye(3)).max()
    det = np.linalg.det(r)
    if ortho > RIGID_TOL or abs(det - 1.0) > RIGID_TOL:
        raise InputError(
            f"{where}: rotation is not rigid (max |R^T R - I| = {ortho:.3g}, det = {det:.6g}); "
            "poses must be rotations plus translations, without scale, shear or reflection"
        )
    return m


def check_intrinsics(fx: float, fy: float, cx: float, cy: float, width: int, height: int, where: str) -> None:
    """Raise naming ``where`` unless the pinhole parameters are finite and focal lengths positive."""
    vals = np.array([fx, fy, cx, cy], dtype=np.float64)
    if not np.all(np.isfinite(vals)):
        raise InputError(f"{where}: intrinsics contain NaN or inf (fx={fx}, fy={fy}, cx={cx}, cy={cy})")
    if fx <= 0 or fy <= 0:
        raise InputError(f"{where}: focal length must be positive, got fx={fx}, fy={fy}")
    if width <= 0 or height <= 0:
        raise InputError(f"{where}: image size must be positive, got {width}x{height}")

