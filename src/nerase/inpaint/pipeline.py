"""The inpainting step: every frame with the object erased, written as a scene stage two trains on.

Four ways to fill the object's pixels (the full method and the issue's baselines):

:func:`carry_nsa` (NeRaser, ``erased/nsa``)
    Every frame is rendered from the stage-one field with the object boxes skipped (rays start
    past them): the skip render. Masked pixels whose surface behind the object other photos saw
    take those photos' colours (:func:`reproject_fill`: at the depth the other photos' own depth
    maps put there, :func:`splat_depth`, else at the skip render's depth bounded by the plane).
    The never-seen area (NSA) of each object is painted ONCE in a reference frame (among the most
    frontal, largest views of it, :func:`~nerase.inpaint.carry.choose_reference`, the one whose
    painting best matches the other photos on the hole's rim) and carried into every other frame by
    the plane's homography, Poisson-blended there. What neither a photo nor a carried NSA fills is
    painted in its own frame (``rest``), not left to the field's blurred colours.
:func:`skip_render_frames` (baseline b, ``erased/skip``)
    The skip render alone, no inpainting: the NSA keeps whatever the field guesses there.
:func:`per_frame_inpaint` (baseline a, ``erased/per_frame``)
    Each photo's whole object mask inpainted in 2D, frame by frame, without the field (what video
    inpainting does): nothing ties the frames together.
baseline c (``erased/unrectified``), NeRaser's ablation without plane estimation
    The full method without the plane: the occupancy's principal-axes box
    (:func:`unrectified_boxes`) grown on every side, the reprojection not bounded by a plane, and,
    with no plane to carry it by, what no photo saw painted in each frame (:func:`inpaint_rest`).

The skip box is the geometry step's box grown by a margin on its sides and top
(:func:`grow_box`; default two voxels of the stage-one grid: the field's surfaces are that blurred).
In every variant the pixels outside the object's (dilated) mask keep the photo. The output is a
copy of the scene folder with the images replaced and the depth inside the mask dropped (the
sensor saw the object there), plus ``inpaint_report.json``.
"""

from __future__ import annotations

import logging
import shutil
import time
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from nerase.camera import camera_rays, plane_homography
from nerase.inpaint.backends import inpaint
from nerase.inpaint.carry import choose_reference, plane_region_mask, poisson_blend, warp_patch
from nerase.io import atomic_dir, read_json, write_json
from nerase.morphology import dilate
from nerase.rays import Box
from nerase.scene import Scene

log = logging.getLogger("nerase.inpaint")


def grow_box(box: Box, normal, margin: float) -> Box:
    """``box`` grown by ``margin`` on its sides and top, not below: the face on the plane stays.

    The stage-one field's surfaces are blurred over about a voxel, so the object's density reaches
    past the tight box fitted to the masks; the skip box must cover that, without cutting into the
    support under it.
    """
    c, a, h = (np.asarray(x, float) for x in box)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    k = int(np.argmax(np.abs(a @ n)))  # the box axis closest to the plane normal
    grow = np.full(3, float(margin))
    grow[k] = 0.5 * margin
    up = a[k] if a[k] @ n > 0 else -a[k]
    return Box(c + 0.5 * margin * up, a, h + grow)


def skip_box_for(box: Box, plane: dict | None, fld, margin: float | str = "auto") -> tuple[Box, float]:
    """The skip box for a stage-one field: ``box`` grown by ``margin`` (``"auto"``: two voxels of
    the field's grid, which is the identity-contracted unit cube inside)."""
    m = 2.0 * 4.0 / (fld.n - 1) if margin == "auto" else float(margin)
    if plane is None:  # no support plane (geometry.plane: none): grow on every side
        return Box(box.center, box.axes, np.asarray(box.half_extents) + m), m
    return grow_box(box, plane["normal"], m), m


def unrectified_boxes(points: np.ndarray, boxes: list[Box], margin: float) -> list[Box]:
    """Baseline (c): per object, the principal-axes box of its occupied points (``points``,
    normalized; each assigned to the nearest of the rectified ``boxes``), grown by ``margin``."""
    from nerase.geometry.box import principal_axes_box

    pts = np.asarray(points, float).reshape(-1, 3)
    if len(boxes) == 1:
        return [principal_axes_box(pts, margin)]
    # distance outside each box (0 inside), in the box's own axes
    dist = np.stack([np.linalg.norm(np.maximum(np.abs((pts - b.center) @ np.asarray(b.axes).T) - b.half_extents, 0), axis=1)
                     for b in boxes])
    owner = np.argmin(dist, axis=0)
    return [principal_axes_box(pts[owner == k], margin) if (owner == k).sum() >= 4 else b for k, b in enumerate(boxes)]


def inpaint_rest(images: list[np.ndarray], masks: list[np.ndarray], filled: list[np.ndarray], method: str = "telea",
                 model=None, radius: int = 5) -> tuple[list[np.ndarray], int]:
    """The masked pixels outside ``filled`` (no photo showed what is behind the object there, and
    no carried NSA covers them) inpainted in each frame (2D, as baseline (a) does for the whole
    mask). Returns the images and the number of pixels inpainted."""
    out, n = [], 0
    for img, m, f in zip(images, masks, filled, strict=True):
        hole = m & ~f
        n += int(hole.sum())
        out.append(inpaint(img, hole, method, radius, model) if hole.any() and not hole.all() else img)
    return out, n


def per_frame_inpaint(scene: Scene, masks: list[np.ndarray], method: str = "telea", model=None, radius: int = 5,
                      progress: bool = True) -> list[np.ndarray]:
    """Baseline (a): each photo's whole object mask inpainted in 2D, frame by frame."""
    out = []
    for i in tqdm(range(len(scene)), desc="inpaint", disable=not progress, mininterval=5.0):
        photo = scene.image(i).astype(np.float32) / 255.0
        out.append(inpaint(photo, masks[i], method, radius, model) if masks[i].any() else photo)
    return out


def skip_render_frames(scene: Scene, masks: list[np.ndarray], render, boxes: list[Box], reproject: bool = False,
                       plane: dict | None = None, progress: bool = True) -> tuple[list[np.ndarray], dict]:
    """Inside each mask the scene behind the object, the photo elsewhere.

    ``render(i, boxes) -> {"rgb", "depth", "acc"}`` renders frame ``i`` from the stage-one field with
    ``boxes`` (every object's) skipped. With ``reproject`` (the full method), each masked pixel whose surface behind
    the object another photo saw takes that photo's colour (:func:`reproject_fill`): the field's
    geometry is good where its colours are blurred; ``plane`` (``plane.json``) bounds that geometry.
    Without it (baseline b), the field's colours.
    Returns the images, a report (share of masked pixels filled from photos) and, per frame, the
    pixels filled from photos.
    """
    out, filled, total, filled_masks = [], 0, 0, []
    cache: dict[int, np.ndarray] = {}
    pl = (plane["normal"], plane["offset"]) if plane else None
    for i in tqdm(range(len(scene)), desc="skip render", disable=not progress, mininterval=5.0):
        photo = scene.image(i).astype(np.float32) / 255.0
        ok = np.zeros(masks[i].shape, bool)
        if masks[i].any():
            r = render(i, list(boxes))
            rgb = r["rgb"]
            if reproject:
                rgb, ok = reproject_fill(scene, i, r, masks, cache, plane=pl)
                filled += int(ok.sum())
            total += int(masks[i].sum())
            photo = np.where(masks[i][..., None], rgb, photo).astype(np.float32)
        out.append(photo)
        filled_masks.append(ok)
    return out, {"reprojected_share": filled / max(total, 1) if reproject else 0.0}, filled_masks


#: Reprojection: the most source frames tried (nearest cameras first; the surface behind an object is
#: often seen only from the other side of it), the relative depth agreement a source must show (when
#: it has depth), and the mask margin (px) a source pixel must keep.
REPROJECT_SOURCES, REPROJECT_DEPTH_REL, REPROJECT_MASK_MARGIN = 64, 0.03, 2
#: ... and how far (px) the source's own surface point may land from the pixel it fills.
REPROJECT_ROUND_TRIP_PX = 1.5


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
                   plane: tuple[np.ndarray, float] | None = None):
    """Frame ``i``'s masked pixels coloured from the other photos where they saw the surface behind.

    First, when the capture has depth, each masked pixel is lifted to 3D at the depth the other
    photos' own depth maps give there (:func:`splat_depth`) and coloured by :func:`sample_sources`:
    the field's depth is blurred or wrong behind an object (far walls, grazing views). The masked
    pixels this leaves, with opacity > 0.5, are lifted with the skip render's depth (normalized by
    the opacity). With ``plane`` (normal, offset) that depth is clipped to the support plane: the
    support is solid, and under the object the field has learned nothing (a ray leaving the box
    through its bottom face runs on into the void). Returns ``(rgb, filled)``; ``rgb`` keeps the
    skip render where nothing was filled.
    """
    cache = {} if cache is None else cache
    rgb = render["rgb"].copy()
    acc = render["acc"]
    filled = np.zeros_like(masks[i])
    vs, us = np.nonzero(masks[i] & (acc > 0.5))
    z = render["depth"][vs, us] / acc[vs, us]
    if plane is not None:
        f = scene.frames[i]
        n, off = np.asarray(plane[0], float), float(plane[1])
        denom = _z_rays(f, us, vs) @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -(f.c2w[:3, 3] @ n + off) / denom
        hit = np.isfinite(t) & (t > 0)
        z = np.where(hit, np.minimum(z, t), z)
    depth = splat_depth(scene, i, masks[i], masks, cache)
    sv, su = np.nonzero(depth > 0)
    col, good = sample_sources(scene, i, sv, su, depth[sv, su], masks, cache)
    rgb[sv[good], su[good]] = col[good]
    filled[sv[good], su[good]] = True
    keep = ~filled[vs, us]
    vs, us, z = vs[keep], us[keep], z[keep]
    col, good = sample_sources(scene, i, vs, us, z, masks, cache)
    rgb[vs[good], us[good]] = col[good]
    filled[vs[good], us[good]] = True
    return rgb, filled


def sample_sources(scene: Scene, i: int, vs: np.ndarray, us: np.ndarray, z: np.ndarray, masks: list[np.ndarray],
                   cache: dict) -> tuple[np.ndarray, np.ndarray]:
    """Colours of frame ``i``'s pixels ``(vs, us)`` lifted to z-depth ``z``, from the other photos.

    Each point is projected into the :data:`REPROJECT_SOURCES` nearest other cameras; a source
    counts when the point is in front of it, inside its image, off its object mask (dilated by
    :data:`REPROJECT_MASK_MARGIN`) and, when the source has depth, within
    :data:`REPROJECT_DEPTH_REL` of it (not hidden behind something else there) with its own surface
    point there landing back within :data:`REPROJECT_ROUND_TRIP_PX` of the pixel. The colour is the
    median over the counting sources (bilinear samples). Returns ``(colours [N, 3], counted [N])``.
    """
    from nerase.camera import in_image, project_points, sample_bilinear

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
            samples[k, ok_idx] = np.stack([sample_bilinear(img[..., c], uv[ok_idx]) for c in range(3)], axis=1)
    good = np.isfinite(samples[..., 0]).any(axis=0)
    col = np.zeros((len(pts), 3), np.float32)
    if good.any():
        col[good] = np.nanmedian(samples[:, good], axis=0)
    return col, good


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
    from nerase.camera import project_points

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
    from nerase.camera import in_image, project_points, sample_bilinear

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


def carry_nsa(
    scene: Scene,
    skipped: list[np.ndarray],
    masks: list[np.ndarray],
    plane: dict,
    nsas: list[dict],
    object_centers: list[np.ndarray],
    method: str = "telea",
    model=None,
    radius: int = 5,
    grow: float = 0.0,
    filled: list[np.ndarray] | None = None,
    validate: int = 8,
    progress: bool = True,
) -> tuple[list[np.ndarray], dict]:
    """The full method: each object's NSA (``nsas``, as in ``nsa.json``; ``object_centers`` the
    matching box centres) painted once in its reference frame, carried to all frames by the plane
    homography and Poisson-blended into their skip renders; several objects one after the other.
    Returns the images and a report (``areas``: per NSA its reference frame and carried pixels;
    the first one's also at the top level).

    ``filled`` (per frame, the masked pixels :func:`reproject_fill` coloured from photos): the other
    masked pixels outside the carried NSAs are not trusted to the field's colours and are painted
    in their frame first (:func:`inpaint_rest`), so that the NSA is painted, and blended, against
    the scene around it rather than the object's blurred ghost. Without ``filled`` the skip render
    keeps them.

    The reference frame: among the ``validate`` most frontal, largest views of the NSA
    (:func:`~nerase.inpaint.carry.choose_reference`), the one whose painting, carried into the other
    frames, best matches what their photos show on the hole's rim (:func:`_rim_error`: the hole is
    the NSA grown by ``grow``, and that margin is seen from some views); ``validate`` 1 (or no
    ``filled``) takes the most frontal one."""
    t0 = time.perf_counter()
    report: dict = {"method": method, "areas": []}
    names = [f.name for f in scene.frames]
    plans = []  # per NSA: reference, hole, homographies and regions in the other frames
    context = None
    for nsa, center in zip(nsas, object_centers, strict=True):
        poly3d = np.asarray(nsa["polygon_3d"], float).reshape(-1, 3)
        frame_polys = nsa.get("frame_polygons", {})
        if len(poly3d) < 3 or not frame_polys:
            log.warning("an object without a never-seen area: nothing to carry for it")
            report["areas"].append({"reference": None})
            continue
        normal = np.asarray(plane["normal"], float)
        if (np.asarray(center, float) - poly3d.mean(axis=0)) @ normal < 0:
            normal = -normal  # the side the object (and the cameras) are on
        ref, scores = choose_reference(scene, poly3d, normal, [i for i, n in enumerate(names) if n in frame_polys])
        offset = _offset(plane, normal)
        checked, planned = {}, {}
        if filled is not None and validate > 1:
            # the frontal candidates, judged by how their painting of the hole matches what the
            # other photos show at the hole's grown rim (seen by some views; its centre by none)
            if context is None:
                context, _ = inpaint_rest(list(skipped), masks, filled, method, model, radius)
            for cand in [int(k) for k in np.argsort(-scores)[:validate] if scores[k] > 0]:
                hole, carry = planned[cand] = _plan_carry(scene, cand, poly3d, normal, offset, grow, masks, filled)
                painted = inpaint(context[cand], hole, method, radius, model) if hole.any() else context[cand]
                checked[names[cand]] = _rim_error(scene, painted, hole, cand, carry, context, masks, filled)
            ref = names.index(min(checked, key=checked.get)) if checked else ref
        hole, carry = planned.get(ref) or _plan_carry(scene, ref, poly3d, normal, offset, grow, masks, filled)
        plans.append((ref, hole, carry, float(scores[ref]), checked))
    out = list(skipped)
    if filled is not None:  # what neither a photo nor a carried NSA fills: painted in its own frame
        known = [f.copy() for f in filled]
        for ref, hole, carry, *_ in plans:
            known[ref] |= hole
            for i, (_, region) in carry.items():
                known[i] |= region
        out, n = inpaint_rest(out, masks, known, method, model, radius)
        report.update(inpainted_rest_px=n)
    for ref, hole, carry, score, checked in plans:
        t1 = time.perf_counter()
        painted = inpaint(out[ref], hole, method, radius, model) if hole.any() else out[ref]
        area = {"reference": names[ref], "reference_score": score, "reference_hole_px": int(hole.sum()),
                "hole_grow": grow, "inpaint_seconds": time.perf_counter() - t1, "rim_error": checked}
        out[ref] = painted
        for i, (H, region) in tqdm(carry.items(), desc="carry", disable=not progress, mininterval=5.0):
            f = scene.frames[i]
            out[i] = poisson_blend(out[i], warp_patch(painted, H, (f.width, f.height)), region)
        area.update(carried_frames=len(carry), carried_px={names[i]: int(r.sum()) for i, (_, r) in carry.items()})
        report["areas"].append(area)
    first = next((a for a in report["areas"] if a.get("reference")), {"reference": None})
    report.update({k: v for k, v in first.items() if k != "carried_px"})
    report.update(seconds=time.perf_counter() - t0)
    return out, report


def _plan_carry(scene: Scene, ref: int, poly3d, normal, offset: float, grow: float, masks, filled):
    """The hole in frame ``ref`` (the NSA grown on the plane by ``grow``, inside the mask, minus
    what a photo filled) and, per other frame in front of the NSA, the homography and the region
    the hole lands on there."""
    fr = scene.frames[ref]
    hole = plane_region_mask(fr.K, fr.c2w, poly3d, normal, offset, grow, fr.width, fr.height) & dilate(masks[ref], 1)
    if filled is not None:  # what a photo showed there stays
        hole &= ~filled[ref]
    carry = {}
    for i, f in enumerate(scene.frames):
        if i == ref or not _in_front(poly3d, f.c2w):
            continue
        H = plane_homography(fr.K, fr.c2w, f.K, f.c2w, normal, offset)
        region = (warp_patch(hole.astype(np.float32), H, (f.width, f.height), border=0.0) > 0.5) & dilate(masks[i], 1)
        if filled is not None:
            region &= ~filled[i]
        if region.any():
            carry[i] = (H, region)
    return hole, carry


def _rim_error(scene: Scene, painted, hole, ref: int, carry: dict, context, masks, filled) -> float:
    """Mean absolute difference between ``painted`` (frame ``ref`` with its ``hole`` painted),
    carried by each frame's homography, and that frame's photo-filled pixels inside the carried
    hole: the part of the hole other views saw."""
    num = den = 0.0
    hole_f = hole.astype(np.float32)
    for i, (H, _) in carry.items():
        f = scene.frames[i]
        inside = (warp_patch(hole_f, H, (f.width, f.height), border=0.0) > 0.99) & filled[i] & masks[i]
        if inside.any():
            diff = np.abs(warp_patch(painted, H, (f.width, f.height)) - context[i]).mean(axis=2)
            num += float(diff[inside].sum())
            den += int(inside.sum())
    return num / den if den else float("inf")


def _in_front(points: np.ndarray, c2w: np.ndarray) -> bool:
    """Whether all ``points`` are in front of the camera (a plane homography is valid there)."""
    return bool((((points - c2w[:3, 3]) @ c2w[:3, 2]) > 1e-6).all())


def _offset(plane: dict, normal: np.ndarray) -> float:
    n0 = np.asarray(plane["normal"], float)
    return float(plane["offset"]) * (1.0 if n0 @ normal > 0 else -1.0)


def write_erased_scene(scene: Scene, images: list[np.ndarray], masks: list[np.ndarray], out_dir: str | Path,
                       report: dict, extra: dict | None = None) -> None:
    """A copy of the scene folder with ``images`` and the depth inside ``masks`` dropped; ``extra``
    (frame name -> {"rgb", "depth", "acc"} field renders) goes to ``field/NAME.npz``."""
    with atomic_dir(out_dir) as tmp:
        if extra:
            (tmp / "field").mkdir()
            for name, r in extra.items():
                np.savez_compressed(tmp / "field" / f"{name}.npz", **{k: r[k] for k in ("rgb", "depth", "acc")})
        for name in ("cameras.json", "import_report.json"):
            if (scene.root / name).is_file():
                shutil.copy2(scene.root / name, tmp / name)
        cams = read_json(scene.root / "cameras.json")
        for fr, img, m in zip(cams["frames"], images, masks, strict=True):
            p = tmp / fr["image"]
            p.parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)).save(p)
            if fr.get("depth"):
                d = np.load(scene.root / fr["depth"]).copy()
                d[m] = 0.0
                (tmp / fr["depth"]).parent.mkdir(parents=True, exist_ok=True)
                np.save(tmp / fr["depth"], d)
            for key in ("mask", "segm"):
                if fr.get(key) and (scene.root / fr[key]).is_file():
                    (tmp / fr[key]).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(scene.root / fr[key], tmp / fr[key])
        write_json(tmp / "inpaint_report.json", report)
