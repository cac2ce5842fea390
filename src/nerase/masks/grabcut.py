"""GrabCut refinement of a region: its trimap, the cropped ``cv2.grabCut`` run, connectivity and holes.

A region's trimap (:func:`trimap_from_region`) makes its interior sure foreground, a band of
:data:`BAND_PX` pixels on both sides of its outline probable, everything further out sure
background; :func:`grabcut` runs OpenCV's GrabCut on a crop around the non-background part, with
colour models learned from the crop or frozen to the sure pixels. The result is then kept where it
is connected to anchor pixels (:func:`keep_connected`) and its small holes are filled
(:func:`fill_small_holes`).
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from nerase.morphology import dilate, erode

#: Width (pixels) of the "probable" band on each side of a depth region's outline.
BAND_PX = 2
#: GrabCut iterations.
GRABCUT_ITERS = 4


def trimap_from_region(region: np.ndarray, band_px: int = BAND_PX, unsure: np.ndarray | None = None) -> np.ndarray:
    """GrabCut mask (cv2.GC_*) from a region: interior sure FG, a band each side probable, outside sure BG.

    ``unsure`` marks extra pixels that are probable background (e.g. near the support plane at
    the object's foot) where they would otherwise be sure background.
    """
    tri = np.full(region.shape, cv2.GC_BGD, np.uint8)
    outer = dilate(region, band_px)
    tri[outer] = cv2.GC_PR_BGD
    if unsure is not None:
        tri[unsure & (tri == cv2.GC_BGD)] = cv2.GC_PR_BGD
    tri[region] = cv2.GC_PR_FGD
    tri[erode(region, band_px) & region] = cv2.GC_FGD
    return tri


def _crop(active: np.ndarray, margin_frac: float = 0.5, min_margin: int = 12) -> tuple[slice, slice]:
    vs, us = np.nonzero(active)
    h, w = active.shape
    v0, v1, u0, u1 = vs.min(), vs.max() + 1, us.min(), us.max() + 1
    mv = max(min_margin, int(margin_frac * (v1 - v0)))
    mu = max(min_margin, int(margin_frac * (u1 - u0)))
    return slice(max(0, v0 - mv), min(h, v1 + mv)), slice(max(0, u0 - mu), min(w, u1 + mu))


def grabcut(image: np.ndarray, trimap: np.ndarray, iters: int = GRABCUT_ITERS, frozen: bool = False) -> np.ndarray:
    """Run ``cv2.grabCut`` (mask initialisation) on a crop around the non-background part of ``trimap``.

    With ``frozen`` the colour models are learned once, the object's from the SURE foreground
    and the background's from the SURE background alone, and one graph cut with these fixed
    models labels the probable pixels (``cv2.GC_EVAL_FREEZE_MODEL``): the uncertain pixels teach
    neither model their colour, which keeps a mask handed on from frame to frame from creeping
    into a similar-looking background (or from giving up a face that turned into view).

    Returns the bool foreground. Falls back to the trimap's own foreground (sure + probable) when
    a colour model cannot be built (too few foreground or background pixels in the crop).
    """
    fg_init = (trimap == cv2.GC_FGD) | (trimap == cv2.GC_PR_FGD)
    active = trimap != cv2.GC_BGD
    unsure = (trimap == cv2.GC_PR_BGD) | (trimap == cv2.GC_PR_FGD)
    if not fg_init.any() or not unsure.any():
        return fg_init
    sv, su = _crop(active)
    sub = np.ascontiguousarray(trimap[sv, su])
    if frozen:
        fg_sample, bg_sample = sub == cv2.GC_FGD, sub == cv2.GC_BGD
    else:
        fg_sample = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
        bg_sample = ~fg_sample
    n_fg, n_bg = int(np.count_nonzero(fg_sample)), int(np.count_nonzero(bg_sample))
    if n_fg < 10 or n_bg < 10:
        if frozen:
            return grabcut(image, trimap, iters)
        return fg_init
    img = np.ascontiguousarray(image[sv, su, :3], dtype=np.uint8)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)
    if frozen:
        # learn the models from the sure pixels alone: a one-row image of them
        samples = np.ascontiguousarray(np.concatenate([img[fg_sample], img[bg_sample]])[None])
        learn = np.concatenate([np.full(n_fg, cv2.GC_FGD, np.uint8), np.full(n_bg, cv2.GC_BGD, np.uint8)])[None]
        cv2.grabCut(samples, np.ascontiguousarray(learn), None, bgd, fgd, 0, cv2.GC_INIT_WITH_MASK)
        cv2.grabCut(img, sub, None, bgd, fgd, 1, cv2.GC_EVAL_FREEZE_MODEL)
    else:
        cv2.grabCut(img, sub, None, bgd, fgd, iters, cv2.GC_INIT_WITH_MASK)
    out = np.zeros(trimap.shape, bool)
    out[sv, su] = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
    return out


def keep_connected(mask: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """The 8-connected components of ``mask`` that contain an ``anchors`` pixel."""
    if not anchors.any():
        return mask
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    keep = np.unique(lab[anchors & mask])
    keep = keep[keep > 0]
    return np.isin(lab, keep) if keep.size else np.zeros_like(mask)


def fill_small_holes(mask: np.ndarray, max_frac: float = 0.02) -> np.ndarray:
    """Fill enclosed holes smaller than ``max_frac`` of the mask's area."""
    holes = ndimage.binary_fill_holes(mask) & ~mask
    if not holes.any():
        return mask
    n, lab, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), connectivity=4)
    small = np.nonzero(stats[1:, cv2.CC_STAT_AREA] <= max_frac * mask.sum())[0] + 1
    return mask | np.isin(lab, small)
