"""The normalized scene: the one format every capture format is imported into.

Layout of ``results/{scene}/scene/``::

    cameras.json        intrinsics, poses, splits and the normalization (below)
    images/NAME.png     undistorted, downscaled 8-bit RGB
    depth/NAME.npy      optional, float32 z-depth in SOURCE-WORLD units (metres for metric
                        captures); 0 marks pixels without depth
    confidence/NAME.npy optional, float32 confidence of that depth in [0, 1] (0 where no depth;
                        absent: 1 wherever there is depth)
    masks/NAME.png      optional, uint8 object mask, 0 or 255
    segm/NAME.png       optional, uint8 label image (0 = background, k = object k)
    import_report.json  what was imported, skipped and how long it took

Conventions (one for all formats):

* camera axes are OpenCV's: x right, y down, z forward (looking direction);
* ``c2w`` is the 4x4 camera-to-world matrix in NORMALIZED world coordinates; ``c2w_world`` the
  same pose in the source's world coordinates;
* pixel coordinates have the CENTRE of the top-left pixel at (0, 0), so pixel (u, v) looks along
  ``((u - cx) / fx, (v - cy) / fy, 1)`` in camera coordinates;
* normalization is a similarity without rotation: ``x_norm = scale * (x_world - center)``; it
  maps the scene content into the box [-1, 1]^3. ``normalized_from_world`` and
  ``world_from_normalized`` hold it as 4x4 matrices; a depth in normalized units is
  ``scale * depth``.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from nerase.io import InputError, read_json

SCENE_FORMAT_VERSION = 1

CONVENTION = {
    "camera_axes": "opencv: x right, y down, z forward",
    "pose": "c2w: camera-to-world 4x4 in normalized world; c2w_world: in source world",
    "pixel": "centre of the top-left pixel at (0, 0)",
    "depth": "z-depth along the camera z axis in source-world units; 0 = no depth; "
    "multiply by normalization.scale for normalized units",
    "normalization": "x_norm = scale * (x_world - center)",
}


@dataclass
class RawFrame:
    """One frame as a format reader found it, before any pixel work.

    ``K`` uses the OpenCV pixel convention and refers to the image at ``image`` at its stored
    size (``width`` x ``height``); ``c2w`` is camera-to-world with OpenCV camera axes in the
    source world. ``dist`` holds OpenCV distortion coefficients (k1, k2, p1, p2[, k3...]) or,
    with ``dist_model == "fisheye"``, the four fisheye coefficients.
    """

    name: str
    image: Path
    width: int
    height: int
    K: np.ndarray
    c2w: np.ndarray
    dist: np.ndarray | None = None
    dist_model: str = "opencv"
    depth: Path | None = None
    depth_scale: float = 1e-3
    depth_shift: int = 0
    confidence: Path | None = None
    mask: Path | None = None
    mask_from_alpha: bool = False
    segm: Path | None = None


@dataclass
class RawScene:
    """What a format reader returns: frames plus hints for normalization."""

    format: str
    source: Path
    frames: list[RawFrame]
    missing: list[str] = field(default_factory=list)
    #: optional extra world points that outline the content (sparse SfM points, bounds)
    content_points: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    #: downscale factor already applied by the source (e.g. LLFF ``images_4``), relative to ``K``'s size
    downscale_done: float = 1.0
    #: frames the format itself marks as evaluation-only (e.g. Blender's test split)
    eval_names: set[str] = field(default_factory=set)


@dataclass
class SceneFrame:
    name: str
    width: int
    height: int
    K: np.ndarray
    c2w: np.ndarray
    c2w_world: np.ndarray
    split: str
    image: str
    depth: str | None
    mask: str | None
    segm: str | None
    confidence: str | None = None


#: Where the depth of a scene's frames comes from (:meth:`Scene.with_depth`): the capture's own
#: (``sensor``), the depth step's multi-view estimate (``estimated``) or none at all (``none``).
DEPTH_ORIGINS = ("sensor", "estimated", "none")


class Scene:
    """Read access to an imported, normalized scene folder."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        meta = read_json(self.root / "cameras.json")
        if meta.get("version") != SCENE_FORMAT_VERSION:
            raise InputError(f"{self.root / 'cameras.json'}: unsupported scene format version {meta.get('version')}")
        self.meta = meta
        norm = meta["normalization"]
        self.scale = float(norm["scale"])
        self.center = np.asarray(norm["center"], dtype=np.float64)
        self.frames = [
            SceneFrame(
                name=f["name"],
                width=int(f["width"]),
                height=int(f["height"]),
                K=np.array([[f["fx"], 0.0, f["cx"]], [0.0, f["fy"], f["cy"]], [0.0, 0.0, 1.0]]),
                c2w=np.asarray(f["c2w"], dtype=np.float64),
                c2w_world=np.asarray(f["c2w_world"], dtype=np.float64),
                split=f["split"],
                image=f["image"],
                depth=f.get("depth"),
                mask=f.get("mask"),
                segm=f.get("segm"),
                confidence=f.get("confidence"),
            )
            for f in meta["frames"]
        ]
        #: ``sensor`` (the folder's own depth, or what ``cameras.json`` says it is: an erased scene
        #: carries the depth it was erased with), ``estimated`` or ``none`` (:meth:`with_depth`)
        self.depth_origin = meta.get("depth_origin", "sensor")

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.frames]

    def subset(self, indices) -> Scene:
        """The same scene folder seen through ``indices`` (in that order) of its frames only."""
        out = copy.copy(self)
        out.frames = [self.frames[i] for i in indices]
        return out

    def indices(self, split: str) -> list[int]:
        return [i for i, f in enumerate(self.frames) if f.split == split]

    def training(self) -> Scene:
        """The training frames only (split ``train``): all that the mask, geometry, erase and
        training steps see. Held-out frames reach nothing but rendering at their cameras and the
        scoring, so a held-out view can never inform what it is scored against."""
        return self.subset(self.indices("train"))

    def image(self, i: int) -> np.ndarray:
        """uint8 HxWx3 RGB."""
        return np.asarray(Image.open(self.root / self.frames[i].image).convert("RGB"))

    def depth(self, i: int, normalized: bool = False) -> np.ndarray | None:
        """float32 HxW z-depth (source units, or normalized units); 0 where unknown."""
        rel = self.frames[i].depth
        if rel is None:
            return None
        d = np.load(self.root / rel)
        return (d * self.scale).astype(np.float32) if normalized else d

    def confidence(self, i: int) -> np.ndarray | None:
        """float32 HxW confidence in [0, 1] of frame ``i``'s depth (1 wherever there is depth when
        the depth comes without one); None without depth."""
        f = self.frames[i]
        if f.depth is None:
            return None
        if f.confidence is None:
            return (self.depth(i) > 0).astype(np.float32)
        c = np.load(self.root / f.confidence).astype(np.float32)
        return np.where(self.depth(i) > 0, np.clip(c, 0.0, 1.0), 0.0).astype(np.float32)

    def with_depth(self, origin: str, folder: str | os.PathLike | None = None) -> Scene:
        """The same scene with the depth every step is to use (one place decides it for all):

        * ``sensor``: the folder's own depth maps (the capture's), as imported;
        * ``estimated``: ``folder/depth/NAME.npy`` and ``folder/confidence/NAME.npy`` (the depth
          step's output, source-world units like the scene's own); a frame without a file there
          (held-out frames are never estimated) has no depth, and the scene's own depth is never read;
        * ``none``: no frame has depth.

        Raises:
            InputError: ``estimated`` without a readable ``folder``.
        """
        if origin not in DEPTH_ORIGINS:
            raise ValueError(f"depth origin must be one of {', '.join(DEPTH_ORIGINS)}, got {origin!r}")
        out = copy.copy(self)
        if origin == "sensor":  # the folder's own depth, whatever its origin
            return out
        out.depth_origin = origin
        if origin == "none":
            out.frames = [replace(f, depth=None, confidence=None) for f in self.frames]
            return out
        if folder is None or not os.path.isdir(folder):
            raise InputError(f"{self.root}: estimated depth needs the depth step's folder, got {folder}")
        root = Path(folder).resolve()
        frames = []
        for f in self.frames:
            d, c = root / "depth" / f"{f.name}.npy", root / "confidence" / f"{f.name}.npy"
            frames.append(replace(f, depth=str(d) if d.is_file() else None, confidence=str(c) if d.is_file() and c.is_file() else None))
        out.frames = frames
        return out

    def with_images(self, folder: str | os.PathLike | None) -> Scene:
        """The same scene whose frames with a ``folder/NAME.png`` read that image instead of their
        own (a step's corrected photos: the shadows step's relit ones); the others keep theirs.
        ``folder`` None or missing: the scene as it is."""
        out = copy.copy(self)
        if folder is None or not os.path.isdir(folder):
            return out
        root = Path(folder).resolve()
        out.frames = [replace(f, image=str(root / f"{f.name}.png")) if (root / f"{f.name}.png").is_file() else f
                      for f in self.frames]
        return out

    def mask(self, i: int) -> np.ndarray | None:
        """bool HxW object mask."""
        rel = self.frames[i].mask
        if rel is None:
            return None
        return np.asarray(Image.open(self.root / rel)) > 0

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Map normalized points (N x 3) back to source-world coordinates."""
        return np.asarray(points, dtype=np.float64) / self.scale + self.center

    def to_normalized(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.center) * self.scale


def open_scene(root: str | os.PathLike, depth: str = "sensor", depth_dir: str | os.PathLike | None = None) -> Scene:
    """``Scene(root).with_depth(depth, depth_dir)``: the scene as every step opens it."""
    return Scene(root).with_depth(depth, depth_dir)


def read_mask(path: str | os.PathLike, shape: tuple[int, int] | None = None, what: str = "mask") -> np.ndarray:
    """One mask PNG as a bool array (non-zero pixels), resized to ``shape`` (H, W) where it has
    another size (area-averaged, then thresholded at one half).

    Raises:
        InputError: the file (``what`` it is) missing or not a readable image.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InputError(f"{path}: {what} missing")
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: not a readable image")
    if shape is not None and img.shape != tuple(shape):
        return cv2.resize((img > 0).astype(np.float32), (shape[1], shape[0]), interpolation=cv2.INTER_AREA) >= 0.5
    return img > 0


def load_masks(scene: Scene, folder: str | os.PathLike, strict: bool = False) -> list[np.ndarray | None]:
    """Masks ``folder/<frame name>.png`` for every frame of ``scene`` (None where missing), at the frame's size.

    The one reader of a mask folder (the mask step's output, or a simulator's truth masks); the
    scene's own imported masks are :meth:`Scene.mask`.

    Masks of another size are resized (:func:`read_mask`). ``strict`` (masks the pipeline wrote
    itself): a missing mask or one of another size is an :class:`~nerase.io.InputError` naming the file.
    """
    out: list[np.ndarray | None] = []
    for fr in scene.frames:
        path = os.path.join(os.fspath(folder), f"{fr.name}.png")
        if not os.path.exists(path):
            if strict:
                raise InputError(f"{path}: mask missing for frame {fr.name}")
            out.append(None)
            continue
        img = read_mask(path, None if strict else (fr.height, fr.width))
        if img.shape != (fr.height, fr.width):
            raise InputError(f"{path}: mask is {img.shape[1]}x{img.shape[0]}, frame {fr.name} is {fr.width}x{fr.height}")
        out.append(img)
    return out
