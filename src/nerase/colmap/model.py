"""Reading a COLMAP model (text or binary) into plain per-image dicts in OpenCV conventions.

Conventions of :func:`reconstruction_to_cameras`
-------------------------------------------------
* Camera axes: COLMAP's camera frame already is OpenCV's (x right, y down, z forward), so
  ``c2w`` is simply the inverse of COLMAP's ``cam_from_world``.
* Pixel coordinates: COLMAP puts the *centre* of the top-left pixel at (0.5, 0.5), OpenCV at
  (0, 0).  ``K`` therefore uses ``cx = cx_colmap - 0.5`` and ``cy = cy_colmap - 0.5``; focal
  lengths and distortion coefficients are unchanged (both libraries apply distortion to the
  same normalised image coordinates).  ``params`` keeps COLMAP's raw values.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pycolmap

from nerase.io import InputError

__all__ = ["SUPPORTED_CAMERA_MODELS", "reconstruction_to_cameras"]

# COLMAP parameter order per model -> (fx, fy, cx, cy, OpenCV distortion coefficients).
# OpenCV's distortion vector is (k1, k2, p1, p2[, k3[, k4, k5, k6]]).
SUPPORTED_CAMERA_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV", "FULL_OPENCV")


def _intrinsics(model: str, params: np.ndarray, where: str) -> tuple[float, float, float, float, np.ndarray]:
    """(fx, fy, cx, cy, OpenCV dist) in COLMAP's pixel convention for a supported model."""
    p = [float(v) for v in params]
    expected = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 4, "RADIAL": 5, "OPENCV": 8, "FULL_OPENCV": 12}
    if model not in expected:
        raise InputError(
            f"{where}: camera model {model} is not supported (supported: {', '.join(SUPPORTED_CAMERA_MODELS)})"
        )
    if len(p) != expected[model]:
        raise InputError(f"{where}: camera model {model} needs {expected[model]} parameters, got {len(p)}")
    if model == "SIMPLE_PINHOLE":
        f, cx, cy = p
        return f, f, cx, cy, np.zeros(4)
    if model == "PINHOLE":
        fx, fy, cx, cy = p
        return fx, fy, cx, cy, np.zeros(4)
    if model == "SIMPLE_RADIAL":
        f, cx, cy, k = p
        return f, f, cx, cy, np.array([k, 0.0, 0.0, 0.0])
    if model == "RADIAL":
        f, cx, cy, k1, k2 = p
        return f, f, cx, cy, np.array([k1, k2, 0.0, 0.0])
    if model == "OPENCV":
        fx, fy, cx, cy, k1, k2, p1, p2 = p
        return fx, fy, cx, cy, np.array([k1, k2, p1, p2])
    # FULL_OPENCV: k1 k2 p1 p2 k3 k4 k5 k6 is exactly OpenCV's rational-model order.
    fx, fy, cx, cy = p[:4]
    return fx, fy, cx, cy, np.array(p[4:])


def reconstruction_to_cameras(model_dir: str | Path) -> list[dict[str, Any]]:
    """Read a COLMAP model (text or binary) into one dict per *registered* image, sorted by name.

    Each dict holds:

    * ``name``: image name as stored in the model;
    * ``width``, ``height``: image size in pixels;
    * ``model``: COLMAP camera model name; ``params``: COLMAP's raw parameters (list);
    * ``K``: 3x3 intrinsics in OpenCV's pixel convention (``cx = cx_colmap - 0.5``, same for y);
    * ``dist``: OpenCV distortion coefficients, ``(k1, k2, p1, p2)`` for SIMPLE_RADIAL, RADIAL
      and OPENCV (missing terms 0), zeros(4) for the pinhole models, and
      ``(k1, k2, p1, p2, k3, k4, k5, k6)`` (OpenCV's rational model) for FULL_OPENCV;
    * ``c2w``: 4x4 camera-to-world, OpenCV camera axes (x right, y down, z forward).

    Raises InputError when the folder holds no readable model or a camera uses another model.
    """
    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise InputError(f"{model_dir}: COLMAP model folder not found")
    try:
        rec = pycolmap.Reconstruction(model_dir)
    except Exception as exc:  # pycolmap raises ValueError/RuntimeError with a C++ check message
        raise InputError(f"{model_dir}: not a readable COLMAP model ({exc})") from None

    cameras = []
    for image_id in rec.reg_image_ids():
        image = rec.image(image_id)
        cam = rec.camera(image.camera_id)
        model = cam.model.name
        fx, fy, cx, cy, dist = _intrinsics(model, cam.params, f"{model_dir}: camera {cam.camera_id}")
        K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
        w2c = np.eye(4)
        w2c[:3, :] = image.cam_from_world().matrix()
        R = w2c[:3, :3]
        c2w = np.eye(4)
        c2w[:3, :3] = R.T
        c2w[:3, 3] = -R.T @ w2c[:3, 3]
        cameras.append(
            {
                "name": image.name,
                "width": int(cam.width),
                "height": int(cam.height),
                "model": model,
                "params": [float(v) for v in cam.params],
                "K": K,
                "dist": dist,
                "c2w": c2w,
            }
        )
    if not cameras:
        raise InputError(f"{model_dir}: COLMAP model has no registered images")
    cameras.sort(key=lambda c: c["name"])
    return cameras
