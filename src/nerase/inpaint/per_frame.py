"""Inpainting each frame on its own, in 2D: nothing ties the frames together.

:func:`per_frame_inpaint` is baseline (a) of the removal table (each photo's whole object mask
inpainted, what video inpainting does); :func:`inpaint_rest` paints, in the full method and in
baseline (c), only the masked pixels nothing else filled (no photo saw behind the object there and
no carried never-seen area covers them).
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from nerase.inpaint.backends import inpaint
from nerase.scene import Scene


def inpaint_rest(images: list[np.ndarray], masks: list[np.ndarray], filled: list[np.ndarray], method: str = "telea",
                 model=None, radius: int = 5) -> tuple[list[np.ndarray], int]:
    """The masked pixels outside ``filled`` (no photo showed what is behind the object there, and
    no carried NSA covers them) inpainted in each frame (2D, as baseline (a) does for the whole
    mask). Returns the images and the number of pixels inpainted."""
    out, n = [], 0
    for img, m, f in zip(images, masks, filled, strict=True):
        hole = m & ~f
        n += int(hole.sum())
        out.append(inpaint(img, hole, method, radius, model) if hole.any() and not hole.all() else img)
    return out, n


def per_frame_inpaint(scene: Scene, masks: list[np.ndarray], method: str = "telea", model=None, radius: int = 5,
                      progress: bool = True) -> list[np.ndarray]:
    """Baseline (a): each photo's whole object mask inpainted in 2D, frame by frame."""
    out = []
    for i in tqdm(range(len(scene)), desc="inpaint", disable=not progress, mininterval=5.0):
        photo = scene.image(i).astype(np.float32) / 255.0
        out.append(inpaint(photo, masks[i], method, radius, model) if masks[i].any() else photo)
    return out
