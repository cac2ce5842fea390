"""Colouring an object's pixels from the other photos that saw the surface behind it.

:func:`reproject_fill` is what the erase step does with each masked pixel of the full method (and
of baseline c): the pixel is lifted to 3D on the surface behind the object and coloured by the
photos that saw that point (:func:`sample_sources`: in front of the source camera, off its object
mask, at its own depth, landing back on the pixel; each source's colours matched to the frame's
exposure, :func:`exposure_gain`; the median over sources). The depth comes from
the other photos' own depth maps where the capture has depth (:func:`splat_depth`, refined along the
ray by :func:`_refine_depth`), else from the skip render of the stage-one field, bounded by the
support plane when there is one.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from nerase.camera import camera_rays, in_image, project_points, sample_bilinear
from nerase.geometry.box import points_in_box
from nerase.morphology import dilate
from nerase.rays import Box
from nerase.scene import Scene

#: Reprojection: the most source frames tried (nearest cameras first; the surface behind an object is
#: often seen only from the other side of it), the relative depth agreement a source must show (when
#: it has depth), and the mask margin (px) a source pixel must keep.
REPROJECT_SOURCES, REPROJECT_DEPTH_REL, REPROJECT_MASK_MARGIN = 64, 0.03, 2
#: ... and how far (px) the source's own surface point may land from the pixel it fills.
REPROJECT_ROUND_TRIP_PX = 1.5
#: A point on the plane counts as under a box within this share of the box's largest half-extent.
PLANE_TOLERANCE = 0.02
#: Exposure match: a source's colours are scaled per channel by the frame's over the source's on the
#: ring of EXPOSURE_RING_PX pixels around the frame's mask (off its first EXPOSURE_GAP_PX) both
#: see; at least EXPOSURE_MIN_PX such pixels, the gain kept within EXPOSURE_MAX_GAIN either way.
EXPOSURE_RING_PX, EXPOSURE_GAP_PX, EXPOSURE_MIN_PX, EXPOSURE_MAX_GAIN = 12, 2, 50, 2.0
#: ... both photos blurred by this much (px) first: colours a pixel off still match.
EXPOSURE_BLUR_PX = 2.0
#: Off: sources' colours as they are (an ablation, and the behaviour before the match existed).
EXPOSURE_MATCH = True


def _z_rays(fr, us, vs) -> np.ndarray:
    """World directions through pixels ``(us, vs)`` of frame ``fr``, scaled to unit z-depth: the
    point at z-depth ``z`` is ``centre + ray * z``."""
    _, dirs, zscale = camera_rays(fr.K, fr.c2w, fr.width, fr.height, pixels=np.stack([us, vs], axis=1),
                                  dtype=np.float64)
    return dirs / zscale[:, None]


def _nearest_frames(scene: Scene, i: int, k: int) -> list[int]:
    """The ``k`` frames whose cameras are nearest frame ``i``'s, nearest first (``i`` excluded)."""
    centres = np.array([g.c2w[:3, 3] for g in scene.frames])
    return [j for j in np.argsort(np.linalg.norm(centres - centres[i], axis=1)) if j != i][:k]


def _source(scene: Scene, j: int, masks: list[np.ndarray], cache: dict):
    """Frame ``j`` as a source, read once per erase run: (float image, its object mask dilated by
    :data:`REPROJECT_MASK_MARGIN` as float, normalized depth or None)."""
    if j not in cache:
        cache[j] = (scene.image(j).astype(np.float32) / 255.0,
                    dilate(masks[j], REPROJECT_MASK_MARGIN).astype(np.float32), scene.depth(j, normalized=True))
    return cache[j]


def reproject_fill(scene: Scene, i: int, render: dict, masks: list[np.ndarray], cache: dict | None = None,
                   plane: tuple[np.ndarray, float] | None = None, boxes: Sequence[Box] = ()):
    """Frame ``i``'s masked pixels coloured from the other photos where they saw the surface behind.

    First, when the capture has depth, each masked pixel is lifted to 3D at the depth the other
    photos' own depth maps give there (:func:`splat_depth`) and coloured by :func:`sample_sources`:
    the field's depth is blurred or wrong behind an object (far walls, grazing views); with
    ``plane`` a splatted depth beyond the plane where the plane point lies under one of the object
    ``boxes`` is refused (the support is there, unseen: the other photos saw what lies beyond it,
    the floor below a table, which this frame cannot see; the never-seen area is left to its
    painting). The masked
    pixels this leaves, with opacity > 0.5, are lifted with the skip render's depth (normalized by
    the opacity). With ``plane`` (normal, offset) that depth is clipped to the support plane: the
    support is solid, and under the object the field has learned nothing (a ray leaving the box
    through its bottom face runs on into the void). Where the capture has depth, a pixel the
    clipped depth did not colour is tried again at the field's own depth (the support may end
    before the clip point: the sources' depth then confirms or refuses the field's), unless the
    clip point lies under one of the object ``boxes`` (standing on the plane): the support is
    there, under the object, and the field's depth runs on through it to what the other photos see
    below (the ground beside a bench), which they would confirm. Returns ``(rgb, filled)``; ``rgb`` keeps the
    skip render where nothing was filled.
    """
    cache = {} if cache is None else cache
    rgb = render["rgb"].copy()
    acc = render["acc"]
    filled = np.zeros_like(masks[i])
    f = scene.frames[i]
    vs, us = np.nonzero(masks[i] & (acc > 0.5))
    z = z_field = render["depth"][vs, us] / acc[vs, us]
    if plane is not None:
        t, hit = _plane_z(f, us, vs, plane)
        z = np.where(hit, np.minimum(z, t), z)
    depth = splat_depth(scene, i, masks[i], masks, cache)
    sv, su = np.nonzero(depth > 0)
    if plane is not None and boxes:
        # under an object the support is there though no photo saw it: what the other photos saw
        # beyond it along the ray (the floor below a table) is hidden from this frame by the support
        t, hit = _plane_z(f, su, sv, plane)
        beyond = hit & (depth[sv, su] > t * (1.0 + REPROJECT_DEPTH_REL))
        beyond[beyond] = _under_boxes(f, su[beyond], sv[beyond], t[beyond], boxes)
        sv, su = sv[~beyond], su[~beyond]
    col, good = sample_sources(scene, i, sv, su, depth[sv, su], masks, cache)
    rgb[sv[good], su[good]] = col[good]
    filled[sv[good], su[good]] = True
    keep = ~filled[vs, us]
    vs, us, z, z_field = vs[keep], us[keep], z[keep], z_field[keep]
    col, good = sample_sources(scene, i, vs, us, z, masks, cache)
    rgb[vs[good], us[good]] = col[good]
    filled[vs[good], us[good]] = True
    if plane is not None and _source(scene, i, masks, cache)[2] is not None:
        # where the support ends (a bench's end, a table's edge) its plane runs on in mid-air and
        # the clip puts what lies beyond it (the ground, a hedge) there: a pixel the clipped depth
        # did not colour is tried at the field's own depth, which the sources' depth must confirm
        retry = ~good & (z_field > z * (1.0 + REPROJECT_DEPTH_REL))
        retry[retry] = ~_under_boxes(f, us[retry], vs[retry], z[retry], boxes)
        vs, us, z_field = vs[retry], us[retry], z_field[retry]
        col, good = sample_sources(scene, i, vs, us, z_field, masks, cache)
        rgb[vs[good], us[good]] = col[good]
        filled[vs[good], us[good]] = True
    return rgb, filled


def _plane_z(f, us: np.ndarray, vs: np.ndarray, plane: tuple[np.ndarray, float]) -> tuple[np.ndarray, np.ndarray]:
    """The z-depth at which pixels ``(us, vs)`` of frame ``f`` meet ``plane`` (normal, offset), and
    whether they do (in front of the camera)."""
    n, off = np.asarray(plane[0], float), float(plane[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(f.c2w[:3, 3] @ n + off) / (_z_rays(f, us, vs) @ n)
    return t, np.isfinite(t) & (t > 0)


def _under_boxes(f, us: np.ndarray, vs: np.ndarray, z: np.ndarray, boxes: Sequence[Box]) -> np.ndarray:
    """Whether the points of pixels ``(us, vs)`` of frame ``f`` at z-depth ``z`` lie in one of the
    object ``boxes`` (grown by :data:`PLANE_TOLERANCE` of its largest half-extent)."""
    pts = f.c2w[:3, 3] + _z_rays(f, us, vs) * np.asarray(z, np.float64)[:, None]
    out = np.zeros(len(pts), bool)
    for b in boxes:
        out |= points_in_box(pts, b, PLANE_TOLERANCE * float(np.max(b.half_extents)))
    return out


def sample_sources(scene: Scene, i: int, vs: np.ndarray, us: np.ndarray, z: np.ndarray, masks: list[np.ndarray],
                   cache: dict) -> tuple[np.ndarray, np.ndarray]:
    """Colours of frame ``i``'s pixels ``(vs, us)`` lifted to z-depth ``z``, from the other photos.

    Each point is projected into the :data:`REPROJECT_SOURCES` nearest other cameras; a source
    counts when the point is in front of it, inside its image, off its object mask (dilated by
    :data:`REPROJECT_MASK_MARGIN`) and, when the source has depth, within
    :data:`REPROJECT_DEPTH_REL` of it (not hidden behind something else there) with its own surface
    point there landing back within :data:`REPROJECT_ROUND_TRIP_PX` of the pixel. The colour is the
    median over the counting sources (bilinear samples), each source's scaled to frame ``i``'s
    exposure (:func:`exposure_gain`). Returns ``(colours [N, 3], counted [N])``.
    """
    f = scene.frames[i]
    pts = f.c2w[:3, 3] + _z_rays(f, us, vs) * z[:, None]
    order = _nearest_frames(scene, i, REPROJECT_SOURCES)
    samples = np.full((len(order), len(pts), 3), np.nan, np.float32)
    for k, j in enumerate(order):
        g = scene.frames[j]
        uv, zj = project_points(pts, g.K, g.c2w)
        ok = (zj > 1e-6) & in_image(uv, g.width, g.height)
        if not ok.any():
            continue
        img, mask_j, depth_j = _source(scene, j, masks, cache)
        idx = np.flatnonzero(ok)
        ok_idx = idx[sample_bilinear(mask_j, uv[idx]) == 0]
        if depth_j is not None and ok_idx.size:
            dj = sample_bilinear(depth_j, uv[ok_idx])
            agree = (dj > 0) & (np.abs(dj - zj[ok_idx]) < REPROJECT_DEPTH_REL * zj[ok_idx])
            ok_idx, dj = ok_idx[agree], dj[agree]
            # round trip: the source's own surface point there must land back on the same pixel
            # (at grazing angles a relative depth tolerance alone lets a point floating above the
            # floor pass as the floor)
            back = g.c2w[:3, 3] + _z_rays(g, uv[ok_idx, 0], uv[ok_idx, 1]) * dj[:, None]
            uv_i, _ = project_points(back, f.K, f.c2w)
            ok_idx = ok_idx[np.hypot(uv_i[:, 0] - us[ok_idx], uv_i[:, 1] - vs[ok_idx]) < REPROJECT_ROUND_TRIP_PX]
        if ok_idx.size:
            gain = exposure_gain(scene, i, j, masks, cache) if EXPOSURE_MATCH else 1.0
            samples[k, ok_idx] = np.stack([sample_bilinear(img[..., c], uv[ok_idx]) for c in range(3)], axis=1) * gain
    good = np.isfinite(samples[..., 0]).any(axis=0)
    col = np.zeros((len(pts), 3), np.float32)
    if good.any():
        col[good] = np.nanmedian(samples[:, good], axis=0)
    return col, good


def exposure_gain(scene: Scene, i: int, j: int, masks: list[np.ndarray], cache: dict) -> np.ndarray:
    """Per channel, frame ``i``'s colour over source ``j``'s on the same surface: the ring of
    :data:`EXPOSURE_RING_PX` pixels around frame ``i``'s mask (the support and what stands around
    the object, seen by both), lifted with frame ``i``'s own depth, seen by ``j`` off its mask at
    its own depth there (within :data:`REPROJECT_DEPTH_REL`); the ratio of the medians. A phone's
    photos differ in exposure and white balance by 10-20 %, so the median of raw sources is
    nobody's exposure. 1 (no change) without depth in either frame or with fewer than
    :data:`EXPOSURE_MIN_PX` pixels both see. Cached per pair."""
    key = ("gain", i, j)
    if key in cache:
        return cache[key]
    cache[key] = gain = np.ones(3, np.float32)
    img_i, _, depth_i = _source(scene, i, masks, cache)
    img_j, mask_j, depth_j = _source(scene, j, masks, cache)
    if depth_i is None or depth_j is None:
        return gain
    ring = dilate(masks[i], EXPOSURE_RING_PX) & ~dilate(masks[i], EXPOSURE_GAP_PX) & (depth_i > 0)
    vs, us = np.nonzero(ring)
    if len(vs) < EXPOSURE_MIN_PX:
        return gain
    f, g = scene.frames[i], scene.frames[j]
    pts = f.c2w[:3, 3] + _z_rays(f, us, vs) * depth_i[vs, us].astype(np.float64)[:, None]
    uv, zj = project_points(pts, g.K, g.c2w)
    ok = (zj > 1e-6) & in_image(uv, g.width, g.height)
    ok[ok] &= sample_bilinear(mask_j, uv[ok]) == 0
    dj = np.zeros(len(pts))
    dj[ok] = sample_bilinear(depth_j, uv[ok])
    ok &= (dj > 0) & (np.abs(dj - zj) < REPROJECT_DEPTH_REL * np.maximum(zj, 1e-9))
    if ok.sum() < EXPOSURE_MIN_PX:
        return gain
    # both photos blurred and averaged, not the median: on a checker the pixels matched a pixel
    # off are dark in one and light in the other, and the median jumps between the two
    soft_i, soft_j = _blurred(img_i, ("soft", i), cache), _blurred(img_j, ("soft", j), cache)
    mine = soft_i[vs[ok], us[ok]].mean(axis=0)
    theirs = np.stack([sample_bilinear(soft_j[..., c], uv[ok]) for c in range(3)], axis=1).mean(axis=0)
    gain = np.clip(mine / np.maximum(theirs, 1e-3), 1 / EXPOSURE_MAX_GAIN, EXPOSURE_MAX_GAIN).astype(np.float32)
    cache[key] = gain
    return gain


def _blurred(img: np.ndarray, key, cache: dict) -> np.ndarray:
    """``img`` blurred by a Gaussian of :data:`EXPOSURE_BLUR_PX` (cached under ``key``)."""
    if key not in cache:
        cache[key] = cv2.GaussianBlur(img, (0, 0), EXPOSURE_BLUR_PX)
    return cache[key]


#: Depth splatting: the nearest source cameras splatted, the relative depth within which sources
#: count as showing the same surface, and how many must agree.
SPLAT_SOURCES, SPLAT_DEPTH_REL, SPLAT_AGREE = 24, 0.03, 2


def splat_depth(scene: Scene, i: int, need: np.ndarray, masks: list[np.ndarray], cache: dict | None = None) -> np.ndarray:
    """The z-depth, in frame ``i``'s pixels ``need``, of the surface the other photos saw there.

    For captures with depth: each of the :data:`SPLAT_SOURCES` nearest other cameras lifts its
    pixels off its (dilated) object mask to 3D with its own depth and projects them into frame
    ``i`` (to the nearest pixel, nearest surface kept; rounding to a pixel costs up to a pixel's
    worth of depth on a slanted floor, which :func:`_refine_depth` removes). Where the object stood in frame ``i``, that is the
    surface behind it as those photos saw it: found without the stage-one field's depth, which is
    blurred there (far backgrounds, grazing views). A pixel gets a depth where at least
    :data:`SPLAT_AGREE` sources put their nearest surface within :data:`SPLAT_DEPTH_REL` of the
    nearest of all (their median); 0 elsewhere, and everywhere when the capture has no depth.
    The colours are then sampled at that depth (:func:`sample_sources`, bilinear).
    """
    cache = {} if cache is None else cache
    f = scene.frames[i]
    h, w = need.shape
    out = np.zeros((h, w), np.float64)
    if not need.any():
        return out
    order = _nearest_frames(scene, i, SPLAT_SOURCES)
    zbuf = []
    for j in order:
        g = scene.frames[j]
        key = ("splat", j)
        if key not in cache:
            d = scene.depth(j, normalized=True)
            if d is None:
                cache[key] = None
            else:
                vs, us = np.nonzero((d > 0) & ~dilate(masks[j], REPROJECT_MASK_MARGIN))
                cache[key] = g.c2w[:3, 3] + _z_rays(g, us, vs) * d[vs, us].astype(np.float64)[:, None]
        if cache[key] is None:
            continue
        uv, z = project_points(cache[key], f.K, f.c2w)
        zb = np.full(h * w, np.inf)
        u, v = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
        ok = (z > 1e-6) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        ok[ok] &= need[v[ok], u[ok]]
        np.minimum.at(zb, v[ok] * w + u[ok], z[ok])
        if np.isfinite(zb).any():
            zbuf.append(zb)
    if len(zbuf) < SPLAT_AGREE:
        return out
    zs = np.stack(zbuf)
    agree = np.isfinite(zs) & (zs <= zs.min(axis=0) * (1 + SPLAT_DEPTH_REL))
    ok = agree.sum(axis=0) >= SPLAT_AGREE
    if ok.any():
        out.reshape(-1)[ok] = _refine_depth(scene, i, ok.reshape(h, w), np.nanmedian(np.where(agree[:, ok], zs[:, ok], np.nan), axis=0), order, masks, cache)
    return out


def _refine_depth(scene: Scene, i: int, where: np.ndarray, z0: np.ndarray, sources: list[int], masks, cache) -> np.ndarray:
    """Splatted depths refined along each pixel's ray: per source, the depth at which the point
    lands on that source's depth map (secant step on ``d_j(proj_j(X(z))) - z_j(X(z))``), median
    over the sources; a splat's value is only good to the pixel it fell in (about 1 % of the depth
    on a slanted floor at small resolution), which shifts the colours sampled there."""
    f = scene.frames[i]
    vs, us = np.nonzero(where)
    rays = _z_rays(f, us, vs)
    depths = [_source(scene, j, masks, cache)[2] for j in sources]
    z = z0.astype(np.float64)
    for _ in range(2):
        est = np.full((len(sources), len(z)), np.nan)
        for k, (j, d) in enumerate(zip(sources, depths, strict=True)):
            g = scene.frames[j]
            if d is None:
                continue
            res = []
            for zz in (z, z * 1.01):
                uv, zj = project_points(f.c2w[:3, 3] + rays * zz[:, None], g.K, g.c2w)
                okj = (zj > 1e-6) & in_image(uv, g.width, g.height)
                dj = np.where(okj, sample_bilinear(d, uv), 0.0)
                okj &= (dj > 0) & ~masks[j][np.clip(np.round(uv[:, 1]).astype(int), 0, g.height - 1),
                                            np.clip(np.round(uv[:, 0]).astype(int), 0, g.width - 1)]
                res.append((dj - zj, okj))
            (r0, a), (r1, b) = res
            with np.errstate(divide="ignore", invalid="ignore"):
                zn = z - r0 * (0.01 * z) / (r1 - r0)
            good = a & b & np.isfinite(zn) & (np.abs(zn - z) < SPLAT_DEPTH_REL * z)
            est[k, good] = zn[good]
        have = np.isfinite(est).any(axis=0)
        z[have] = np.nanmedian(est[:, have], axis=0)
    return z
