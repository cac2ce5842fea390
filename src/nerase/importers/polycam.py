"""Polycam raw exports (a folder or a .zip), the capture app of the NeRaser paper.

Layout: ``keyframes/images/TS.jpg``, ``keyframes/cameras/TS.json`` (fx, fy, cx, cy, width,
height and the camera-to-world rows ``t_00 .. t_23`` with ARKit's OpenGL camera axes), optional
``keyframes/depth/TS.png`` (16-bit millimetres, LiDAR resolution, e.g. 256x192) and
``keyframes/confidence/TS.png`` (0 low, 1 medium, 2 high). ``corrected_images`` and
``corrected_cameras`` (Polycam's refined poses) are used when present. Depth of lower confidence
than ``depth.min_confidence`` is dropped. A zip is checked for unsafe member paths (absolute,
``..``, links) before anything is extracted.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import stat
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path, PurePosixPath

import numpy as np

from nerase.importers.checks import check_intrinsics, check_pose
from nerase.importers.common import intrinsics_matrix, opengl_to_opencv
from nerase.io import IMAGE_EXTENSIONS, InputError, natural_key
from nerase.scene import RawFrame, RawScene


def check_zip_members(path: Path) -> list[zipfile.ZipInfo]:
    """Raise InputError listing every member whose path would escape the extraction folder."""
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise InputError(f"{path}: not a valid zip file ({exc})") from None
    with zf:
        bad = []
        for info in zf.infolist():
            p = PurePosixPath(info.filename.replace("\\", "/"))
            mode = info.external_attr >> 16
            if p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]) or stat.S_ISLNK(mode):
                bad.append(info.filename)
        if bad:
            raise InputError(f"{path}: unsafe paths in zip (absolute, '..' or links): {', '.join(bad)}")
        return zf.infolist()


@contextlib.contextmanager
def opened_capture(path: Path, scratch: Path | None = None) -> Iterator[Path]:
    """Yield the folder holding ``keyframes/``: ``path`` itself or the safely extracted zip."""
    if path.is_dir():
        yield find_root(path)
        return
    check_zip_members(path)
    tmp = Path(tempfile.mkdtemp(prefix=".polycam-", dir=scratch))
    try:
        with zipfile.ZipFile(path) as zf:
            zf.extractall(tmp)
        yield find_root(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def find_root(folder: Path) -> Path:
    if (folder / "keyframes").is_dir():
        return folder
    subs = [p for p in folder.iterdir() if p.is_dir() and (p / "keyframes").is_dir()]
    if len(subs) == 1:
        return subs[0]
    raise InputError(f"{folder}: no keyframes/ folder (Polycam raw export)")


def read_polycam(root: Path, options: dict) -> RawScene:
    kf = root / "keyframes"
    use_corrected = options.get("polycam_corrected", True) and (kf / "corrected_cameras").is_dir()
    cam_dir = kf / ("corrected_cameras" if use_corrected else "cameras")
    img_dir = kf / ("corrected_images" if use_corrected and (kf / "corrected_images").is_dir() else "images")
    cam_files = sorted(cam_dir.glob("*.json"), key=lambda p: natural_key(p.name))
    if not cam_files:
        raise InputError(f"{cam_dir}: no camera files")
    depth_cfg = options.get("depth", {}) or {}
    frames, missing = [], []
    for cf in cam_files:
        try:
            cam = json.loads(cf.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{cf}: not valid JSON ({exc})") from None
        keys = [f"t_{r}{c}" for r in range(3) for c in range(4)]
        need = ["fx", "fy", "cx", "cy", "width", "height", *keys]
        lacking = [k for k in need if k not in cam]
        if lacking:
            raise InputError(f"{cf}: missing fields {', '.join(lacking)}")
        c2w = check_pose(np.array([cam[k] for k in keys], dtype=np.float64).reshape(3, 4), str(cf))
        fx, fy, cx, cy = (float(cam[k]) for k in ("fx", "fy", "cx", "cy"))
        w, h = int(cam["width"]), int(cam["height"])
        check_intrinsics(fx, fy, cx, cy, w, h, str(cf))
        image = next((img_dir / f"{cf.stem}{e}" for e in IMAGE_EXTENSIONS if (img_dir / f"{cf.stem}{e}").is_file()), None)
        if image is None:
            missing.append(str(img_dir / f"{cf.stem}.jpg"))
            continue
        depth = kf / "depth" / f"{cf.stem}.png"
        conf = kf / "confidence" / f"{cf.stem}.png"
        frames.append(
            RawFrame(
                name=cf.stem,
                image=image,
                width=w,
                height=h,
                K=intrinsics_matrix(fx, fy, cx, cy),
                c2w=opengl_to_opencv(c2w),
                depth=depth if depth.is_file() else None,
                depth_scale=float(depth_cfg.get("scale", 1e-3)),
                depth_shift=int(depth_cfg.get("shift", 0)),
                confidence=conf if conf.is_file() else None,
            )
        )
    return RawScene(format="polycam", source=root, frames=frames, missing=missing)
