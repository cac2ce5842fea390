"""The pedestal split: a depth region that is the clicked object standing on a part of another material.

Depth cannot tell a statue from the plinth it stands on (or a vase from its stand): the two are
continuous in depth, and the support-plane cut (:mod:`nerase.masks.support_plane`) only removes
the ground under both. Colour can. :func:`split_pedestal` clusters the region's CIELAB colours in
two (k-means) and takes the clicked cluster's part as the object when the other part

1. is a distinct material: the two clusters' centres lie :data:`MIN_SEPARATION` pooled standard
   deviations apart or more along the line joining them;
2. is a real part: at least :data:`MIN_PART_SHARE` of the region, most of it (:data:`MIN_BLOCK`)
   in one connected block;
3. is UNDER the object in the image: its median row is below :data:`BELOW_QUANTILE` of the object
   part's rows (a pedestal carries the object; a two-tone object's halves sit side by side or the
   click's half is the lower one), and no positive click lies in it;
4. meets the object at an EDGE: the median lightness gradient on the two parts' boundary is at
   least :data:`MIN_EDGE_CONTRAST` times the median inside them. Two materials meet at an edge;
   the lit and the shaded half of one curved surface do not (measured: the statue on its plinth
   4.0; the multi scene's yellow ball lit from above, which passes tests 1-3 at 3.0 sigma, 1.25;
   two faces of its box 2.4);
5. is not a FACE of the same solid: with the region's 3D points, neither part is one plane (90th
   percentile distance to its best-fit plane at least :data:`MIN_NONPLANAR` of its extent, from
   at least :data:`MIN_POINTS` points with depth; fewer: no split). The lit top and the shaded
   front of a plain box pass tests 1-4 (a crease is an edge, the colours differ by lightness
   alone, like bronze and white stone do: their chromaticities differ by under 0.01) but the
   clicked face is flat; the statue and its round plinth are not (measured 0.079 and 0.115).

The caller tests one more thing first (:func:`~nerase.masks.first_frame.prompt_depth_region`): the
support plane the region was cut off must be a FLOOR, its normal within :data:`MAX_FLOOR_TILT_DEG`
of the prompt camera's up. On a wall, what lies between the object and the support is its mount
(a trophy's plaque), removed with it; on a floor, a plinth stands on its own.

A negative click inside the region splits it without these tests (the user said which part is
not the object): the connected part of the other colour cluster that holds the negative click
goes (its colours travel to other frames only when they lie :data:`MIN_SEPARATION` apart).
Anything else keeps the region.

The split's two mean colours (:attr:`PedestalSplit.colours`) travel with the mask: the depth
propagation (:mod:`nerase.masks.depth_propagation`) finds the pedestal in every other frame by
the same depth continuity and drops the pixels nearer its colour (:func:`pedestal_pixels`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from nerase.masks.depth_region import snap_clicks
from nerase.morphology import dilate

#: Smallest distance of the two colour clusters' centres, in pooled standard deviations along the
#: line joining them (measured: bronze on white stone 3.5; the demo's checkered box 1.5; the lit
#: and shaded halves of the multi scene's ball 3.0, which test 4 tells apart).
MIN_SEPARATION = 3.0
#: The pedestal part's smallest share of the depth region.
MIN_PART_SHARE = 0.15
#: The share of the pedestal part its largest connected block must hold.
MIN_BLOCK = 0.7
#: The pedestal's median row must lie below this quantile of the object part's rows.
BELOW_QUANTILE = 0.75
#: A part is one plane when 90 % of its points lie within this share of its extent of a plane.
MIN_NONPLANAR = 0.04
#: Points with depth each part needs for the planarity test.
MIN_POINTS = 50
#: The support plane counts as a floor when its normal is within this angle of the camera's up.
MAX_FLOOR_TILT_DEG = 45.0
#: The parts' boundary must be this many times as sharp (median lightness gradient) as their insides.
MIN_EDGE_CONTRAST = 3.0


@dataclass
class PedestalSplit:
    """What :func:`split_pedestal` decided: the object's part and why."""

    region: np.ndarray  # the object's part of the depth region (the region itself when not split)
    split: bool
    reason: str
    separation: float = 0.0
    #: when split, the object's and the pedestal's mean CIELAB colours (OpenCV's 8-bit scale)
    colours: tuple[np.ndarray, np.ndarray] | None = None


def cie_lab(image: np.ndarray) -> np.ndarray:
    """HxWx3 float32 CIELAB (OpenCV's 8-bit scale) of an RGB uint8 image."""
    return cv2.cvtColor(np.ascontiguousarray(image[..., :3], np.uint8), cv2.COLOR_RGB2LAB).astype(np.float32)


def _separation(a: np.ndarray, b: np.ndarray) -> float:
    """Distance of two colour sets' means in pooled standard deviations along the line joining them."""
    axis = b.mean(axis=0) - a.mean(axis=0)
    dist = float(np.linalg.norm(axis))
    if dist == 0 or len(a) < 2 or len(b) < 2:
        return 0.0
    axis /= dist
    pooled = np.sqrt(0.5 * ((a @ axis).var() + (b @ axis).var()))
    return dist / max(float(pooled), 1e-6)


def _two_means(lab: np.ndarray) -> np.ndarray:
    """Two-cluster k-means labels (0/1) of [N, 3] colours, deterministic."""
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.1)
    cv2.setRNGSeed(0)
    _, labels, _ = cv2.kmeans(lab, 2, None, crit, 3, cv2.KMEANS_PP_CENTERS)
    return labels.ravel()


def _part_with(mask: np.ndarray, pixels) -> np.ndarray:
    """The 8-connected components of ``mask`` holding one of ``pixels`` ((u, v) pairs)."""
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    ids = {int(lab[v, u]) for u, v in pixels if mask[v, u]}
    ids.discard(0)
    return np.isin(lab, list(ids)) if ids else np.zeros_like(mask)


def _edge_contrast(lightness: np.ndarray, obj: np.ndarray, rest: np.ndarray) -> float:
    """Median lightness gradient on the boundary of ``obj`` and ``rest`` over the median inside them."""
    smooth = cv2.GaussianBlur(np.ascontiguousarray(lightness, np.float32), (0, 0), 1.0)
    grad = np.hypot(cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3))
    boundary = (obj & dilate(rest, 1)) | (rest & dilate(obj, 1))
    inside = (obj | rest) & ~dilate(boundary, 2)
    if not boundary.any() or not inside.any():
        return 0.0
    return float(np.median(grad[boundary]) / max(float(np.median(grad[inside])), 1e-6))


def planarity(points: np.ndarray) -> float | None:
    """90th percentile distance of [N, 3] ``points`` (non-finite ones dropped) to their best-fit
    plane over their extent in it (the diagonal of its 1-99 % box); None for fewer than
    :data:`MIN_POINTS` points."""
    x = points[np.isfinite(points).all(axis=1)]
    if len(x) < MIN_POINTS:
        return None
    x = x - x.mean(axis=0)
    _, _, vt = np.linalg.svd(x, full_matrices=False)
    inplane = x @ vt[:2].T
    extent = float(np.linalg.norm(np.percentile(inplane, 99, axis=0) - np.percentile(inplane, 1, axis=0)))
    return float(np.percentile(np.abs(x @ vt[2]), 90)) / max(extent, 1e-12)


def judge_pedestal(lab: np.ndarray, obj: np.ndarray, rest: np.ndarray,
                   points: np.ndarray | None = None) -> tuple[bool, str, float]:
    """Whether ``rest`` (bool HxW) is a pedestal under ``obj`` in the CIELAB image ``lab``: the
    module docstring's tests 1-4 (the clicks' test aside), and 5 when ``points`` (HxWx3 world
    points, NaN where no depth) are given. Returns (accepted, reason, separation)."""
    sep = _separation(lab[obj], lab[rest])
    if sep < MIN_SEPARATION:
        return False, f"one material (colours {sep:.1f} sigma apart)", sep
    if np.count_nonzero(rest) < MIN_PART_SHARE * (np.count_nonzero(rest) + np.count_nonzero(obj)):
        return False, "the other colour is too small a part", sep
    _, _, stats, _ = cv2.connectedComponentsWithStats(rest.astype(np.uint8), connectivity=8)
    if stats[1:, cv2.CC_STAT_AREA].max() < MIN_BLOCK * np.count_nonzero(rest):
        return False, "the other colour is scattered, not one part", sep
    if np.median(np.nonzero(rest)[0]) <= np.quantile(np.nonzero(obj)[0], BELOW_QUANTILE):
        return False, "the other colour is not under the clicked part", sep
    contrast = _edge_contrast(lab[..., 0], obj, rest)
    if contrast < MIN_EDGE_CONTRAST:
        return False, f"no edge between the colours (boundary {contrast:.1f} times as sharp as inside): shading", sep
    if points is not None:
        flat = [planarity(points[m]) for m in (obj, rest)]
        if any(f is None for f in flat):
            return False, "too few points with depth to tell a pedestal from a face of the object", sep
        if min(flat) < MIN_NONPLANAR:
            return False, f"a flat face (planarity {min(flat):.3f}): two faces of one solid, not a pedestal", sep
    return True, f"a pedestal of another material under the object ({sep:.1f} sigma)", sep


def split_pedestal(image: np.ndarray, region: np.ndarray, clicks: np.ndarray,
                   negative: np.ndarray | None = None, on_floor: bool = True,
                   points: np.ndarray | None = None, automatic: bool = True) -> PedestalSplit:
    """The clicked object's part of a depth ``region`` (bool HxW) of ``image`` (HxWx3 uint8 RGB).

    ``clicks`` / ``negative``: [M, 2] (u, v) positive / negative clicks (a positive click within
    :data:`~nerase.masks.depth_region.SNAP_PX` of the region counts as on it, as the depth region snaps clicks on pixels
    without depth; a negative click counts only on the region: beside it, it marks background). ``on_floor``: the region was cut off a floor (module docstring); ``automatic``: the
    tests may split it (False: a box prompt, which may hold a plinth on purpose); either False:
    only a negative click splits it. ``points``: HxWx3 world points (NaN without depth) for test 5.
    See the module docstring for when the region is split; the result says why it was or was not.
    """
    clicks = np.asarray(clicks, np.int64).reshape(-1, 2)
    negative = np.zeros((0, 2), np.int64) if negative is None else np.asarray(negative, np.int64).reshape(-1, 2)
    inside = [(int(u), int(v)) for u, v in snap_clicks(clicks, region)]
    if not inside or np.count_nonzero(region) < 50:
        return PedestalSplit(region, False, "no click on the region, or too small a region")
    lab = cie_lab(image)
    cluster = np.full(region.shape, -1, np.int64)
    cluster[region] = _two_means(lab[region])
    ours = {int(cluster[v, u]) for u, v in inside}
    if len(ours) != 1:
        return PedestalSplit(region, False, "the clicks fall in both colour clusters")
    h, w = region.shape
    on_region = [(int(u), int(v)) for u, v in negative if 0 <= u < w and 0 <= v < h and region[v, u]]  # not snapped
    neg_inside = [(u, v) for u, v in on_region if int(cluster[v, u]) not in ours]
    if on_region and not neg_inside:
        return PedestalSplit(region, False, "the negative clicks share the clicked part's colour")
    if neg_inside:  # the negative clicks' parts of the other colour go, whatever the tests say
        ped = _part_with(region & (cluster != next(iter(ours))), neg_inside)
        obj = _part_with(region & ~ped, inside)
        sep = _separation(lab[obj], lab[ped]) if obj.any() and ped.any() else 0.0
        # the colours travel to other frames only when they tell the parts apart
        colours = (lab[obj].mean(axis=0), lab[ped].mean(axis=0)) if sep >= MIN_SEPARATION else None
        return PedestalSplit(obj, True, "a negative click inside the depth region", sep, colours)
    if not (on_floor and automatic):
        why = "a box prompt: only a negative click splits it" if not automatic else \
            "no floor under the object (on a wall, a mount goes with it)"
        return PedestalSplit(region, False, why)
    obj = _part_with(cluster == next(iter(ours)), inside)
    rest = region & ~obj
    ok, reason, sep = judge_pedestal(lab, obj, rest, points)
    if not ok:
        return PedestalSplit(region, False, reason, sep)
    return PedestalSplit(obj, True, reason, sep, (lab[obj].mean(axis=0), lab[rest].mean(axis=0)))


def is_floor(normal: np.ndarray, c2w: np.ndarray) -> bool:
    """Whether a support plane's ``normal`` (world) lies within :data:`MAX_FLOOR_TILT_DEG` of the
    up of the camera ``c2w`` (OpenCV axes: up is minus its y axis)."""
    up = -np.asarray(c2w, np.float64)[:3, 1]
    cos = abs(float(np.dot(normal, up))) / max(float(np.linalg.norm(normal) * np.linalg.norm(up)), 1e-12)
    return cos >= np.cos(np.radians(MAX_FLOOR_TILT_DEG))


def pedestal_pixels(image: np.ndarray, colours: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Bool HxW: the pixels of ``image`` nearer the pedestal's colour than the object's (past the
    midpoint of the line joining :attr:`PedestalSplit.colours`)."""
    obj, ped = (np.asarray(c, np.float32) for c in colours)
    axis = ped - obj
    return (cie_lab(image) - 0.5 * (obj + ped)) @ axis > 0
