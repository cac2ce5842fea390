"""Support points (NeRaser section 3.4): 3D samples of the surface beside the object in every frame.

They are what :func:`nerase.geometry.plane.fit_plane` fits the support plane to.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from nerase.camera import lift_depth
from nerase.geometry.sources import DepthSource, MaskSource, depth_getter, mask_getter
from nerase.io import InputError
from nerase.scene import Scene


@dataclass
class SupportPoints:
    """Support samples: ``points`` (N, 3, normalized), their frame index and pixel, and per frame the
    side region they came from."""

    points: np.ndarray
    frame: np.ndarray
    pixels: np.ndarray
    regions: dict[str, str]


def _side_regions(shape, box, band: float, min_band_px: int):
    """(side, whole region slices, near band slices) for the four sides of the box ``x0 x1 y0 y1``."""
    h, w = shape
    x0, x1, y0, y1 = box
    bw = max(min_band_px, int(round(band * (x1 - x0 + 1))))
    bh = max(min_band_px, int(round(band * (y1 - y0 + 1))))
    rows, cols = slice(y0, y1 + 1), slice(x0, x1 + 1)
    return [
        ("left", (rows, slice(0, x0)), (rows, slice(max(0, x0 - bw), x0))),
        ("right", (rows, slice(x1 + 1, w)), (rows, slice(x1 + 1, min(w, x1 + 1 + bw)))),
        ("top", (slice(0, y0), cols), (slice(max(0, y0 - bh), y0), cols)),
        ("bottom", (slice(y1 + 1, h), cols), (slice(y1 + 1, min(h, y1 + 1 + bh)), cols)),
    ]


def sample_support_points(
    scene: Scene,
    masks: MaskSource,
    depth_source: DepthSource = "sensor",
    frames: Sequence[int] | None = None,
    per_frame: int = 200,
    band: float = 0.5,
    min_band_px: int = 12,
    exclude_px: int = 2,
    min_pixels: int = 10,
    seed: int = 0,
) -> SupportPoints:
    """Sample 3D points of the support beside the object in every frame (NeRaser section 3.4).

    Per frame, the mask's 2D bounding box splits the image into nine regions; among the four side
    regions (left, right, top, bottom of the box) the one of least mean depth is taken, as the
    support in front of the object is the nearest surface beside it. ``per_frame`` pixels are drawn
    from the part of that region within ``band`` box sizes (at least ``min_band_px`` pixels) of the
    box, i.e. near the object, away from the mask (``exclude_px`` pixels), with a valid depth; they
    are back-projected to 3D. Frames whose mask is empty, or without a region holding ``min_pixels``
    usable pixels, give none.

    Args:
        depth_source: ``"sensor"`` or ``depth_fn(i) -> z-depth map`` in normalized units (0 = none),
            e.g. the stage-one NeRF's rendered depth.

    Raises:
        InputError: when no frame yields a single point.
    """
    get_mask = mask_getter(scene, masks)
    get_depth: Callable[[int], np.ndarray | None] | None = depth_getter(scene, depth_source)
    if get_depth is None:
        raise ValueError("sample_support_points needs a depth source ('sensor' or a depth function)")
    frames = list(range(len(scene))) if frames is None else list(frames)
    rng = np.random.default_rng(seed)
    kernel = np.ones((2 * exclude_px + 1, 2 * exclude_px + 1), np.uint8)
    pts, fidx, pix, regions = [], [], [], {}
    for i in frames:
        m = get_mask(i)
        if m is None or not m.any():
            continue
        d = get_depth(i)
        if d is None:
            continue
        d = np.asarray(d, dtype=np.float64)
        rows = np.flatnonzero(m.any(axis=1))
        cols = np.flatnonzero(m.any(axis=0))
        box = (cols[0], cols[-1], rows[0], rows[-1])
        near_obj = cv2.dilate(m.astype(np.uint8), kernel) > 0 if exclude_px > 0 else m
        valid = (d > 0) & np.isfinite(d) & ~near_obj
        best = None
        for side, whole, near in _side_regions(m.shape, box, band, min_band_px):
            v = valid[whole]
            if v.sum() < min_pixels or valid[near].sum() < min_pixels:
                continue
            mean = float(d[whole][v].mean())
            if best is None or mean < best[0]:
                best = (mean, side, near)
        if best is None:
            continue
        _, side, near = best
        vv, uu = np.nonzero(valid[near])
        vv, uu = vv + near[0].start, uu + near[1].start
        if vv.size > per_frame:
            pick = rng.choice(vv.size, per_frame, replace=False)
            vv, uu = vv[pick], uu[pick]
        fr = scene.frames[i]
        z = d[vv, uu]
        # not camera.lift_depth: K^-1 by np.linalg.solve gives other float bits than its (u - cx) / fx
        cam = np.linalg.solve(fr.K, np.stack([uu, vv, np.ones_like(uu)]).astype(np.float64)).T * z[:, None]
        pts.append(cam @ fr.c2w[:3, :3].T + fr.c2w[:3, 3])
        fidx.append(np.full(vv.size, i))
        pix.append(np.stack([uu, vv], axis=1))
        regions[fr.name] = side
    if not pts:
        raise InputError(f"{scene.root}: no support points: no frame has a mask with depth beside it")
    return SupportPoints(np.concatenate(pts), np.concatenate(fidx), np.concatenate(pix), regions)


#: Half edge (pixels) of the window around a clicked pixel whose depth lifts it; the window grows
#: (doubling) to CLICK_MAX_RADIUS until it holds CLICK_MIN_PIXELS valid depths (estimated depth has
#: holes, and a lone depth on a hole's edge may be an outlier).
CLICK_RADIUS, CLICK_MAX_RADIUS, CLICK_MIN_PIXELS = 2, 16, 5


def lift_clicks(scene: Scene, index: int, pixels, depth_source: DepthSource = "sensor") -> np.ndarray:
    """The 3D points (N, 3, normalized) of clicked pixels ``[[u, v], ...]`` in frame ``index``: per
    click, the coordinate-wise median of the valid depths around it lifted to 3D (a point on the
    surface at the click: within :data:`CLICK_RADIUS` pixels, widened up to :data:`CLICK_MAX_RADIUS`
    until :data:`CLICK_MIN_PIXELS` depths are found).

    Raises:
        InputError: a pixel outside the image, a frame without depth, or too little depth near a
            pixel (the message names the frame and the pixel).
    """
    fr = scene.frames[index]
    depth = depth_getter(scene, depth_source)
    z = depth(index) if depth is not None else None
    if z is None:
        raise InputError(f"frame {fr.name}: no depth to lift the clicked pixels with")
    out = []
    for u, v in np.asarray(pixels, dtype=np.float64).reshape(-1, 2):
        if not (0 <= u <= fr.width - 1 and 0 <= v <= fr.height - 1):
            raise InputError(f"frame {fr.name}: clicked pixel ({u:g}, {v:g}) is outside the {fr.width}x{fr.height} image")
        iu, iv = int(round(u)), int(round(v))
        r = CLICK_RADIUS
        while True:
            v0, u0 = max(0, iv - r), max(0, iu - r)
            win = z[v0: iv + r + 1, u0: iu + r + 1]
            ok = np.isfinite(win) & (win > 0)
            if ok.sum() >= CLICK_MIN_PIXELS or r >= CLICK_MAX_RADIUS:
                break
            r = min(2 * r, CLICK_MAX_RADIUS)
        if ok.sum() < CLICK_MIN_PIXELS:
            raise InputError(f"frame {fr.name}: too little depth within {CLICK_MAX_RADIUS} pixels of the clicked pixel "
                             f"({u:g}, {v:g}); click a textured spot of the support (the depth has holes on plain areas)")
        vv, uu = np.nonzero(ok)
        pts = lift_depth(win[vv, uu], fr.K, fr.c2w, uu + u0, vv + v0)
        out.append(np.median(pts, axis=0))
    return np.asarray(out)


def region_points(scene: Scene, index: int, pixels, masks: MaskSource | None = None,
                  depth_source: DepthSource = "sensor") -> np.ndarray:
    """The 3D points (N, 3, normalized) of the depth inside the triangle the clicked pixels
    ``[[u, v]] * 3`` span in frame ``index`` (the frame's object mask left out, when ``masks``):
    the surface a user means by three clicks on it."""
    fr = scene.frames[index]
    depth = depth_getter(scene, depth_source)
    z = depth(index) if depth is not None else None
    if z is None:
        raise InputError(f"frame {fr.name}: no depth to lift the clicked region with")
    region = np.zeros((fr.height, fr.width), np.uint8)
    cv2.fillConvexPoly(region, np.round(np.asarray(pixels, np.float64)).astype(np.int32).reshape(-1, 1, 2), 1)
    sel = (region > 0) & np.isfinite(z) & (z > 0)
    if masks is not None:
        m = mask_getter(scene, masks)(index)
        if m is not None:
            sel &= ~m
    vv, uu = np.nonzero(sel)
    return lift_depth(z[vv, uu], fr.K, fr.c2w, uu, vv)
