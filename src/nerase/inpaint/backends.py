"""2D inpainting backends: OpenCV's classical methods, and a user-supplied ONNX model (e.g. a LaMa export).

Every backend fills ``image`` (HxWx3, float in [0, 1] or uint8) where ``hole`` (HxW bool) is True
and returns a float32 image in [0, 1] equal to the input outside the hole.

``telea`` / ``ns``
    ``cv2.inpaint`` (fast marching, Navier-Stokes), radius ``radius`` px. Smooth fills: right for
    small holes in plain surfaces.
``fsr_fast`` / ``fsr_best``
    ``cv2.xphoto.inpaint`` frequency-selective reconstruction: continues texture (a floor's pattern)
    into the hole. Note its mask convention: non-zero = VALID pixel (the reverse of ``cv2.inpaint``),
    and it needs a preallocated ``dst``.
``shiftmap``
    ``cv2.xphoto.inpaint`` shift-map: copies patches from elsewhere in the image.
``patch``
    :func:`~nerase.inpaint.patch.patch_inpaint`: multi-scale PatchMatch completion with Wexler's
    coherence voting; given ``depth`` (the hole's and the photo's), patches are also matched by
    depth, so a hole pixel takes texture from the surface at its depth.
``onnx``
    :class:`OnnxInpainter`: a model with inputs ``image [1, 3, H, W]`` (RGB, [0, 1]) and
    ``mask [1, 1, H, W]`` (1 = hole), output ``[1, 3, H, W]`` in [0, 1] (LaMa's export contract;
    many exports answer in 0-255 instead: ``output_scale``, below). Inputs are padded to a multiple
    of ``pad_to`` (8) by reflection, or resized to the model's fixed size when it has one.

The ONNX output's scale (``OnnxInpainter(output_scale=...)``): ``"unit"`` reads it as 0-1,
``"255"`` as 0-255, and ``"auto"`` (the default, what ``removal.inpaint.model`` uses) decides on
each output: largest value above :data:`AUTO_255_ABOVE` (1.5) means 0-255, else 0-1. Whichever
scale is read, the output must fit it (:data:`OUTPUT_RANGES`: 0-1 from -0.05 to 1.5, 0-255 from
-12.75 to 267.75, the rest clipped as always); one that fits neither (a tanh model's [-1, 1],
logits, 16-bit values) is an :class:`~nerase.io.InputError` naming the model file. The scale read
is logged (logger ``nerase.inpaint``) with the reason the first time, and again whenever an
``auto`` guess differs from the previous output's.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import cv2
import numpy as np

from nerase.inpaint.patch import DEPTH_WEIGHT, patch_inpaint
from nerase.io import InputError
from nerase.onnxrt import open_session

METHODS = ("telea", "ns", "fsr_fast", "fsr_best", "shiftmap", "patch", "onnx")

log = logging.getLogger("nerase.inpaint")

#: ``output_scale="auto"``: an ONNX output whose largest value is above this is read as 0-255.
AUTO_255_ABOVE = 1.5
#: The values an ONNX output read on each scale may take (outside its nominal range they are
#: clipped); outside these it fits neither scale and is refused. 0-1 reaches up to the auto threshold.
OUTPUT_RANGES = {"unit": (-0.05, AUTO_255_ABOVE), "255": (-0.05 * 255.0, 1.05 * 255.0)}


def _as_float(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype == np.uint8:
        return img.astype(np.float32) / 255.0
    return np.clip(img.astype(np.float32), 0.0, 1.0)


def _check(image: np.ndarray, hole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    img = _as_float(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"inpaint: image must be HxWx3, got {img.shape}")
    h = np.asarray(hole, bool)
    if h.shape != img.shape[:2]:
        raise ValueError(f"inpaint: hole is {h.shape} but the image is {img.shape[:2]}")
    return img, h


def inpaint(image: np.ndarray, hole: np.ndarray, method: str = "telea", radius: int = 5, model=None,
            depth: np.ndarray | None = None, depth_weight: float = DEPTH_WEIGHT,
            source: np.ndarray | None = None) -> np.ndarray:
    """Fill ``hole`` in ``image`` with ``method`` (see the module docstring); ``model`` for ``onnx``;
    ``depth`` (HxW z-depth, 0 unknown) guides ``patch`` (its log-depth term weighs ``depth_weight``)
    and ``source`` (HxW bool) restricts where its patches come from; the others ignore both."""
    if method not in METHODS:
        raise ValueError(f"inpaint method must be one of {', '.join(METHODS)}, got {method!r}")
    img, h = _check(image, hole)
    if not h.any():
        return img.copy()
    if h.all():
        raise ValueError("inpaint: the hole covers the whole image; nothing to fill it from")
    if method == "onnx":
        if model is None:
            raise ValueError("inpaint method 'onnx' needs a model (OnnxInpainter)")
        out = model(img, h)
    elif method == "patch":
        out = patch_inpaint(img, h, depth=depth, depth_weight=depth_weight, source=source)
    elif method in ("telea", "ns"):
        flag = cv2.INPAINT_TELEA if method == "telea" else cv2.INPAINT_NS
        u8 = np.round(img * 255).astype(np.uint8)
        out = cv2.inpaint(u8, h.astype(np.uint8) * 255, int(radius), flag).astype(np.float32) / 255.0
    else:
        kind = {
            "fsr_fast": cv2.xphoto.INPAINT_FSR_FAST,
            "fsr_best": cv2.xphoto.INPAINT_FSR_BEST,
            "shiftmap": cv2.xphoto.INPAINT_SHIFTMAP,
        }[method]
        valid = (~h).astype(np.uint8) * 255  # xphoto: non-zero = VALID
        src = np.round(img * 255).astype(np.uint8)  # xphoto reads 8-bit images (float input is misread)
        if method == "shiftmap":  # shift-map works in Lab
            src = cv2.cvtColor(src, cv2.COLOR_RGB2Lab)
        dst = np.zeros_like(src)  # xphoto needs the output preallocated
        cv2.xphoto.inpaint(src, valid, dst, kind)
        if method == "shiftmap":
            dst = cv2.cvtColor(dst, cv2.COLOR_Lab2RGB)
        out = dst.astype(np.float32) / 255.0
    out = np.where(h[..., None], out, img).astype(np.float32)
    if not np.isfinite(out).all():
        raise FloatingPointError(f"inpaint ({method}) returned NaN/inf")
    return out


class OnnxInpainter:
    """An ONNX inpainting model: ``(image [1,3,H,W] in [0,1], mask [1,1,H,W], 1 = hole) -> [1,3,H,W]``.

    Args:
        path: the ``.onnx`` file (user-supplied; nothing is downloaded).
        pad_to: dynamic-size models get inputs padded (reflect) to a multiple of this.
        output_scale: ``"auto"`` (an output whose largest value is above 1.5 is read as 0-255,
            else as 0-1), ``"unit"`` (0-1) or ``"255"`` (0-255); an output that fits neither
            range is an :class:`~nerase.io.InputError` (see the module docstring).
        threads: onnxruntime intra-op threads (0: its default).

    ``scale`` is the scale the last output was read on (``"unit"`` or ``"255"``; None before the first).
    """

    def __init__(self, path: str | os.PathLike, pad_to: int = 8, output_scale: str = "auto", threads: int = 0):
        self.path = Path(path)
        if output_scale not in ("auto", "unit", "255"):
            raise ValueError(f"output_scale must be auto, unit or 255, got {output_scale!r}")
        self.session = open_session(self.path, "inpainting model", threads)
        inputs = self.session.get_inputs()
        if len(inputs) != 2:
            raise InputError(f"{self.path}: an inpainting model takes 2 inputs (image, mask), this one takes {len(inputs)}")
        shapes = [list(i.shape) for i in inputs]
        if len(shapes[0]) != 4 or shapes[0][1] != 3 or len(shapes[1]) != 4 or shapes[1][1] != 1:
            raise InputError(f"{self.path}: inputs must be image [1, 3, H, W] and mask [1, 1, H, W], got {shapes}")
        self.names = [i.name for i in inputs]
        hw = shapes[0][2:]
        self.fixed = tuple(hw) if all(isinstance(x, int) and x > 0 for x in hw) else None
        self.pad_to = int(pad_to)
        self.output_scale = output_scale
        self.scale: str | None = None

    def __call__(self, image: np.ndarray, hole: np.ndarray) -> np.ndarray:
        img, h = _check(image, hole)
        H, W = h.shape
        if self.fixed:
            fh, fw = self.fixed
            x = cv2.resize(img, (fw, fh), interpolation=cv2.INTER_AREA)
            m = cv2.resize(h.astype(np.float32), (fw, fh), interpolation=cv2.INTER_NEAREST)
        else:
            ph, pw = (-H) % self.pad_to, (-W) % self.pad_to
            x = np.pad(img, ((0, ph), (0, pw), (0, 0)), mode="reflect") if ph or pw else img
            m = np.pad(h.astype(np.float32), ((0, ph), (0, pw)), mode="reflect") if ph or pw else h.astype(np.float32)
        x = np.ascontiguousarray(x.transpose(2, 0, 1)[None], np.float32)
        m = (m > 0.5).astype(np.float32)[None, None]
        y = np.asarray(self.session.run(None, {self.names[0]: x, self.names[1]: m})[0], np.float32)
        if y.ndim != 4 or y.shape[:2] != (1, 3):
            raise InputError(f"{self.path}: the output must be [1, 3, H, W], got {list(y.shape)}")
        if self._read_scale(y) == "255":
            y = y / 255.0
        y = y[0].transpose(1, 2, 0)
        y = cv2.resize(y, (W, H), interpolation=cv2.INTER_LINEAR) if self.fixed else y[:H, :W]
        return np.clip(y, 0.0, 1.0)

    def _read_scale(self, y: np.ndarray) -> str:
        """The scale output ``y`` is read on (``"unit"`` or ``"255"``), logged with the reason;
        an :class:`~nerase.io.InputError` naming the model when ``y`` fits neither range."""
        if np.isnan(y).all():
            raise InputError(f"{self.path}: the inpainting model's output is NaN everywhere")
        lo, hi = float(np.nanmin(y)), float(np.nanmax(y))  # an infinite value fits no scale
        if self.output_scale == "auto":
            scale = "255" if hi > AUTO_255_ABOVE else "unit"
            why = f"output_scale auto: largest value {hi:.4g} {'>' if scale == '255' else '<='} {AUTO_255_ABOVE}"
        else:
            scale, why = self.output_scale, f"output_scale {self.output_scale}"
        low, high = OUTPUT_RANGES[scale]
        if lo < low or hi > high:
            fits = "fits neither [0, 1] nor [0, 255]" if self.output_scale == "auto" else (
                f"does not fit [0, {'255' if scale == '255' else '1'}]")
            raise InputError(
                f"{self.path}: the inpainting model's output spans [{lo:.4g}, {hi:.4g}], which {fits} ({why}: "
                f"read as {'0-255' if scale == '255' else '0-1'}, values allowed in [{low:.4g}, {high:.4g}]); "
                "the model must answer in [0, 1] or [0, 255]"
            )
        if scale != self.scale:
            msg = "%s: output read as %s (%s; values span [%.4g, %.4g])"
            args = (self.path, "0-255" if scale == "255" else "0-1", why, lo, hi)
            if self.scale is None:
                log.info(msg, *args)
            else:
                log.warning(msg + ", unlike the previous output: check the model's output scale", *args)
            self.scale = scale
        return scale
