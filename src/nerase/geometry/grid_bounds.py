"""Where and how fine the occupancy grid is: the mask-box frusta's hull bounds, the pixel footprint, the grid shape.

The bounds are the intersection of the frusta through the masks' 2D bounding boxes (a linear
programme; frames whose box disagrees with the others are dropped by a robust L1 first phase), and
the resolution about half a pixel's footprint at the object, within fixed vertex limits, so nothing
is hard-coded to a scene size. Everything is in the scene's normalized coordinates.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from nerase.camera import NEAR, in_image, project_points
from nerase.geometry.sources import MaskSource, mask_getter
from nerase.io import InputError
from nerase.scene import Scene

log = logging.getLogger("nerase.geometry")

#: Automatic resolution: voxel edge = VOXEL_PER_PIXEL x the pixel footprint at the object, with at
#: least MIN_ALONG vertices along the longest side, at most MAX_ALONG along any side and MAX_VERTICES.
VOXEL_PER_PIXEL, MIN_ALONG, MAX_ALONG, MAX_VERTICES = 0.5, 48, 320, 3_000_000
#: Automatic bounds: the frusta of the mask boxes are widened by BOX_SLACK_PX pixels.
BOX_SLACK_PX = 1.0
#: Half-size of the cube (normalized units) bounds are clipped to; the normalization maps the
#: scene content into [-1, 1]^3.
SCENE_LIMIT = 1.5


def _frame_constraints(fr, m: np.ndarray, slack_px: float) -> np.ndarray | None:
    """Half-spaces ``a . x <= b`` (rows ``[a, b]``, unit ``a``) of the frustum through the mask's box.

    Sides where the mask touches the image border are left open (the object may continue beyond
    the image); frames with an empty or image-filling mask give None.
    """
    rows = np.flatnonzero(m.any(axis=1))
    cols = np.flatnonzero(m.any(axis=0))
    if rows.size == 0:
        return None
    x0, x1, y0, y1 = cols[0], cols[-1], rows[0], rows[-1]
    k = fr.K
    fx, s, cx, fy, cy = k[0, 0], k[0, 1], k[0, 2], k[1, 1], k[1, 2]
    g = []  # camera-frame vectors with g . p >= 0 for points p inside
    if x0 > 0:
        g.append([fx, s, cx - (x0 - 0.5 - slack_px)])
    if x1 < fr.width - 1:
        g.append([-fx, -s, (x1 + 0.5 + slack_px) - cx])
    if y0 > 0:
        g.append([0.0, fy, cy - (y0 - 0.5 - slack_px)])
    if y1 < fr.height - 1:
        g.append([0.0, -fy, (y1 + 0.5 + slack_px) - cy])
    if not g:
        return None
    g.append([0.0, 0.0, 1.0])  # in front
    rot, c = fr.c2w[:3, :3], fr.c2w[:3, 3]
    g = np.asarray(g, dtype=np.float64)
    a = g @ rot.T  # g . R^T (x - c) >= 0  <=>  (R g) . x >= (R g) . c
    b = a @ c
    norm = np.linalg.norm(a, axis=1, keepdims=True)
    # as a . x <= b: -(R g) . x <= -(R g) . c
    return np.concatenate([-a / norm, (-b / norm[:, 0])[:, None]], axis=1)


@dataclass
class HullBounds:
    """The axis-aligned box of the mask-box frusta intersection, with the frames it used."""

    lo: np.ndarray
    hi: np.ndarray
    used: list[int]
    dropped: list[int]


def hull_bounds(
    scene: Scene,
    masks: MaskSource,
    frames: Sequence[int] | None = None,
    slack_px: float = BOX_SLACK_PX,
    limit: float = SCENE_LIMIT,
) -> HullBounds | None:
    """Bounds of the region inside every frame's mask box (normalized coordinates).

    A first, robust phase minimises the summed violation of each frame's frustum (one slack per
    frame, L1): frames needing a positive slack disagree with the consensus and are dropped. Then
    six linear programmes give the extreme coordinates of the remaining intersection, clipped to
    ``[-limit, limit]^3``. Returns None when no frame constrains the object (all masks empty).
    """
    get = mask_getter(scene, masks)
    frames = list(range(len(scene))) if frames is None else list(frames)
    blocks, owners = [], []
    for i in frames:
        m = get(i)
        if m is None:
            continue
        c = _frame_constraints(scene.frames[i], m, slack_px)
        if c is not None:
            blocks.append(c)
            owners.append(i)
    if not blocks:
        return None
    nf = len(blocks)
    a = np.concatenate([b[:, :3] for b in blocks])
    b = np.concatenate([b[:, 3] for b in blocks])
    frame_of = np.concatenate([np.full(len(bl), j) for j, bl in enumerate(blocks)])
    slack = np.zeros((len(b), nf))
    slack[np.arange(len(b)), frame_of] = -1.0
    res = linprog(
        np.concatenate([np.zeros(3), np.ones(nf)]),
        A_ub=np.concatenate([a, slack], axis=1),
        b_ub=b,
        bounds=[(-limit, limit)] * 3 + [(0, None)] * nf,
        method="highs",
    )
    if res.status != 0:
        raise InputError(f"{scene.root}: the mask-box frusta could not be intersected ({res.message})")
    bad = res.x[3:] > 1e-7
    keep = ~bad[frame_of]
    lo, hi = np.empty(3), np.empty(3)
    for ax in range(3):
        for sign, target in ((1.0, lo), (-1.0, hi)):
            cost = np.zeros(3)
            cost[ax] = sign
            r = linprog(cost, A_ub=a[keep], b_ub=b[keep] + 1e-9, bounds=[(-limit, limit)] * 3, method="highs")
            target[ax] = r.x[ax] if r.status == 0 else -sign * limit
    dropped = [owners[j] for j in np.flatnonzero(bad)]
    if dropped:
        log.info("hull bounds: %d of %d frames disagree with the others' mask boxes: %s", len(dropped), nf,
                 [scene.frames[i].name for i in dropped])
    return HullBounds(lo, hi, [owners[j] for j in np.flatnonzero(~bad)], dropped)


def pixel_footprint(scene: Scene, frames: Sequence[int], center: np.ndarray) -> float:
    """Median size (normalized units) of one pixel at ``center`` over the frames that see it."""
    sizes = []
    for i in frames:
        fr = scene.frames[i]
        uv, z = project_points(center[None], fr.K, fr.c2w)
        if z[0] > NEAR and in_image(uv, fr.width, fr.height)[0]:
            sizes.append(z[0] / np.sqrt(fr.K[0, 0] * fr.K[1, 1]))
    return float(np.median(sizes)) if sizes else 0.0


def grid_shape(lo: np.ndarray, hi: np.ndarray, voxel: float | None, resolution: int | None,
               footprint: float = 0.0) -> tuple[float, tuple[int, int, int]]:
    """The voxel edge and vertex counts for the box ``[lo, hi]``.

    ``resolution`` fixes the number of vertices along the longest side; otherwise ``voxel`` (or
    VOXEL_PER_PIXEL x ``footprint``) is used within the MIN_ALONG / MAX_ALONG / MAX_VERTICES limits.
    """
    size = np.maximum(hi - lo, 1e-12)
    longest = float(size.max())
    if resolution is not None:
        if resolution < 2:
            raise ValueError(f"resolution must be >= 2 vertices along the longest side, got {resolution}")
        edge = longest / (resolution - 1)
    else:
        edge = voxel if voxel is not None else VOXEL_PER_PIXEL * footprint
        edge = min(edge, longest / (MIN_ALONG - 1)) if edge > 0 else longest / (MIN_ALONG - 1)
        edge = max(edge, longest / (MAX_ALONG - 1), float(np.prod(size) / MAX_VERTICES) ** (1.0 / 3.0))
    shape = tuple(int(n) for n in np.ceil(size / edge - 1e-9).astype(int) + 1)
    return edge, shape  # type: ignore[return-value]
