"""A user-supplied ONNX foreground model as the segmentation backend (first frame and refinement).

Model contract (checked when the model is loaded):

* **input 1** (required): the image, float32 ``[1, C, H, W]``, RGB scaled to ``[0, 1]``, with
  ``C = 3``, or ``C = 4`` when the fourth channel is the **prior mask** (1 = object, 0 = not);
* **input 2** (optional): the prior mask alone, float32 ``[1, 1, H, W]`` (same values);
* **output 1**: foreground scores ``[1, 1, H, W]`` (``[1, H, W]`` and ``[H, W]`` work too), either
  probabilities in ``[0, 1]`` or logits (``scores="logits"``; with the default ``"auto"``,
  scores outside ``[0, 1]`` are taken as logits and go through a sigmoid).

The prior is what the pipeline knows about the object in that frame: the depth region or the
click disks in the first frame, the projected or warped mask of a neighbour frame when
propagating. A model without a prior input simply segments the image. ``H`` and ``W`` may be
dynamic (the frame is fed at its own size) or fixed (the image is resized to them bilinearly,
the prior by nearest neighbour, and the scores back to the frame's size).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from nerase.io import InputError
from nerase.onnxrt import open_session

SCORES = ("auto", "probabilities", "logits")


def _static(dim) -> int | None:
    return dim if isinstance(dim, int) and dim > 0 else None


class OnnxSegmenter:
    """Foreground probabilities from an ONNX model that follows the module's contract.

    Args:
        path: the ``.onnx`` file.
        scores: ``"auto"``, ``"probabilities"`` or ``"logits"`` (how to read the output).
        threads: onnxruntime intra-op threads (0 = its default).
    """

    def __init__(self, path: str | os.PathLike, scores: str = "auto", threads: int = 0):
        self.path = Path(path)
        if scores not in SCORES:
            raise ValueError(f"scores must be one of {', '.join(SCORES)}, got {scores!r}")
        self.scores = scores
        self.session = open_session(self.path, "segmentation model", threads)
        inputs = self.session.get_inputs()
        if not 1 <= len(inputs) <= 2:
            raise InputError(f"{self.path}: the model must take 1 or 2 inputs (image[, prior]), it takes {len(inputs)}")
        shape = list(inputs[0].shape)
        if len(shape) != 4 or shape[1] not in (3, 4):
            raise InputError(f"{self.path}: input {inputs[0].name!r} must be [1, 3 or 4, H, W], got {shape}")
        if len(inputs) == 2 and shape[1] == 4:
            raise InputError(f"{self.path}: give the prior either as a 4th image channel or as a 2nd input, not both")
        self.image_input = inputs[0].name
        self.prior_channel = shape[1] == 4
        self.prior_input = inputs[1].name if len(inputs) == 2 else None
        self.size = (_static(shape[3]), _static(shape[2]))  # (W, H) when fixed
        self.output = self.session.get_outputs()[0].name

    @property
    def uses_prior(self) -> bool:
        return self.prior_channel or self.prior_input is not None

    def predict(self, image: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        """Foreground probability (float32 HxW in [0, 1]) of an HxWx3 uint8 RGB image.

        ``prior`` (bool or float HxW) is passed to models that take one (zeros when None).
        """
        h, w = image.shape[:2]
        fw, fh = self.size
        tw, th = fw or w, fh or h
        img = image[..., :3]
        if (tw, th) != (w, h):
            img = cv2.resize(img, (tw, th), interpolation=cv2.INTER_LINEAR)
        x = np.ascontiguousarray(img.astype(np.float32).transpose(2, 0, 1)[None] / 255.0)
        feeds = {}
        if self.uses_prior:
            p = np.zeros((h, w), np.float32) if prior is None else np.asarray(prior, np.float32)
            if p.shape != (h, w):
                raise ValueError(f"prior is {p.shape[::-1]} but the image is {w}x{h}")
            if (tw, th) != (w, h):
                p = cv2.resize(p, (tw, th), interpolation=cv2.INTER_NEAREST)
            p = p[None, None]
            if self.prior_channel:
                x = np.concatenate([x, p], axis=1)
            else:
                feeds[self.prior_input] = np.ascontiguousarray(p)
        feeds[self.image_input] = x
        out = np.asarray(self.session.run([self.output], feeds)[0], np.float32)
        out = np.squeeze(out)
        if out.ndim != 2:
            raise InputError(f"{self.path}: output must be [1, 1, H, W], got shape {out.shape}")
        logits = self.scores == "logits" or (self.scores == "auto" and (out.min() < 0.0 or out.max() > 1.0))
        if logits:
            out = 1.0 / (1.0 + np.exp(-np.clip(out, -60.0, 60.0)))
        if out.shape != (h, w):
            out = cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)
        return np.clip(out, 0.0, 1.0).astype(np.float32)
