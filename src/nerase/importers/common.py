"""Pieces shared by the format readers: intrinsics matrices, OpenGL-to-OpenCV axes, mask lookup.

(Image listing and the natural name order are :func:`nerase.io.list_images` and
:func:`nerase.io.natural_key`, shared with the COLMAP fallback.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nerase.io import IMAGE_EXTENSIONS


def intrinsics_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)


def opengl_to_opencv(c2w: np.ndarray) -> np.ndarray:
    """Camera-to-world with OpenGL camera axes (x right, y up, z back) to OpenCV axes."""
    out = np.array(c2w, dtype=np.float64, copy=True)
    out[:3, 1:3] *= -1.0
    return out


def find_mask(stem: str, folders: list[Path]) -> Path | None:
    """First file in ``folders`` whose name is ``stem`` plus an image extension (or ``stem.ext.png``)."""
    for folder in folders:
        if not folder.is_dir():
            continue
        for ext in IMAGE_EXTENSIONS:
            for cand in (folder / f"{stem}{ext}", folder / f"{stem}.jpg{ext}", folder / f"{stem}.png{ext}"):
                if cand.is_file():
                    return cand
    return None
