"""Inpainting each frame on its own, in 2D: nothing ties the frames together.

:func:`per_frame_inpaint` is baseline (a) of the removal table (each photo's whole object mask
inpainted, what video inpainting does); :func:`inpaint_rest` paints, in the full method and in
baseline (c), only the masked pixels nothing else filled (no photo saw behind the object there and
no carried never-seen area covers them).
"""

from __future__ import annotations

import logging

import numpy as np
from tqdm import tqdm

from nerase.inpaint.backends import inpaint
from nerase.io import InputError
from nerase.scene import Scene

log = logging.getLogger("nerase.inpaint")


def inpaint_rest(images: list[np.ndarray], masks: list[np.ndarray], filled: list[np.ndarray], method: str = "telea",
                 model=None, radius: int = 5, names: list[str] | None = None,
                 warn: bool = True) -> tuple[list[np.ndarray], int, list[int]]:
    """The masked pixels outside ``filled`` (no photo showed what is behind the object there, and
    no carried NSA covers them) inpainted in each frame (2D, as baseline (a) does for the whole
    mask). Returns the images, the number of pixels inpainted and the frames left as they were
    because their hole is the whole image.

    A frame whose every pixel is masked and none filled has nothing to inpaint from: it keeps
    ``images[i]`` (the skip render) as it is. That is a decision, not an error (one such frame
    need not stop the step): it is logged as a warning (``names``: the frames' names for the
    message; ``warn`` False for a trial painting that is redone), its pixels are not counted as
    inpainted, and the caller records the frames in its report (``frames_fully_masked``, see
    :func:`fully_masked_report`)."""
    out, n, whole = [], 0, []
    for i, (img, m, f) in enumerate(zip(images, masks, filled, strict=True)):
        hole = m & ~f
        if hole.any() and hole.all():
            whole.append(i)
            out.append(img)
            continue
        n += int(hole.sum())
        out.append(inpaint(img, hole, method, radius, model) if hole.any() else img)
    if whole and warn:
        log.warning("%d frame(s) masked over the whole image with no pixel filled from a photo: nothing to "
                    "inpaint them from, kept as rendered: %s", len(whole),
                    ", ".join(names[i] if names else str(i) for i in whole))
    return out, n, whole


def fully_masked_report(whole: list[int], names: list[str]) -> dict:
    """The report's record of :func:`inpaint_rest`'s whole-image holes: ``frames_fully_masked``
    (how many) and ``fully_masked_frames`` (their names); empty when there are none."""
    return {"frames_fully_masked": len(whole), "fully_masked_frames": [names[i] for i in whole]} if whole else {}


def per_frame_inpaint(scene: Scene, masks: list[np.ndarray], method: str = "telea", model=None, radius: int = 5,
                      progress: bool = True) -> list[np.ndarray]:
    """Baseline (a): each photo's whole object mask inpainted in 2D, frame by frame; a mask that
    covers the whole image (nothing to inpaint from) is an :class:`~nerase.io.InputError` naming the frame."""
    out = []
    for i in tqdm(range(len(scene)), desc="inpaint", disable=not progress, mininterval=5.0):
        photo = scene.image(i).astype(np.float32) / 255.0
        if masks[i].all():
            raise InputError(f"frame {scene.frames[i].name}: the object mask covers the whole image; "
                             "nothing to inpaint it from")
        out.append(inpaint(photo, masks[i], method, radius, model) if masks[i].any() else photo)
    return out
