"""LLFF captures: ``poses_bounds.npy`` (N x 17) with images, optionally COLMAP ``cameras.txt``.

Each row holds a 3x5 matrix ``[R | t | (H, W, f)]`` whose rotation columns are the camera's
(down, right, backwards) axes in world coordinates, then the near and far depth bounds. Rows
follow the images sorted by name. ``images_K`` folders hold the images downscaled by K; the one
matching the requested downscale is used when present. Where ``cameras.txt`` is present its
intrinsics (COLMAP convention, principal point counted from pixel corners) replace ``hwf``.
Masks are looked for in ``<image folder>/label``, ``masks`` and ``images_*/label``.
Normalization fits the cameras, the points at each camera's NEAR bound and, where the folder
holds the COLMAP model LLFF was made from (``points3D.txt``, ``sparse/0/points3D.{txt,bin}``; the
same world as ``poses_bounds.npy``), the point on each camera's axis at the MEDIAN depth of the
sparse points it sees: LLFF's near bound is the 0.1st percentile of those depths, nearer than the
object the photos centre on (the SPIn-NeRF statue: near 34, median 52 units), and its far bound
reaches the distant background, which the field's unbounded-space model handles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nerase.camera import in_image, project_points
from nerase.colmap.points import read_points_txt
from nerase.importers.checks import check_intrinsics, check_pose
from nerase.importers.common import find_mask, intrinsics_matrix
from nerase.io import InputError, list_images
from nerase.scene import RawFrame, RawScene


def _colmap_pinhole(cameras_txt: Path) -> tuple[float, float, float, float, int, int] | None:
    """(fx, fy, cx, cy, width, height) in OpenCV pixel convention from a one-camera cameras.txt."""
    rows = [ln.split() for ln in cameras_txt.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    if not rows:
        return None
    if len(rows) > 1:
        raise InputError(f"{cameras_txt}: LLFF import expects one camera, found {len(rows)}")
    r = rows[0]
    model, w, h, params = r[1], int(r[2]), int(r[3]), [float(x) for x in r[4:]]
    if model == "PINHOLE":
        fx, fy, cx, cy = params[:4]
    elif model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
        fx = fy = params[0]
        cx, cy = params[1:3]
        if model != "SIMPLE_PINHOLE" and any(abs(k) > 0 for k in params[3:]):
            raise InputError(f"{cameras_txt}: LLFF images are expected undistorted, camera has {model} distortion")
    else:
        raise InputError(f"{cameras_txt}: unsupported camera model {model} for LLFF import")
    return fx, fy, cx - 0.5, cy - 0.5, w, h


def sparse_points(folder: Path) -> np.ndarray | None:
    """The COLMAP model's 3D points (N x 3) next to an LLFF capture, or None when it has none."""
    for txt in (folder / "points3D.txt", folder / "sparse" / "0" / "points3D.txt"):
        if txt.is_file():
            try:
                return read_points_txt(txt).xyz
            except InputError as exc:
                if "has no points" in str(exc):
                    return None
                raise
    if (folder / "sparse" / "0" / "points3D.bin").is_file():
        import pycolmap

        rec = pycolmap.Reconstruction(str(folder / "sparse" / "0"))
        pts = np.array([p.xyz for p in rec.points3D.values()], dtype=np.float64).reshape(-1, 3)
        return pts if len(pts) else None
    return None


def median_point_depth(points: np.ndarray, K: np.ndarray, c2w: np.ndarray, width: int, height: int) -> float | None:
    """Median z-depth of the ``points`` a camera sees (in front, inside the image); None for none."""
    uv, z = project_points(points, K, c2w)
    ok = (z > 0) & in_image(uv, width, height)
    return float(np.median(z[ok])) if ok.any() else None


def image_dir(folder: Path, options: dict) -> Path:
    """The photos of an LLFF capture the import reads: the ``image_folder`` option, else
    ``images_N`` for ``downscale: N`` where the capture ships it, else ``images/``."""
    if options.get("image_folder"):
        return folder / options["image_folder"]
    down = int(round(float(options.get("downscale", 1))))
    return folder / f"images_{down}" if down > 1 and (folder / f"images_{down}").is_dir() else folder / "images"


def read_llff(folder: Path, options: dict) -> RawScene:
    pb_path = folder / "poses_bounds.npy"
    try:
        pb = np.load(pb_path)
    except Exception as exc:  # noqa: BLE001 - numpy raises many types for bad files
        raise InputError(f"{pb_path}: cannot read ({exc})") from None
    if pb.ndim != 2 or pb.shape[1] != 17:
        raise InputError(f"{pb_path}: expected an N x 17 array, got shape {pb.shape}")
    poses = pb[:, :15].reshape(-1, 3, 5).astype(np.float64)
    bounds = pb[:, 15:].astype(np.float64)

    down = int(round(float(options.get("downscale", 1))))
    img_dir = image_dir(folder, options)
    images = list_images(img_dir)
    if not images:
        raise InputError(f"{img_dir}: no images found for the LLFF scene {folder}")
    if len(images) != len(poses):
        raise InputError(
            f"{pb_path}: {len(poses)} poses but {len(images)} images in {img_dir}; "
            "LLFF needs one pose row per image (images sorted by name)"
        )
    if not np.all(np.isfinite(bounds)) or np.any(bounds <= 0):
        raise InputError(f"{pb_path}: near/far bounds must be finite and positive")

    cam = _colmap_pinhole(folder / "cameras.txt") if (folder / "cameras.txt").is_file() else None
    mask_dirs = [img_dir / "label", folder / "masks", *sorted(folder.glob("images_*/label"))]
    if options.get("mask_folder"):
        mask_dirs = [folder / options["mask_folder"]]

    sparse = sparse_points(folder)
    frames, content = [], []
    for i, (img, p) in enumerate(zip(images, poses, strict=False)):
        where = f"{pb_path} row {i} ({img.name})"
        r, t, hwf = p[:, :3], p[:, 3], p[:, 4]
        c2w = np.eye(4)
        c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = r[:, 1], r[:, 0], -r[:, 2], t
        c2w = check_pose(c2w, where)
        if cam is not None:
            fx, fy, cx, cy, w, h = cam
        else:
            h, w, f = int(round(hwf[0])), int(round(hwf[1])), float(hwf[2])
            fx = fy = f
            cx, cy = w / 2.0 - 0.5, h / 2.0 - 0.5
        check_intrinsics(fx, fy, cx, cy, w, h, where)
        fwd = c2w[:3, 2]
        content.append(t + bounds[i, 0] * fwd)
        if sparse is not None:
            z = median_point_depth(sparse, intrinsics_matrix(fx, fy, cx, cy), c2w, w, h)
            if z is not None:
                content.append(t + z * fwd)
        frames.append(
            RawFrame(
                name=img.stem,
                image=img,
                width=w,
                height=h,
                K=intrinsics_matrix(fx, fy, cx, cy),
                c2w=c2w,
                mask=find_mask(img.stem, mask_dirs),
            )
        )
    done = float(down) if img_dir.name == f"images_{down}" else 1.0
    return RawScene(
        format="llff", source=folder, frames=frames, content_points=np.array(content), downscale_done=done
    )
