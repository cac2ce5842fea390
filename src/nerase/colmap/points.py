"""The 3D points of a COLMAP model a capture ships, with their observations (which photo saw each).

:func:`read_model_points` reads either

* a **full model** (``cameras``, ``images`` and ``points3D``, text or binary, via pycolmap): every
  observation names its image and carries the keypoint's pixel in the undistorted photo (COLMAP's
  ``xy`` undistorted by its camera, then minus 0.5 for OpenCV's pixel centres), and the images'
  camera centres let the model be aligned to a scene whose
  world differs by a similarity (nerfstudio's exports rotate and scale COLMAP's world); or
* a bare ``points3D.txt`` (LLFF captures ship the model's points without its ``images`` file, as the
  SPIn-NeRF statue does): observations are image ids without keypoints. COLMAP numbers the images
  1, 2, ... in the order its feature extractor read them, sorted by name, which is the order LLFF's
  ``poses_bounds.npy`` rows follow. The numbering is an assumption: the depth step uses it only
  when the scene holds every photo of the capture's image folder, and checks that the points
  project in front of and inside the photos said to see them, which catches a numbering that
  belongs to other photos but not, in a forward-facing capture where every photo sees almost
  every point, one shifted by a photo or two (a full model has no such doubt).

Coordinates are the model's world, float64.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nerase.io import InputError

__all__ = ["ModelPoints", "find_model_points", "frame_name", "model_folder", "read_model_points", "read_points_txt"]


@dataclass
class ModelPoints:
    """A model's points and observations.

    ``xyz`` [P, 3] and ``error`` [P] (mean reprojection error, pixels); one row per observation:
    ``obs_point`` [O] (index into ``xyz``), ``obs_image`` [O] (the image's name, without folder or
    extension, like a scene frame's; or ``#ID`` for a bare points file), ``obs_uv`` [O, 2] (the
    keypoint, OpenCV pixels at ``image_size``; NaN for a bare points file). ``image_size`` and
    ``centres`` (camera centre, model world) per image name: full models only.
    """

    source: Path
    xyz: np.ndarray
    error: np.ndarray
    obs_point: np.ndarray
    obs_image: np.ndarray
    obs_uv: np.ndarray
    image_size: dict[str, tuple[int, int]] = field(default_factory=dict)
    centres: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def named(self) -> bool:
        """Whether the observations name their images (a full model) or give COLMAP's ids."""
        return bool(self.centres)

    def track_lengths(self) -> np.ndarray:
        return np.bincount(self.obs_point, minlength=len(self.xyz))


def frame_name(image_name: str) -> str:
    """The scene frame name of a COLMAP image name: without extension, sub-folders joined by ``_``."""
    return Path(image_name).with_suffix("").as_posix().replace("/", "_")


def model_folder(folder: str | Path, files: tuple[str, ...] = ("cameras", "images")) -> Path | None:
    """The first of ``sparse/0``, ``sparse`` and ``folder`` holding each of ``files`` (text or binary)."""
    folder = Path(folder)
    for cand in (folder / "sparse" / "0", folder / "sparse", folder):
        if all(any((cand / f"{n}.{e}").is_file() for e in ("txt", "bin")) for n in files):
            return cand
    return None


def find_model_points(folder: str | Path) -> Path | None:
    """The model of a capture folder: a full model (cameras, images, points3D) in ``sparse/0``,
    ``sparse`` or the folder, else a ``points3D.txt`` in the folder, ``sparse/0`` or ``sparse``;
    None when there is neither."""
    folder = Path(folder)
    full = model_folder(folder, ("cameras", "images", "points3D"))
    if full is not None:
        return full
    for txt in (folder / "points3D.txt", folder / "sparse" / "0" / "points3D.txt", folder / "sparse" / "points3D.txt"):
        if txt.is_file():
            return txt
    return None


def read_model_points(path: str | Path) -> ModelPoints:
    """The points and observations of a full model folder or a bare ``points3D.txt`` (module docstring)."""
    path = Path(path)
    if path.is_file():
        if path.suffix != ".txt":
            raise InputError(f"{path}: a bare points file must be COLMAP's text points3D.txt; give the binary model's "
                             "folder (cameras, images and points3D) instead")
        return read_points_txt(path)
    if not path.is_dir():
        raise InputError(f"{path}: no COLMAP model there (a model folder or a points3D.txt)")
    import pycolmap

    try:
        rec = pycolmap.Reconstruction(str(path))
    except Exception as exc:  # pycolmap raises ValueError/RuntimeError with a C++ check message
        raise InputError(
            f"{path}: not a readable COLMAP model ({exc}); the model's points need its cameras, images and points3D files"
        ) from None
    xyz, err, op, oi, refs = [], [], [], [], []
    names = {i: frame_name(rec.image(i).name) for i in rec.reg_image_ids()}
    keypoints = {i: _undistorted_keypoints(rec, i) for i in names}
    for n, pid in enumerate(sorted(rec.points3D)):  # by id: the same order every run
        p = rec.points3D[pid]
        xyz.append(p.xyz)
        err.append(p.error)
        for el in p.track.elements:
            if el.image_id not in names:
                continue
            op.append(n)
            oi.append(names[el.image_id])
            refs.append((el.image_id, el.point2D_idx))
    if not xyz:
        raise InputError(f"{path}: the COLMAP model has no 3D points")
    uv = [keypoints[i][k] for i, k in refs]
    sizes, centres = {}, {}
    for i, name in names.items():
        im = rec.image(i)
        cam = rec.camera(im.camera_id)
        sizes[name] = (int(cam.width), int(cam.height))
        centres[name] = np.asarray(im.projection_center(), np.float64)
    return ModelPoints(path, np.asarray(xyz, np.float64).reshape(-1, 3), np.asarray(err, np.float64),
                       np.asarray(op, np.int64), np.asarray(oi, dtype=object),
                       np.asarray(uv, np.float64).reshape(-1, 2), sizes, centres)


def _undistorted_keypoints(rec, image_id: int) -> np.ndarray:
    """The image's keypoints [K, 2] as OpenCV pixels of its UNDISTORTED photo (the importer
    undistorts a photo keeping its pinhole K): COLMAP's ``xy`` are in the distorted photo, with
    pixel centres at +0.5."""
    im = rec.image(image_id)
    xy = np.array([p.xy for p in im.points2D], np.float64).reshape(-1, 2)
    if not len(xy):
        return xy
    cam = rec.camera(im.camera_id)
    xn = np.asarray(cam.cam_from_img(xy), np.float64).reshape(-1, 2)  # normalized, undistorted
    K = np.asarray(cam.calibration_matrix(), np.float64)
    return np.stack([K[0, 0] * xn[:, 0] + K[0, 1] * xn[:, 1] + K[0, 2], K[1, 1] * xn[:, 1] + K[1, 2]], axis=1) - 0.5


def read_points_txt(path: str | Path) -> ModelPoints:
    """A bare ``points3D.txt``: its points and their observations as ``#IMAGE_ID`` (no keypoints)."""
    path = Path(path)
    xyz, err, op, oi = [], [], [], []
    for k, line in enumerate(path.read_text().splitlines()):
        if not line.strip() or line.startswith("#"):
            continue
        v = line.split()
        try:
            xyz.append([float(x) for x in v[1:4]])
            err.append(float(v[7]))
            track = [int(x) for x in v[8:]]
        except (ValueError, IndexError):
            raise InputError(f"{path} line {k + 1}: not a COLMAP points3D.txt line (ID X Y Z R G B ERROR TRACK[])") from None
        if len(track) % 2:
            raise InputError(f"{path} line {k + 1}: the track must be (IMAGE_ID, POINT2D_IDX) pairs")
        n = len(xyz) - 1
        op.extend([n] * (len(track) // 2))
        oi.extend(f"#{i}" for i in track[0::2])
    if not xyz:
        raise InputError(f"{path}: the COLMAP points file has no points")
    return ModelPoints(path, np.asarray(xyz, np.float64), np.asarray(err, np.float64), np.asarray(op, np.int64),
                       np.asarray(oi, dtype=object), np.full((len(op), 2), np.nan))
