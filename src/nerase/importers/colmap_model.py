"""A COLMAP sparse model (text or binary) with its image folder.

The model folder is ``sparse/0``, ``sparse`` or the scene folder itself (whichever holds
``cameras`` and ``images`` files); images are in ``images/``; masks, when present, in
``masks/`` named like the image (``NAME.png`` or COLMAP's ``NAME.jpg.png``). The model's sparse
points outline the content for normalization.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nerase.colmap.points import frame_name, model_folder
from nerase.importers.checks import check_intrinsics, check_pose
from nerase.importers.common import find_mask
from nerase.io import InputError, natural_key
from nerase.scene import RawFrame, RawScene


def find_model_dir(folder: Path) -> Path | None:
    """The model folder (cameras + images files) of a COLMAP capture, or None."""
    return model_folder(folder)


def read_colmap(folder: Path, options: dict, model_dir: Path | None = None, image_dir: Path | None = None) -> RawScene:
    # pycolmap loads slowly and the workflow imports this package to detect formats: lazily
    import pycolmap

    from nerase.colmap.model import reconstruction_to_cameras

    model_dir = model_dir or find_model_dir(folder)
    if model_dir is None:
        raise InputError(f"{folder}: no COLMAP model (cameras + images files in sparse/0, sparse or the folder)")
    image_dir = image_dir or (folder / options.get("image_folder", "images"))
    if not image_dir.is_dir():
        raise InputError(f"{image_dir}: image folder of the COLMAP scene {folder} does not exist")
    cams = reconstruction_to_cameras(model_dir)
    if not cams:
        raise InputError(f"{model_dir}: the COLMAP model has no registered images")
    mask_dirs = [folder / options.get("mask_folder", "masks")]
    frames, missing = [], []
    for cam in cams:
        where = f"{model_dir} image {cam['name']}"
        image = image_dir / cam["name"]
        if not image.is_file():
            missing.append(str(image))
            continue
        K = np.asarray(cam["K"], dtype=np.float64)
        check_intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], cam["width"], cam["height"], where)
        dist = np.asarray(cam["dist"], dtype=np.float64)
        stem = Path(cam["name"]).stem
        frames.append(
            RawFrame(
                name=frame_name(cam["name"]),
                image=image,
                width=int(cam["width"]),
                height=int(cam["height"]),
                K=K,
                c2w=check_pose(cam["c2w"], where),
                dist=dist if np.any(dist != 0) else None,
                mask=find_mask(stem, mask_dirs),
            )
        )
    frames.sort(key=lambda f: natural_key(f.name))
    rec = pycolmap.Reconstruction(str(model_dir))
    pts = np.array([p.xyz for p in rec.points3D.values()], dtype=np.float64).reshape(-1, 3)
    return RawScene(
        format="colmap", source=folder, frames=frames, missing=missing, content_points=pts if len(pts) else None
    )
