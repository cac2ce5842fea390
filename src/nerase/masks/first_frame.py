"""One image, one prompt, one object mask: the depth region refined by GrabCut, or GrabCut from rectangles.

With depth (z-depth in any unit, with the frame's ``K`` and ``c2w``): the prompt's
:func:`~nerase.masks.depth_region.depth_region` (the pixels continuous in depth with the clicks,
cut off the support plane they stand on), less a pedestal of another material under the clicked
part (:func:`~nerase.masks.pedestal.split_pedestal`: a statue's plinth), seeds **GrabCut** (``cv2.grabCut``,
:mod:`nerase.masks.grabcut`), which refines it in a colour model: the region's interior is sure
foreground, a band of :data:`~nerase.masks.grabcut.BAND_PX` pixels on both sides of its outline and
the pixels near the plane at its foot are "probable", everything further out is sure background.
Depth is trusted where it is clear and colour decides where it is not (edges, holes, the contact
line).

Without depth (or no depth near the click: dark, shiny, see-through objects): GrabCut from
rectangles around the clicks that grow where the result touches their sides; of the candidates,
the one whose colours differ most from a ring around it
(:func:`~nerase.masks.refine.ring_contrast`) wins. A box prompt is GrabCut's rectangle itself (and,
with depth, bounds the depth region).

Last, :func:`~nerase.masks.soft_edge.add_soft_edge` adds the outline pixels whose colour is a blend
of the object's and the background's (motion blur, anti-aliasing): removal must cover the object's
soft edge.

An optional :class:`~nerase.masks.onnx_segmenter.OnnxSegmenter` replaces GrabCut: it is given the
region found so far as its prior mask, and its foreground, kept where it is connected to the
clicks, is the result.

All functions take the scene conventions (:mod:`nerase.scene`): OpenCV camera axes, the centre of
the top-left pixel at (0, 0), z-depth with 0 = unknown.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from nerase.masks.depth import backproject
from nerase.masks.depth_region import DepthRegion, depth_region
from nerase.masks.grabcut import BAND_PX, fill_small_holes, grabcut, keep_connected, trimap_from_region
from nerase.masks.pedestal import PedestalSplit, is_floor, split_pedestal
from nerase.masks.prompt import Prompt, check_first_mask
from nerase.masks.refine import ring_contrast
from nerase.masks.soft_edge import add_soft_edge
from nerase.morphology import dilate

log = logging.getLogger("nerase.masks")

#: Without depth: the first rectangle's half size (fraction of the image's smaller side) and growth.
RECT_START = 0.08
RECT_GROWTH = 1.4
RECT_ROUNDS = 10
#: Without depth, candidates covering more of the image than this are not taken for the object.
RECT_MAX_SHARE = 0.6
#: Without depth, the rectangle search runs on a copy at most this many pixels wide or high.
SEARCH_SIZE = 320
#: Radius (pixels, at least) of the sure-foreground / sure-background disk at each click.
CLICK_RADIUS = 2


def click_disks(shape: tuple[int, int], points: np.ndarray, radius: int) -> np.ndarray:
    out = np.zeros(shape, np.uint8)
    for u, v in np.asarray(points, np.int64).reshape(-1, 2):
        cv2.circle(out, (int(u), int(v)), int(radius), 1, -1)
    return out > 0


def _box_mask(shape: tuple[int, int], box: tuple[int, int, int, int]) -> np.ndarray:
    m = np.zeros(shape, bool)
    u0, v0, u1, v1 = box
    m[v0 : v1 + 1, u0 : u1 + 1] = True
    return m


def _prompt_clicks(prompt: Prompt) -> np.ndarray:
    pts = prompt.points
    if prompt.kind == "box" and len(pts) == 0:
        u0, v0, u1, v1 = prompt.box
        pts = np.array([[(u0 + u1) // 2, (v0 + v1) // 2]], np.int64)
    return pts


def _rect_search(image: np.ndarray, clicks: np.ndarray, negative: np.ndarray, radius: int) -> np.ndarray:
    """GrabCut from growing rectangles around the clicks; the candidate most unlike its surroundings.

    The rectangle starts at :data:`RECT_START` of the image's smaller side (half size) around
    the clicks. After each GrabCut, the sides that the result touches grow by
    :data:`RECT_GROWTH` (the object goes on there) and the others stay; a result touching no side
    (the object, or a finished-looking part of a textured one) or a trivial one (the click disks
    alone) grows all sides. The search ends at the whole image or after :data:`RECT_ROUNDS`. A
    rectangle inside the object yields a part of it, one far too large the object with pieces of
    its background; the candidate with the highest :func:`ring_contrast` wins. Candidates no
    larger than the click disks (GrabCut found nothing) or above :data:`RECT_MAX_SHARE` of the
    image do not count; with none left the result is empty.
    """
    h, w = image.shape[:2]
    u_lo, v_lo = clicks.min(axis=0)
    u_hi, v_hi = clicks.max(axis=0)
    sure = click_disks((h, w), clicks, radius)
    neg = click_disks((h, w), negative, radius)
    n_sure = np.count_nonzero(sure)
    grow = np.full(4, max(6.0, RECT_START * min(h, w)))  # left, top, right, bottom
    best, best_score = np.zeros((h, w), bool), -1.0  # nothing beyond the click disks: nothing found
    for _ in range(RECT_ROUNDS):
        box = (
            int(max(0, u_lo - grow[0])),
            int(max(0, v_lo - grow[1])),
            int(min(w - 1, u_hi + grow[2])),
            int(min(h - 1, v_hi + grow[3])),
        )
        if box == (0, 0, w - 1, h - 1):
            break
        tri = np.full((h, w), cv2.GC_BGD, np.uint8)
        tri[_box_mask((h, w), box)] = cv2.GC_PR_FGD
        tri[sure] = cv2.GC_FGD
        tri[neg] = cv2.GC_BGD
        mask = fill_small_holes(keep_connected(grabcut(image, tri), sure))
        n = np.count_nonzero(mask)
        if n <= n_sure + max(4, n_sure // 2) or n > RECT_MAX_SHARE * h * w:
            grow *= RECT_GROWTH
            continue
        score = ring_contrast(image, mask)
        if score > best_score:
            best, best_score = mask, score
        vs, us = np.nonzero(mask)
        touch = np.array(
            [
                box[0] > 0 and us.min() <= box[0] + 1,
                box[1] > 0 and vs.min() <= box[1] + 1,
                box[2] < w - 1 and us.max() >= box[2] - 1,
                box[3] < h - 1 and vs.max() >= box[3] - 1,
            ]
        )
        grow *= np.where(touch, RECT_GROWTH, 1.0) if touch.any() else RECT_GROWTH
    return best


def _rect_grabcut(image: np.ndarray, clicks: np.ndarray, negative: np.ndarray, radius: int) -> np.ndarray:
    """:func:`_rect_search` on a copy at most :data:`SEARCH_SIZE` pixels wide/high, refined at full size."""
    h, w = image.shape[:2]
    scale = min(1.0, SEARCH_SIZE / max(h, w))
    if scale >= 1.0:
        return _rect_search(image, clicks, negative, radius)
    small = cv2.resize(image, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
    sh, sw = small.shape[:2]
    to_small = lambda p: np.clip(np.round(p * scale), 0, [sw - 1, sh - 1]).astype(np.int64)  # noqa: E731
    coarse = _rect_search(small, to_small(clicks), to_small(negative).reshape(-1, 2), max(1, round(radius * scale)))
    if not coarse.any():
        return np.zeros((h, w), bool)
    region = cv2.resize(coarse.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
    band = int(np.ceil(1.0 / scale)) + 1
    tri = trimap_from_region(region, band)
    sure = click_disks((h, w), clicks, radius)
    tri[sure] = cv2.GC_FGD
    tri[click_disks((h, w), negative, radius)] = cv2.GC_BGD
    return fill_small_holes(keep_connected(grabcut(image, tri), sure))


def prompt_depth_region(image: np.ndarray, prompt: Prompt, depth: np.ndarray, K: np.ndarray,
                        c2w: np.ndarray) -> tuple[DepthRegion | None, PedestalSplit | None]:
    """The prompt's depth region (:func:`~nerase.masks.depth_region.depth_region`; a box prompt
    bounds it) less a pedestal under the clicked part (:func:`~nerase.masks.pedestal.split_pedestal`:
    a statue's plinth, continuous with it in depth, apart in colour; only when the support plane
    cut off the region is a floor, :func:`~nerase.masks.pedestal.is_floor`), and the split's decision
    (whose colours the depth propagation carries to every frame). (None, None) without depth near
    the clicks."""
    h, w = image.shape[:2]
    clicks = _prompt_clicks(prompt)
    within = _box_mask((h, w), prompt.box) if prompt.kind == "box" else None
    found = depth_region(depth, K, c2w, clicks, within=within)
    if found is None or not found.region.any():
        return None, None
    on_floor = found.plane is not None and is_floor(found.plane.normal, c2w)
    split = split_pedestal(image, found.region, clicks, prompt.negative, on_floor=on_floor,
                           points=backproject(np.asarray(depth, np.float64), K, c2w),
                           automatic=prompt.kind == "points")
    log.info("prompt frame: depth region %s (%s)", "split" if split.split else "kept whole", split.reason)
    if split.split:
        found.region = split.region
        found.unsure = found.unsure & dilate(split.region, 2 * BAND_PX)  # the foot of the object, not the plinth's
    return found, split


def first_frame_mask(
    image: np.ndarray,
    prompt: Prompt,
    depth: np.ndarray | None = None,
    K: np.ndarray | None = None,
    c2w: np.ndarray | None = None,
    segmenter=None,
    found: DepthRegion | None = None,
) -> np.ndarray:
    """The prompted object's bool mask in the prompt's frame.

    Args:
        image: HxWx3 uint8 RGB of the prompt's frame.
        prompt: a :class:`~nerase.masks.prompt.Prompt` (clicks, a box or a given mask).
        depth: optional z-depth of that frame (any unit, 0 = unknown); used with ``K`` and ``c2w``.
        K, c2w: the frame's intrinsics and camera-to-world pose (needed with ``depth``).
        segmenter: optional :class:`~nerase.masks.onnx_segmenter.OnnxSegmenter` to use instead of
            GrabCut (it gets the depth region, the box or the click disks as its prior).
        found: the prompt's depth region when the caller has it (:func:`prompt_depth_region`);
            else it is found here from ``depth``, ``K`` and ``c2w``.

    Returns:
        bool HxW mask. ``mask``/``provided`` prompts return their mask unchanged.

    Raises:
        InputError: the result is empty or covers more than 90% of the image.
    """
    if prompt.kind in ("mask", "provided"):
        return check_first_mask(prompt.mask.copy(), prompt)
    h, w = image.shape[:2]
    if (h, w) != (prompt.height, prompt.width):
        raise ValueError(f"image is {w}x{h} but the prompt's frame is {prompt.width}x{prompt.height}")
    clicks = _prompt_clicks(prompt)
    within = _box_mask((h, w), prompt.box) if prompt.kind == "box" else None
    click_r = max(CLICK_RADIUS, int(0.01 * min(h, w)))
    sure = click_disks((h, w), prompt.points, click_r)
    neg = click_disks((h, w), prompt.negative, click_r)
    if found is None and depth is not None and K is not None and c2w is not None:
        found, _ = prompt_depth_region(image, prompt, depth, K, c2w)
    anchors = click_disks((h, w), clicks, 0)
    keep = sure if sure.any() else None  # what the result must stay connected to (None: largest part)
    if prompt.kind == "points":
        keep = anchors

    if segmenter is not None:
        if found is not None:
            prior = found.region
        elif within is not None:
            prior = within
        else:
            prior = dilate(anchors, max(3, int(RECT_START * min(h, w))))
        mask = (segmenter.predict(image, prior) > 0.5) | sure
    elif found is not None:
        region = (found.region | (sure & (found.depth <= 0))) & ~neg
        tri = trimap_from_region(region, BAND_PX, unsure=found.unsure)
        tri[sure] = cv2.GC_FGD
        mask = grabcut(image, _with_clicks(tri, sure, neg, within))
        keep = region
    elif prompt.kind == "box":
        tri = np.full((h, w), cv2.GC_PR_FGD, np.uint8)
        mask = grabcut(image, _with_clicks(tri, sure, neg, within))
    else:
        mask = _rect_grabcut(image, clicks, prompt.negative, click_r)
    mask &= ~neg
    if within is not None:
        mask &= within
    mask = keep_connected(mask, keep) if keep is not None else _largest(mask)
    mask = add_soft_edge(image, fill_small_holes(mask))
    return check_first_mask(mask, prompt)


def _with_clicks(tri: np.ndarray, sure: np.ndarray, neg: np.ndarray, within: np.ndarray | None) -> np.ndarray:
    """A trimap with the positive clicks sure foreground, negatives and anything outside a box sure background."""
    tri = tri.copy()
    tri[sure] = cv2.GC_FGD
    tri[neg] = cv2.GC_BGD
    if within is not None:
        tri[~within] = cv2.GC_BGD
    return tri


def _largest(mask: np.ndarray) -> np.ndarray:
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return mask
    return lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
