"""Propagating the object's mask by optical flow (no depth): warped twice, refined by GrabCut.

Frames are visited outwards from the prompt frame (forwards to the end, then backwards to the
start). Optical flow (``cv2.DISOpticalFlow``) between each frame and its already masked neighbour
moves the neighbour's mask twice (:func:`warp_mask`): densely (follows faces turning into view) and
by one RANSAC affine motion fitted to the flow inside the mask (keeps thin parts attached where the
flow is poor). Where both agree is sure foreground, where one says so probable, plus a band around
them and, where the mask meets the image border, what came into view. GrabCut labels the probable
pixels twice, with colour models learned from the frame and with models frozen to the sure pixels
(no creeping into a similar background), and the result most unlike its surroundings is kept (see
:func:`_flow_step`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from nerase.masks.grabcut import BAND_PX
from nerase.masks.refine import refine_region, ring_contrast
from nerase.morphology import dilate, erode
from nerase.scene import Scene

#: RANSAC distance (pixels) and least inlier share of the mask's affine motion, and how much worse
#: than the flow it may match the object's grey levels.
AFFINE_PX = 2.0
AFFINE_INLIERS = 0.3
AFFINE_ERR_RATIO = 1.5
AFFINE_ERR_SLACK = 4.0
#: A refined mask may differ in area from the warped one by at most this factor.
MAX_AREA_CHANGE = 1.25
#: Band half-width (fraction of the image's larger side, at least :data:`~nerase.masks.grabcut.BAND_PX`).
FLOW_BAND_FRAC = 0.008


@dataclass
class Warp:
    """A mask moved into the next frame: by dense flow, by one affine motion, and what came into view."""

    dense: np.ndarray
    rigid: np.ndarray | None
    newly_visible: np.ndarray


def warp_mask(mask: np.ndarray, image_from: np.ndarray, image_to: np.ndarray, flow_engine=None) -> Warp:
    """Move ``mask`` from ``image_from`` to ``image_to`` with DIS optical flow, two ways.

    * dense: each pixel of ``image_to`` takes the mask value where its backward flow points
      (follows faces turning into view, but frays where the flow is poor);
    * rigid: the forward flow at the mask's interior gives point matches and a RANSAC affine
      motion (:data:`AFFINE_PX`) moves the whole mask coherently (thin parts stay attached);
      None when under :data:`AFFINE_INLIERS` of the matches fit one, or when it explains the
      object's grey levels clearly worse than the flow does (median absolute difference above
      :data:`AFFINE_ERR_RATIO` x the flow's + :data:`AFFINE_ERR_SLACK`).

    ``newly_visible`` marks the pixels of ``image_to`` that the affine motion maps outside
    ``image_from`` (what came into view; empty without it).
    """
    dis = flow_engine or cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    g_to = cv2.cvtColor(image_to, cv2.COLOR_RGB2GRAY)
    g_from = cv2.cvtColor(image_from, cv2.COLOR_RGB2GRAY)
    h, w = mask.shape
    back = dis.calc(g_to, g_from, None)
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    dense = (
        cv2.remap(
            mask.astype(np.float32),
            gx + back[..., 0],
            gy + back[..., 1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0.0,
        )
        > 0.5
    )
    rigid, newly = None, np.zeros_like(mask)
    inner = erode(mask, 2)
    if np.count_nonzero(inner) < 20:
        inner = mask
    vs, us = np.nonzero(inner)
    if len(vs) >= 12:
        if len(vs) > 4000:
            pick = np.random.default_rng(0).choice(len(vs), 4000, replace=False)
            vs, us = vs[pick], us[pick]
        fwd = dis.calc(g_from, g_to, None)
        src = np.stack([us, vs], axis=1).astype(np.float32)
        A, inl = cv2.estimateAffine2D(src, src + fwd[vs, us], method=cv2.RANSAC, ransacReprojThreshold=AFFINE_PX)
        if A is not None and inl is not None and inl.mean() >= AFFINE_INLIERS:
            # the affine motion must explain the object's look at least about as well as the flow
            to = g_to.astype(np.float32)
            p_aff = src @ A[:, :2].T + A[:, 2]
            p_flow = src + fwd[vs, us]
            val = g_from[vs, us].astype(np.float32)
            err_aff = np.median(np.abs(_sample(to, p_aff) - val))
            err_flow = np.median(np.abs(_sample(to, p_flow) - val))
            if err_aff <= AFFINE_ERR_RATIO * err_flow + AFFINE_ERR_SLACK:
                rigid = cv2.warpAffine(mask.astype(np.uint8) * 255, A, (w, h), flags=cv2.INTER_LINEAR) > 127
                seen = cv2.warpAffine(np.full((h, w), 255, np.uint8), A, (w, h), flags=cv2.INTER_NEAREST)
                newly = seen == 0
    return Warp(dense=dense, rigid=rigid, newly_visible=newly)


def _sample(image: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of a float image at [N, 2] (u, v) points (edge values outside)."""
    m = np.ascontiguousarray(pts[:, :1].reshape(-1, 1, 1).astype(np.float32))
    n = np.ascontiguousarray(pts[:, 1:].reshape(-1, 1, 1).astype(np.float32))
    return cv2.remap(image, m, n, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1)


def _strip_width(new: np.ndarray) -> int:
    """How far (pixels) the newly visible strip reaches in from the image border."""
    vs, us = np.nonzero(new)
    if not len(vs):
        return 0
    h, w = new.shape
    inward = np.minimum(np.minimum(us, w - 1 - us), np.minimum(vs, h - 1 - vs))
    return int(inward.max()) + 1


def _entering(warped: np.ndarray, new: np.ndarray, band: int) -> np.ndarray | None:
    """Newly visible pixels next to where the mask meets the image border: maybe more of the object."""
    edge = np.zeros_like(warped)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    touching = warped & edge
    if not touching.any() or not new.any():
        return None
    reach = min(_strip_width(new), int(0.1 * max(warped.shape))) + band
    return new & dilate(touching, reach)


def _flow_band(mask: np.ndarray) -> int:
    h, w = mask.shape
    band = max(BAND_PX, int(round(FLOW_BAND_FRAC * max(h, w))))
    size = np.sqrt(max(np.count_nonzero(mask), 1))
    return int(max(1, min(band, round(0.15 * size))))


def _flow_step(image: np.ndarray, warp: Warp, segmenter=None) -> np.ndarray:
    """Refine a warped mask into the frame's mask.

    Where the dense and the rigid warps agree is sure foreground, where only one says so
    probable. GrabCut runs twice, with colour models re-learned from the frame (follows changes
    of appearance, but can creep into a similar background) and with models frozen to the sure
    pixels (cannot creep, but can give up a part whose look changed). Of the results whose area
    is within a factor :data:`MAX_AREA_CHANGE` of the warped region's, the one most unlike its
    surroundings (:func:`~nerase.masks.refine.ring_contrast`) is kept; with none, the
    warped region itself.
    """
    if warp.rigid is None:
        region, core = warp.dense, None
    else:
        region, core = warp.dense | warp.rigid, warp.dense & warp.rigid
    band = _flow_band(region)
    entering = _entering(region, warp.newly_visible, band)
    if segmenter is not None:
        return refine_region(image, region, band, unsure=entering, core=core, segmenter=segmenter)
    results = [refine_region(image, region, band, unsure=entering, core=core, frozen=f) for f in (False, True)]
    area = max(np.count_nonzero(region), 1)
    results = [m for m in results if 1.0 / MAX_AREA_CHANGE <= np.count_nonzero(m) / area <= MAX_AREA_CHANGE]
    if not results:
        return region
    return max(results, key=lambda m: ring_contrast(image, m))


def propagate_by_flow(scene: Scene, first_index: int, first_mask: np.ndarray, segmenter=None) -> list[np.ndarray]:
    """Every frame's mask, from ``first_mask`` in frame ``first_index`` (returned as is for it), by flow."""
    n = len(scene)
    masks: list[np.ndarray | None] = [None] * n
    masks[first_index] = first_mask
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    for order in (range(first_index + 1, n), range(first_index - 1, -1, -1)):
        prev_i = first_index
        prev_img = scene.image(first_index)
        for i in order:
            img = scene.image(i)
            prev = masks[prev_i]
            if prev.any() and img.shape == prev_img.shape:
                masks[i] = _flow_step(img, warp_mask(prev, prev_img, img, dis), segmenter=segmenter)
            else:
                masks[i] = np.zeros(img.shape[:2], bool)
            prev_i, prev_img = i, img
    return masks
