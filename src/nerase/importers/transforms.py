"""nerfstudio / instant-ngp / Blender ``transforms*.json`` captures.

Poses are camera-to-world with OpenGL camera axes; intrinsics are either ``fl_x``/``fl_y``/
``cx``/``cy``/``w``/``h`` (top level or per frame, per-frame wins) or Blender's
``camera_angle_x``. OpenCV distortion ``k1 k2 [k3 k4] p1 p2`` (``camera_model`` OPENCV) or
fisheye ``k1..k4`` (``OPENCV_FISHEYE``) is undone at import. Their principal point counts pixel
corners from 0 (the top-left pixel's centre is (0.5, 0.5)), so ``cx_opencv = cx - 0.5``.
RGBA images (Blender) give their alpha channel as the object mask.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.importers.checks import check_intrinsics, check_pose
from nerase.importers.common import intrinsics_matrix, opengl_to_opencv
from nerase.io import IMAGE_EXTENSIONS, InputError, natural_key
from nerase.scene import RawFrame, RawScene

INTRINSIC_KEYS = ("fl_x", "fl_y", "cx", "cy", "w", "h", "camera_angle_x", "camera_angle_y", "camera_model")
DIST_KEYS = ("k1", "k2", "k3", "k4", "p1", "p2")


def transforms_files(folder: Path) -> list[Path]:
    """``transforms.json`` or, Blender style, ``transforms_train/val/test.json`` (train first)."""
    single = folder / "transforms.json"
    if single.is_file():
        return [single]
    order = {"train": 0, "val": 1, "test": 2}
    files = sorted(folder.glob("transforms_*.json"), key=lambda p: (order.get(p.stem[11:], 9), p.name))
    return files


def _resolve_image(base: Path, file_path: str) -> Path:
    p = (base / file_path).resolve() if not Path(file_path).is_absolute() else Path(file_path)
    if p.suffix.lower() in IMAGE_EXTENSIONS:
        return p
    for ext in (".png", ".jpg", ".jpeg"):
        cand = p.with_name(p.name + ext)
        if cand.exists():
            return cand
    return p.with_name(p.name + ".png")


def _camera(meta: dict, frame: dict, image: Path, where: str) -> tuple[np.ndarray, np.ndarray | None, str, int, int]:
    cam = {k: meta[k] for k in INTRINSIC_KEYS + DIST_KEYS if k in meta}
    cam.update({k: frame[k] for k in INTRINSIC_KEYS + DIST_KEYS if k in frame})
    if "w" in cam and "h" in cam:
        w, h = int(cam["w"]), int(cam["h"])
    elif image.exists():
        with Image.open(image) as im:
            w, h = im.size
    else:
        raise InputError(f"{where}: no image size (w, h) and the image {image} is missing")
    if "fl_x" in cam:
        fx = float(cam["fl_x"])
    elif "camera_angle_x" in cam:
        fx = 0.5 * w / math.tan(0.5 * float(cam["camera_angle_x"]))
    else:
        raise InputError(f"{where}: no focal length (fl_x or camera_angle_x)")
    if "fl_y" in cam:
        fy = float(cam["fl_y"])
    elif "camera_angle_y" in cam and "fl_x" not in cam:
        fy = 0.5 * h / math.tan(0.5 * float(cam["camera_angle_y"]))
    else:
        fy = fx
    cx = float(cam.get("cx", w / 2.0)) - 0.5
    cy = float(cam.get("cy", h / 2.0)) - 0.5
    check_intrinsics(fx, fy, cx, cy, w, h, where)
    model = str(cam.get("camera_model", "OPENCV")).upper()
    if model == "OPENCV_FISHEYE":
        dist = np.array([cam.get(k, 0.0) for k in ("k1", "k2", "k3", "k4")], dtype=np.float64)
        dist_model = "fisheye"
    elif model in ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
        k = {key: float(cam.get(key, 0.0)) for key in DIST_KEYS}
        if k["k4"] != 0.0:
            raise InputError(f"{where}: k4 is only supported with camera_model OPENCV_FISHEYE")
        dist = np.array([k["k1"], k["k2"], k["p1"], k["p2"], k["k3"]], dtype=np.float64)
        dist_model = "opencv"
    else:
        raise InputError(f"{where}: unsupported camera_model {model!r}")
    if not np.all(np.isfinite(dist)):
        raise InputError(f"{where}: distortion coefficients contain NaN or inf")
    return intrinsics_matrix(fx, fy, cx, cy), (dist if np.any(dist != 0) else None), dist_model, w, h


def read_transforms(folder: Path, options: dict) -> RawScene:
    files = transforms_files(folder)
    if not files:
        raise InputError(f"{folder}: no transforms.json or transforms_*.json")
    frames: list[RawFrame] = []
    missing: list[str] = []
    eval_names: set[str] = set()
    for tf in files:
        try:
            meta = json.loads(tf.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{tf}: not valid JSON ({exc})") from None
        if not isinstance(meta.get("frames"), list) or not meta["frames"]:
            raise InputError(f"{tf}: 'frames' must be a non-empty list")
        for idx, fr in enumerate(meta["frames"]):
            where = f"{tf} frame {idx} ({fr.get('file_path', '?')})"
            if "file_path" not in fr or "transform_matrix" not in fr:
                raise InputError(f"{where}: needs 'file_path' and 'transform_matrix'")
            image = _resolve_image(tf.parent, fr["file_path"])
            c2w = check_pose(fr["transform_matrix"], where)
            if not image.exists():
                missing.append(str(image))
                continue
            K, dist, dist_model, w, h = _camera(meta, fr, image, where)
            mask = None
            if "mask_path" in fr:
                mask = _resolve_image(tf.parent, fr["mask_path"])
                if not mask.exists():
                    raise InputError(f"{where}: mask {mask} does not exist")
            name = image.stem
            if tf.stem in ("transforms_test", "transforms_val"):
                name = f"{tf.stem[11:]}_{name}"
                if tf.stem == "transforms_test":
                    eval_names.add(name)
            frames.append(
                RawFrame(
                    name=name,
                    image=image,
                    width=w,
                    height=h,
                    K=K,
                    c2w=opengl_to_opencv(c2w),
                    dist=dist,
                    dist_model=dist_model,
                    mask=mask,
                    mask_from_alpha=mask is None,
                )
            )
    frames.sort(key=lambda f: natural_key(f.name))
    return RawScene(format="transforms", source=folder, frames=frames, missing=missing, eval_names=eval_names)
