"""The cast shadow of a removed object: found on the support plane from every photo, and lifted.

An object on a support casts a shadow on it that lies OUTSIDE the object's masks. Erasing the
object alone leaves that shadow in every frame (the scene without the object has none), and worse,
the surface just behind the object is in its shadow in every photo, so the method's reprojection
carries shadowed support into the hole. So before any variant erases, the shadow is found and the
photos relit where it falls:

1. **The plane's mosaic** (:func:`~nerase.inpaint.mosaic.plane_mosaic`): a square of the support plane around each
   object's footprint (the box's corners dropped on the plane), ``reach`` times the object's
   height on each side, in cells about one pixel across; each cell takes the median colour over
   the training frames that see it (its depth agrees with the plane's within
   :data:`~nerase.geometry.nsa.ON_PLANE_REL`, off the objects' masks). The median over many frames
   is one image of the support, exposure drift and noise averaged out.
2. **The shadow** (:func:`find_shadow`): the cells whose smoothed luminance is below ``dark`` times
   the support's lit level (the median over the square around the footprint) in regions that reach
   the footprint, and of those the ones within the cast region of the box under the light that
   fits them best (:func:`fit_light`). A shadow belongs to its object: if the support is as dark
   elsewhere in the square (more than ``other_dark`` of it, the other removed objects' shadows
   under that light left out: a checker floor, a dark rug around it), dark texture cannot be
   told from a shadow and nothing is done (the report says so). The relighting gain per channel is the
   lit level over the shadow's core (the region eroded: the umbra), so white balance under the
   shadow (skylight is bluer) is undone too; the matte is 1 in the umbra and falls with the
   luminance ratio across the penumbra.
3. **Relighting** (:func:`relight_frame`): in each frame the mosaic's shadow, projected and grown
   by a few pixels, says where to look and the frame's own pixels say where exactly (a capture's
   poses are a few pixels off the mosaic); a pixel whose depth says it sees the plane there (not
   an object standing in front) and whose luminance is low against the relit mosaic's is
   multiplied by ``1 + alpha (gain - 1)``: the support's own texture under the shadow is kept, lit.

A shadow falling on something other than the support (a wall, another object) is not handled.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from nerase.geometry.nsa import ON_PLANE_REL
from nerase.inpaint.depth_carry import nearest_depth
from nerase.inpaint.mosaic import MAX_CELLS, PlaneSquare, frame_cells, ground_cell, look_up, plane_axes, plane_mosaic
from nerase.morphology import dilate
from nerase.rays import Box

#: The square's half side: this many times the object's height above the plane (a shadow is
#: longer than its object below ~18 degrees of light elevation only), plus the footprint's radius.
REACH = 3.0
#: A cell is dark when its smoothed luminance is below DARK times the lit level.
DARK = 0.7
#: More than this share of the square (off the shadow) dark as well: the support's own texture
#: is dark, a shadow cannot be told from it.
OTHER_DARK = 0.03
#: A shadow smaller than this share of the square is none (a contact shadow, noise).
MIN_SHARE = 0.002
#: Detection smooths the mosaic's luminance by a Gaussian of this many cells (the texture's grain).
SMOOTH_CELLS = 1.0
#: The umbra: the shadow eroded by this many cells; the penumbra: the band this wide around it.
UMBRA_CELLS, PENUMBRA_CELLS = 2, 3
#: A dark region belongs to the object when it comes within TOUCH_CELLS of its footprint (the cells
#: right around it are seen by few frames: the masks are grown).
TOUCH_CELLS = 8
#: The light's fit (:func:`fit_light`) must reach this IoU with the dark cells; the shadow is the
#: dark cells within FIT_MARGIN_CELLS of the fitted cast region (soft edges, the box's looseness).
MIN_FIT_IOU, FIT_MARGIN_CELLS = 0.3, 3
#: No channel's gain more than this factor from their mean (a channel nearly black in the shadow).
MAX_CHANNEL_SPREAD = 2.0
#: In a frame: the mosaic's shadow grown by PRIOR_PX pixels is searched (poses a few pixels off);
#: the luminance smoothed by SMOOTH_PX; the matte falls over PENUMBRA_PX pixels around the core.
PRIOR_PX, SMOOTH_PX, PENUMBRA_PX = 4, 1.0, 3
#: The lit level a frame's pixel is judged against: the lit mosaic smoothed by EXPECT_PX pixels.
EXPECT_PX = 3.5
#: A penumbra pixel this close to the lit level (its ratio above it) is lit: texture, not shade.
LIT_TOLERANCE = 0.8
#: An umbra pixel's own ratio is within this share of the way from the umbra's ratio to 1.
CORE_SHARP = 0.2


@dataclass(frozen=True)
class ShadowOptions:
    """The config's ``removal.shadows``: ``remove`` (off: the photos are not changed), ``reach``,
    ``dark`` and ``other_dark`` (the module's constants)."""

    remove: bool = True
    reach: float = REACH
    dark: float = DARK
    other_dark: float = OTHER_DARK

    @classmethod
    def from_dict(cls, d: dict | None) -> ShadowOptions:
        return cls(**(d or {}))


@dataclass
class Shadow:
    """One object's shadow: its square, the mosaic (cells x cells x 3, NaN unseen), the matte
    ``alpha`` (0 outside the shadow), the per-channel ``gain``, whether one was ``found`` and why
    not (``reason``), and numbers for the report."""

    square: PlaneSquare
    mosaic: np.ndarray
    alpha: np.ndarray
    gain: np.ndarray
    found: bool
    reason: str
    stats: dict = field(default_factory=dict)

    def lit_luminance(self) -> np.ndarray:
        """The mosaic's luminance relit (the support as it would be without the shadow; NaN unseen)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # unseen cells
            lum = np.nanmean(self.mosaic, axis=2)
        return lum * (1.0 + self.alpha * (float(np.mean(self.gain)) - 1.0))

    def record(self) -> dict:
        return {"found": self.found, "reason": self.reason, "gain": [round(float(g), 4) for g in self.gain],
                "cell": self.square.cell, "cells": self.square.size, **self.stats}


def square_for(box: Box, normal: np.ndarray, offset: float, ground_cell: float,
               reach: float = REACH) -> tuple[PlaneSquare, np.ndarray, np.ndarray]:
    """The square of the plane ``normal . X + offset = 0`` around ``box``'s footprint and the box's
    corners on it (:func:`dropped`). ``ground_cell``: the wanted cell side (about a pixel's
    footprint on the plane); the square is coarsened to :data:`MAX_CELLS` (+1) cells a side at most."""
    n = np.asarray(normal, np.float64)
    length = float(np.linalg.norm(n))
    n, offset = n / length, float(offset) / length
    c = np.asarray(box.center, np.float64)
    if c @ n + offset < 0:  # the normal points up, to the object
        n, offset = -n, -offset
    corners = box_corners(box)
    height = float(max((corners @ n + offset).max(), 1e-9))
    foot = corners - np.outer(corners @ n + offset, n)
    centre = foot.mean(axis=0)
    u, v = plane_axes(n)
    half = reach * height + float(np.linalg.norm(foot - centre, axis=1).max())
    cell = max(float(ground_cell), 2 * half / MAX_CELLS)
    size = int(np.ceil(2 * half / cell)) + 1
    sq = PlaneSquare(centre - half * (u + v), u, v, n, cell, size)
    return (sq, *dropped(box, sq))


def box_corners(box: Box) -> np.ndarray:
    """(8, 3) the corners of ``box``."""
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    return np.asarray(box.center, np.float64) + (signs * np.asarray(box.half_extents)) @ np.asarray(box.axes)


def dropped(box: Box, square: PlaneSquare) -> tuple[np.ndarray, np.ndarray]:
    """``box``'s corners dropped on ``square``'s plane, in its cell coordinates (8, 2), and their
    heights above it in cells (8,)."""
    corners = box_corners(box)
    h = (corners - square.origin) @ square.normal
    return square.cells_of(corners - np.outer(h, square.normal)), h / square.cell


def _smooth(values: np.ndarray, valid: np.ndarray, sigma: float) -> np.ndarray:
    """Normalized convolution: a Gaussian blur of ``values`` over ``valid`` cells only."""
    v = np.where(valid, values, 0.0)
    num = ndimage.gaussian_filter(v, sigma)
    den = ndimage.gaussian_filter(valid.astype(np.float64), sigma)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-3, num / den, np.nan)


def cast_region(footprint: np.ndarray, heights: np.ndarray, azimuth: float, reach: float, size: int) -> np.ndarray:
    """The cells the object's box shades under a light from ``azimuth`` (radians, in the square's
    cell axes) whose rays fall ``reach`` cells along the plane per cell of height: the convex hull
    of the footprint and each corner dropped along the light (``footprint`` (M, 2) the corners' cells,
    ``heights`` (M,) their heights in cells)."""
    shift = np.outer(heights * reach, [np.cos(azimuth), np.sin(azimuth)])
    pts = np.concatenate([footprint, footprint + shift])
    out = np.zeros((size, size), np.uint8)
    cv2.fillConvexPoly(out, cv2.convexHull(np.round(pts).astype(np.int32)), 1)
    return out.astype(bool)


def fit_light(footprint: np.ndarray, heights: np.ndarray, dark: np.ndarray,
              valid: np.ndarray) -> tuple[tuple[float, float] | None, np.ndarray]:
    """The light (azimuth in radians, and the cells a shadow falls per cell of height: the
    cotangent of its elevation) whose cast region of the box (:func:`cast_region`) best overlaps
    ``dark`` (IoU over the ``valid`` cells, the footprint left out), and that region; (None, empty)
    when no light reaches :data:`MIN_FIT_IOU`. A shadow has its object's shape swept along one
    direction: a dark patch beside the object of another shape (another object's shadow, a stain)
    is not taken."""
    size = dark.shape[0]
    foot = cast_region(footprint, heights, 0.0, 0.0, size)
    best, best_iou, best_region = None, 0.0, np.zeros_like(dark)
    if not dark.any():
        return None, best_region
    top = float(max(heights.max(), 1e-9))
    extent = float(np.linalg.norm(np.argwhere(dark) - footprint.mean(axis=0)[::-1], axis=1).max())
    for cot in np.linspace(0.1, max(extent / top, 0.2), 24):
        for az in np.deg2rad(np.arange(0.0, 360.0, 5.0)):
            region = cast_region(footprint, heights, az, cot, size) & valid & ~foot
            inter = (region & dark).sum()
            if inter == 0:
                continue
            iou = inter / float((region | dark).sum())
            if iou > best_iou:
                best, best_iou, best_region = (float(az), float(cot)), iou, region
    if best_iou < MIN_FIT_IOU:
        return None, np.zeros_like(dark)
    return best, best_region


def find_shadow(square: PlaneSquare, mosaic: np.ndarray, footprint: np.ndarray, heights: np.ndarray,
                dark: float = DARK, other_dark: float = OTHER_DARK,
                others: Sequence[tuple[np.ndarray, np.ndarray]] = ()) -> Shadow:
    """The object's shadow in ``mosaic`` (:func:`plane_mosaic`) whose box corners drop on the
    plane at ``footprint`` (M, 2 cell coordinates) from ``heights`` (M, in cells): see the module
    docstring. ``others``: the other removed objects' corners on the square (:func:`dropped`):
    their shadows under the fitted light do not count as the support's dark texture. A :class:`Shadow` whose
    ``found`` is False (alpha 0) with the reason when there is none or it cannot be told apart."""
    s = square.size
    valid = np.isfinite(mosaic[..., 0])
    foot = np.zeros((s, s), np.uint8)
    cv2.fillConvexPoly(foot, cv2.convexHull(np.round(footprint).astype(np.int32)), 1)
    foot = foot.astype(bool)
    near_foot = dilate(foot, 3 + UMBRA_CELLS)
    none = np.zeros((s, s), np.float32)

    def nothing(reason: str, **stats) -> Shadow:
        return Shadow(square, mosaic, none, np.ones(3), False, reason, stats)

    ring = valid & ~near_foot
    if ring.sum() < 100:
        return nothing("the support around the object is seen by too few frames (plane mosaic)",
                       seen_share=float(valid.mean()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # unseen cells
        lum = np.nanmean(mosaic, axis=2)
    smooth = _smooth(np.nan_to_num(lum), valid, SMOOTH_CELLS)
    lit = float(np.median(smooth[ring]))
    if lit <= 1e-6:
        return nothing("the support is black around the object")
    ratio = smooth / lit
    is_dark = valid & (ratio < dark) & ~foot
    labels, _ = ndimage.label(is_dark)
    touching = set(np.unique(labels[dilate(foot, TOUCH_CELLS)])) - {0}
    attached = np.isin(labels, list(touching)) & is_dark if touching else np.zeros_like(is_dark)
    light, cast = fit_light(footprint, heights, attached, valid)
    shadow = attached & dilate(cast, FIT_MARGIN_CELLS) if light is not None else np.zeros_like(attached)
    share = float(shadow.sum() / ring.sum())
    theirs = np.zeros_like(attached)
    if light is not None:
        for f, hts in others:
            theirs |= dilate(cast_region(f, hts, light[0], light[1], s), FIT_MARGIN_CELLS)
    other = float((is_dark & ~attached & ~theirs & ring).sum() / ring.sum())
    stats = {"shadow_share": round(share, 5), "other_dark_share": round(other, 5), "lit_level": round(lit, 4),
             "seen_share": round(float(valid.mean()), 4)}
    if other > other_dark:
        return nothing(f"the support is dark elsewhere too ({100 * other:.1f} % of the square off the "
                       f"object, over {100 * other_dark:.1f} %): its texture cannot be told from a shadow", **stats)
    if share < MIN_SHARE:
        return nothing("no shadow next to the object", **stats)
    umbra = ndimage.binary_erosion(shadow, iterations=UMBRA_CELLS)
    if umbra.sum() < 10:
        umbra = shadow
    lit_cells = ring & ~dilate(shadow, PENUMBRA_CELLS + 2)
    if lit_cells.sum() < 100:
        return nothing("the shadow leaves too little lit support around it to relight from", **stats)
    lit_colour, umbra_colour = np.median(mosaic[lit_cells], axis=0), np.median(mosaic[umbra], axis=0)
    gain = lit_colour / np.maximum(umbra_colour, 1.0)  # a grey level at least: a channel black in the shadow
    gain = np.clip(gain, gain.mean() / MAX_CHANNEL_SPREAD, gain.mean() * MAX_CHANNEL_SPREAD)
    r_umbra = float(np.median(ratio[umbra]))
    band = dilate(shadow, PENUMBRA_CELLS) & ~umbra & valid & ~foot
    alpha = np.zeros((s, s), np.float32)
    alpha[band] = np.clip((1.0 - ratio[band]) / max(1.0 - r_umbra, 1e-3), 0.0, 1.0)
    alpha[umbra] = 1.0
    # at the object's foot the support is seen by few frames (the masks are grown): its cells in
    # the fitted cast region are shadow too, so that the frames that do see them are searched there
    whole = cast_region(footprint, heights, light[0], light[1], s)  # the fit's, unseen cells included
    foot_gap = ~valid & ~foot & dilate(foot, TOUCH_CELLS) & dilate(whole & ~foot, 1)
    alpha[foot_gap] = 1.0
    stats.update(umbra_ratio=round(r_umbra, 4), shadow_cells=int(shadow.sum()),
                 light_azimuth_deg=round(float(np.rad2deg(light[0])), 1),
                 light_elevation_deg=round(float(np.rad2deg(np.arctan2(1.0, light[1]))), 1))
    return Shadow(square, mosaic, alpha, gain.astype(np.float64), True, "found", stats)


def relight_frame(image: np.ndarray, K: np.ndarray, c2w: np.ndarray, depth: np.ndarray | None, mask: np.ndarray,
                  shadows: Sequence[Shadow]) -> tuple[np.ndarray, int]:
    """``image`` (uint8 HxWx3) with the found ``shadows`` lifted, and the number of pixels changed.

    The mosaic's shadow, projected into the frame and grown by :data:`PRIOR_PX`, says where to
    look; the frame's own pixels say where exactly. Each pixel's luminance is taken over the lit
    mosaic's there (smoothed by :data:`EXPECT_PX`, times the frame's exposure, measured on the lit
    support around): the umbra is where that ratio smoothed by :data:`SMOOTH_PX` is below halfway
    to the umbra's ratio and the pixel's own is within :data:`CORE_SHARP` of the way from the
    umbra's ratio to the lit level (a lit pixel whose dark neighbours pull its smoothed ratio down
    is not: it would come out doubled); its matte is 1 there, and over :data:`PENUMBRA_PX` around
    it falls with the pixel's own ratio, to 0 at :data:`LIT_TOLERANCE`. Pixels inside ``mask``
    (the objects', erased anyway) and pixels whose ``depth`` (normalized z-depth; holes take their
    nearest depth) puts them off the plane are left as they are; without depth nothing is
    changed."""
    found = [s for s in shadows if s.found]
    h, w = image.shape[:2]
    if not found or depth is None or not (depth > 0).any():
        return image, 0
    depth = np.where(depth > 0, depth, nearest_depth(depth))
    img = np.asarray(image, np.float64)
    lum = img.mean(axis=2)
    factor = np.ones((h, w, 3), np.float64)
    centre = np.asarray(c2w, np.float64)[:3, 3]
    for sh in found:
        sq = sh.square
        if (centre - sq.origin) @ sq.normal <= 0:
            continue  # the camera below the plane: it sees no shadow on it
        cells, z, hit = frame_cells(sq, K, c2w, w, h)
        on_plane = hit & (np.abs(depth - z) <= ON_PLANE_REL * np.maximum(z, 1e-9)) & ~mask
        prior = dilate(np.nan_to_num(look_up(sh.alpha, cells)) > 0.05, PRIOR_PX) & on_plane
        if not prior.any():
            continue
        lit = look_up(sh.lit_luminance(), cells)
        known = on_plane & np.isfinite(lit) & (lit > 0)
        around = known & dilate(prior, 2 * PRIOR_PX) & ~prior
        if around.sum() < 20:
            continue
        exposure = float(np.median(lum[around] / lit[around]))
        with np.errstate(invalid="ignore", divide="ignore"):
            expected = exposure * _smooth(np.nan_to_num(lit), known, EXPECT_PX)
            expected = np.where(np.isfinite(expected), expected, exposure * float(np.median(lit[around])))
            ratio = _smooth(lum, on_plane, SMOOTH_PX) / expected  # the core: smoothed against texture
            sharp = lum / expected  # the penumbra: each pixel's own, not its dark neighbours'
        ratio, sharp = np.nan_to_num(ratio, nan=1.0), np.nan_to_num(sharp, nan=1.0)
        r_umbra = 1.0 / float(np.mean(sh.gain))
        core = prior & on_plane & np.isfinite(expected) & (ratio < (1.0 + r_umbra) / 2) & (sharp < r_umbra + CORE_SHARP * (1.0 - r_umbra))
        band = dilate(core, PENUMBRA_PX) & on_plane & ~core
        a = np.zeros((h, w))
        a[band] = np.clip((LIT_TOLERANCE - sharp[band]) / max(LIT_TOLERANCE - r_umbra, 1e-3), 0.0, 1.0)
        a[core] = 1.0
        # overlapping shadows of one light are one shadow deep: the largest lift, not their product
        factor = np.maximum(factor, 1.0 + a[..., None] * (sh.gain - 1.0))
    changed = (factor != 1.0).any(axis=2)
    out = np.clip(img * factor + 0.5, 0, 255).astype(np.uint8)
    return np.where(changed[..., None], out, image), int(changed.sum())


def find_shadows(images: Sequence[np.ndarray], Ks, c2ws, depth: Callable[[int], np.ndarray | None],
                 masks: Sequence[np.ndarray], normal, offset: float, boxes: Sequence[Box],
                 options: ShadowOptions = ShadowOptions()) -> list[Shadow]:
    """Each box's shadow on the plane (:func:`square_for`, :func:`plane_mosaic`, :func:`find_shadow`)."""
    out = []
    for k, b in enumerate(boxes):
        sq, foot, heights = square_for(b, normal, offset, ground_cell(Ks, c2ws, np.asarray(b.center)), options.reach)
        mosaic, _, _ = plane_mosaic(sq, images, Ks, c2ws, depth, masks)
        others = [dropped(o, sq) for j, o in enumerate(boxes) if j != k]
        out.append(find_shadow(sq, mosaic, foot, heights, options.dark, options.other_dark, others))
    return out
