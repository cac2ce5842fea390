"""Rendering a trained field from any camera: RGB, depth (z-depth and ray distance), opacity.

``boxes`` enables NeRaser's skip rendering (section 3.5): each ray's near bound moves past the
oriented boxes it crosses (see ``nerase.rays.skip_box_near``), so what lies behind the object is
rendered instead of the object. Rays are processed in chunks, so memory stays bounded.
"""

from __future__ import annotations

import functools

import numpy as np

from nerase.camera import FAR_T, NEAR_T, camera_rays
from nerase.field.grid import VoxelField, checkpoint_bounds, load_checkpoint
from nerase.field.poses import corrected_c2w
from nerase.field.rig import rig_camera
from nerase.rays import skip_box_near
from nerase.scene import Scene


def render_camera(
    fld: VoxelField,
    K: np.ndarray,
    c2w: np.ndarray,
    width: int,
    height: int,
    near: float = NEAR_T,
    far: float = FAR_T,
    boxes: list | None = None,
    chunk: int = 1 << 16,
    pixels: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Render one pinhole camera (normalized world). Returns ``rgb`` [H,W,3] in [0,1],
    ``depth`` z-depth and ``ray_depth`` expected termination distance (normalized units,
    sum of weights times distance, so it shrinks where opacity is low), ``acc`` [H,W].
    ``pixels`` (bool [H,W]) renders only those pixels; the others are 0."""
    o, d, zs = camera_rays(K, c2w, width, height)
    sel = None
    if pixels is not None:
        sel = np.flatnonzero(np.asarray(pixels, bool).reshape(-1))
        o, d, zs = o[sel], d[sel], zs[sel]
    n = np.full(len(o), near, np.float32)
    f = np.full(len(o), far, np.float32)
    if boxes and len(o):
        n = skip_box_near(n, f, o, d, boxes)
    if len(o):
        out = fld.render(o, d, n, f, chunk=chunk)
    else:
        out = {"rgb": np.zeros((0, 3), np.float32), "depth": np.zeros(0, np.float32), "acc": np.zeros(0, np.float32)}
    res = {"rgb": np.clip(out["rgb"], 0.0, 1.0), "depth": out["depth"] * zs, "ray_depth": out["depth"], "acc": out["acc"]}
    if sel is None:
        return {k: v.reshape((height, width) + v.shape[1:]) for k, v in res.items()}
    full = {}
    for k, v in res.items():
        a = np.zeros((height * width,) + v.shape[1:], np.float32)
        a[sel] = v
        full[k] = a.reshape((height, width) + v.shape[1:])
    return full


#: A rendered pixel's depth is taken as a surface's where its opacity reaches this.
OPAQUE = 0.5


def opaque_depth(fld: VoxelField, scene: Scene, i: int, near: float, far: float,
                 corrections: dict | None = None, rig: dict | None = None) -> np.ndarray:
    """Frame ``i``'s normalized z-depth rendered by ``fld`` between ``near`` and ``far`` (a
    checkpoint's ray bounds), 0 where the opacity is below :data:`OPAQUE`: the field's depth of
    every pixel, for steps that need depth where the capture has none (``corrections``, ``rig``:
    :func:`render_view`'s)."""
    out = render_view(fld, scene, i, near, far, corrections=corrections, rig=rig)
    return np.where(out["acc"] >= OPAQUE, out["depth"], 0.0).astype(np.float32)


def learned_cameras(extra: dict) -> dict:
    """The keywords of :func:`render_view` (and :func:`opaque_depth`) that render a checkpoint's
    views where its field saw the photos: its ``pose_corrections`` and ``rig_offset`` (None where
    training learned none)."""
    return {"corrections": extra.get("pose_corrections"), "rig": extra.get("rig_offset")}


def field_depth(scene: Scene, checkpoint, threads: int | None = None):
    """``depth_fn(i)``: frame ``i``'s normalized z-depth rendered by the stage-one field saved at
    ``checkpoint`` (:func:`opaque_depth`, between the ray bounds it was trained with; 0 where its
    opacity is low), each frame rendered once (cached)."""
    fld, extra = load_checkpoint(checkpoint, threads=threads)
    near, far = checkpoint_bounds(extra)

    @functools.cache
    def depth_fn(i: int) -> np.ndarray:
        return opaque_depth(fld, scene, i, near, far, **learned_cameras(extra))

    return depth_fn


def render_view(fld: VoxelField, scene: Scene, i: int, near: float = NEAR_T, far: float = FAR_T, boxes=None,
                pixels=None, corrections: dict | None = None, rig: dict | None = None) -> dict:
    """Render frame ``i`` of ``scene`` with its own camera (only ``pixels``, when given).
    ``rig``: a checkpoint's ``rig_offset`` (the colour camera's offset from the given poses, every
    frame's, :mod:`nerase.field.rig`), applied first; ``corrections``: its ``pose_corrections``
    (frame name -> the correction training learned, :mod:`nerase.field.poses`); a frame listed
    there is rendered from its corrected pose, where the field saw its photo."""
    f = scene.frames[i]
    K, c2w = rig_camera(f.K, f.c2w, rig)
    if corrections and f.name in corrections:
        c2w = corrected_c2w(c2w, corrections[f.name])
    return render_camera(fld, K, c2w, f.width, f.height, near, far, boxes, pixels=pixels)
