"""What no photo saw behind the object, painted once and carried to the other frames by depth.

The reprojection (:mod:`nerase.inpaint.reproject`) fills a masked pixel from another photo where
one saw the surface behind the object; the never-seen footprint is painted once and carried by the
plane's homography (:mod:`nerase.inpaint.carry`). On a forward-facing capture most of the hole is
neither: the hedge and bench behind the box are seen by no photo, and painting them in each frame
on its own gives each frame its own guess, which stage two averages into a ghost.

:func:`carry_by_depth` paints that rest once and carries it, as reference-guided NeRF inpainting
does (Mirzaei et al. 2023):

1. **depth inside the hole** (:func:`complete_depth`): the skip render's depth (the stage-one
   field with the object skipped: what lies behind it) where the field is opaque there, else
   where the pixel's ray meets the support plane in front of the camera, else the nearest depth
   the hole has;
2. **references**: the frame with the most unfilled pixels is painted (its whole unfilled part,
   with the chosen 2D inpainter); every other frame takes, for each of its unfilled pixels, the
   reference's painting at the point its depth lifts it to, where the reference sees that point
   (inside the reference's painted region, its depth there within ``DEPTH_TOL_REL``: not
   occluded; :func:`pull_from_reference`); then the frame with the most pixels still uncovered is
   the next reference, up to ``max_refs`` (while it has at least ``MIN_REF_SHARE`` of the first
   reference's hole left);
3. each frame's carried pixels take the reference's colours shifted by the two photos'
   exposure difference (:func:`exposure_shift`: at the same points of a ring around the hole);
   what no reference reaches is then painted in its own frame, around the carried pixels
   (:func:`~nerase.inpaint.per_frame.inpaint_rest`).

The painter is whatever the scene's ``removal.inpaint`` says (OpenCV, a user's ONNX model): the
carry is the method's, not the painter's.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np
from scipy.ndimage import distance_transform_edt

from nerase.camera import camera_rays, in_image, lift_depth, project_points, sample_bilinear
from nerase.inpaint.backends import inpaint
from nerase.inpaint.patch import DEPTH_WEIGHT
from nerase.inpaint.per_frame import fully_masked_report, inpaint_rest
from nerase.morphology import dilate
from nerase.scene import Scene

log = logging.getLogger("nerase.inpaint")

#: A carried point is seen by the reference when its depth there is within this share of the
#: reference's own depth at that pixel (else something nearer occludes it there).
DEPTH_TOL_REL = 0.03
#: The skip render's depth is trusted where its opacity is at least this.
MIN_ACC = 0.5
#: The ring around the hole whose photo pixels measure two photos' exposure difference (pixels).
RING_PX = 4
#: References at most, and the fewest pixels still uncovered a further one must have (a share of
#: the first reference's hole).
MAX_REFS, MIN_REF_SHARE = 3, 0.05


def complete_depth(K: np.ndarray, c2w: np.ndarray, depth: np.ndarray, acc: np.ndarray, hole: np.ndarray,
                   plane: tuple[np.ndarray, float] | None = None) -> np.ndarray:
    """The z-depth at ``hole``'s pixels (0 elsewhere): ``depth`` where ``acc >= MIN_ACC`` and the
    depth is positive, else the support ``plane`` (``(normal, offset)``, ``normal . x + offset =
    0``) along the pixel's ray where it meets it in front of the camera, else the nearest such
    depth in the hole; all zeros when the hole has none."""
    h, w = hole.shape
    z = np.where(hole & (acc >= MIN_ACC) & (depth > 0) & np.isfinite(depth), depth, 0.0).astype(np.float64)
    need = hole & (z <= 0)
    if need.any() and plane is not None:
        vs, us = np.nonzero(need)
        o, d, zscale = camera_rays(K, c2w, w, h, pixels=np.stack([us, vs], axis=1), dtype=np.float64)
        n, off = np.asarray(plane[0], np.float64), float(plane[1])
        denom = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -(o @ n + off) / denom
        ok = np.isfinite(t) & (t > 0)
        z[vs[ok], us[ok]] = t[ok] * zscale[ok]  # ray distance to z-depth
        need = hole & (z <= 0)
    if need.any() and (z > 0).any():
        z[need] = nearest_depth(z)[need]
    return np.where(hole, z, 0.0)


def nearest_depth(depth: np.ndarray) -> np.ndarray:
    """``depth`` with every pixel its nearest positive depth (all zeros where it has none)."""
    if not (depth > 0).any():
        return np.zeros_like(depth)
    _, (iv, iu) = distance_transform_edt(depth <= 0, return_indices=True)
    return depth[iv, iu]


def pull_from_reference(K_t, c2w_t, depth_t: np.ndarray, where: np.ndarray, K_r, c2w_r, depth_r: np.ndarray | None,
                        painted_r: np.ndarray, region_r: np.ndarray,
                        tol_rel: float = DEPTH_TOL_REL) -> tuple[np.ndarray, np.ndarray]:
    """For the target frame's pixels ``where`` (lifted by its z-depth ``depth_t``), the reference's
    painting ``painted_r`` at the point they lift to, and whether the reference sees it there: in
    front of it, on its image, inside its painted ``region_r`` and within ``tol_rel`` of its depth
    ``depth_r`` (not occluded; None: not checked). Returns the colours (N, 3) and the mask (N,),
    N = ``where.sum()``."""
    vs, us = np.nonzero(where)
    z = depth_t[vs, us].astype(np.float64)
    pts = lift_depth(z, K_t, c2w_t, us.astype(np.float64), vs.astype(np.float64))
    uv, zr = project_points(pts, K_r, c2w_r)
    h, w = region_r.shape
    ok = (z > 0) & (zr > 0) & in_image(uv, w, h)
    ui = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, w - 1)
    vi = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, h - 1)
    ok &= region_r[vi, ui]
    if depth_r is not None:
        dr = depth_r[vi, ui].astype(np.float64)
        ok &= (dr > 0) & (np.abs(zr - dr) <= tol_rel * dr)
    colours = np.stack([sample_bilinear(painted_r[..., c], uv) for c in range(painted_r.shape[2])], axis=1)
    return colours, ok


def exposure_shift(K_t, c2w_t, image_t: np.ndarray, mask_t: np.ndarray, near_t: np.ndarray, K_r, c2w_r,
                   image_r: np.ndarray, mask_r: np.ndarray, ring_px: int = RING_PX) -> np.ndarray:
    """The per-channel median of ``image_t - image_r`` at the same points, over a ring of
    ``ring_px`` pixels around the target's mask ``mask_t`` (photo pixels), lifted by the depth of
    the hole next to them (``near_t``: :func:`nearest_depth` of the hole's) and seen by the
    reference outside its own mask ``mask_r``: the two photos' exposure difference; zero where no
    ring pixel lands there."""
    ring = dilate(mask_t, ring_px) & ~mask_t
    if not ring.any() or not (near_t > 0).any():
        return np.zeros(3, np.float32)
    cols, ok = pull_from_reference(K_t, c2w_t, near_t, ring, K_r, c2w_r, None, image_r, ~mask_r)
    if not ok.any():
        return np.zeros(3, np.float32)
    vs, us = np.nonzero(ring)
    return np.median(image_t[vs[ok], us[ok]] - cols[ok], axis=0).astype(np.float32)


def _paste(image: np.ndarray, colour: np.ndarray, where: np.ndarray) -> np.ndarray:
    """``image`` with ``colour`` (clipped to [0, 1]) at ``where``."""
    return np.where(where[..., None], np.clip(colour, 0.0, 1.0), image).astype(np.float32)


def _guide(hole_depth: np.ndarray, mask: np.ndarray, photo_depth, i: int) -> np.ndarray:
    """A frame's depth for a depth-aware painter: the completed depth inside its mask, its own
    outside (0 where it has none)."""
    own = photo_depth(i) if photo_depth is not None else None
    outside = np.zeros(mask.shape) if own is None else np.asarray(own, np.float64)
    return np.where(mask, hole_depth, outside)


def carry_by_depth(scene: Scene, images: list[np.ndarray], masks: list[np.ndarray], filled: list[np.ndarray],
                   renders: dict[int, dict], plane: tuple[np.ndarray, float] | None, method: str = "telea",
                   model=None, radius: int = 5, max_refs: int = MAX_REFS, names: list[str] | None = None,
                   photo_depth: Callable[[int], np.ndarray | None] | None = None,
                   depth_weight: float = DEPTH_WEIGHT) -> tuple[list[np.ndarray], dict]:
    """The masked pixels outside ``filled`` painted once in up to ``max_refs`` reference frames and
    carried to the others by depth (module docstring); what none reaches painted in its own frame.

    ``renders``: per frame index with a mask, the skip render (``depth``, ``acc``); ``plane``
    ``(normal, offset)`` or None; ``photo_depth(i)``: frame ``i``'s own z-depth (None: none), with the
    hole's completed depth the guide of a depth-aware painter (``patch``, its log-depth term weighing
    ``depth_weight``). Returns the images (float HxWx3 in [0, 1]) and the report:
    ``references`` (the frames painted, in order), ``depth_carried_px`` (per target frame),
    ``depth_carried_share`` (of the unfilled pixels), ``inpainted_rest_px`` and ``seconds``."""
    t0 = time.perf_counter()
    names = names or [f.name for f in scene.frames]
    out = [np.asarray(im, np.float32).copy() for im in images]
    rest = [m & ~f for m, f in zip(masks, filled, strict=True)]
    total = sum(int(r.sum()) for r in rest)
    depth = {}
    for i, r in enumerate(rest):
        if r.any() and i in renders:
            fr = scene.frames[i]
            depth[i] = complete_depth(fr.K, fr.c2w, np.asarray(renders[i]["depth"]), np.asarray(renders[i]["acc"]),
                                      masks[i], plane)
    covered = [np.zeros_like(r) for r in rest]
    colour = [np.zeros(im.shape, np.float32) for im in out]
    refs: list[int] = []
    carried_to: dict[int, int] = {}  # per frame, the pixels other references' paintings cover
    near: dict[int, np.ndarray] = {}  # per frame, its hole's depth spread to every pixel (once)
    first = 0  # the first reference's hole
    while len(refs) < max_refs and total:
        left = [int((r & ~c).sum()) if i not in refs and i in depth else 0 for i, (r, c) in enumerate(zip(rest, covered, strict=True))]
        ref = int(np.argmax(left))
        if left[ref] == 0 or (refs and left[ref] < MIN_REF_SHARE * first) or (rest[ref] & ~covered[ref]).all():
            break
        first = first or left[ref]
        # what the earlier references carried here first: it stays, and the painting continues it
        out[ref] = _paste(out[ref], colour[ref], covered[ref])
        hole = rest[ref] & ~covered[ref]
        painted = inpaint(out[ref], hole, method, radius, model, depth=_guide(depth[ref], masks[ref], photo_depth, ref),
                          depth_weight=depth_weight)
        out[ref] = np.where(hole[..., None], painted, out[ref]).astype(np.float32)
        carried_into_ref = int(covered[ref].sum())
        if carried_into_ref:
            carried_to[ref] = carried_into_ref
        covered[ref] |= hole
        refs.append(ref)
        fr = scene.frames[ref]
        for i in depth:
            if i in refs:
                continue
            want = rest[i] & ~covered[i]
            if not want.any():
                continue
            f = scene.frames[i]
            cols, ok = pull_from_reference(f.K, f.c2w, depth[i], want, fr.K, fr.c2w, depth[ref], out[ref], hole)
            if not ok.any():
                continue
            # the reference's exposure made this frame's (the photos' difference around the hole)
            if i not in near:
                near[i] = nearest_depth(depth[i])
            shift = exposure_shift(f.K, f.c2w, out[i], masks[i], near[i], fr.K, fr.c2w, out[ref], masks[ref])
            vs, us = np.nonzero(want)
            colour[i][vs[ok], us[ok]] = cols[ok] + shift
            covered[i][vs[ok], us[ok]] = True
    known = [f | c for f, c in zip(filled, covered, strict=True)]
    for i in range(len(out)):
        if i in refs or not covered[i].any():
            continue
        carried_to[i] = int(covered[i].sum())
        out[i] = _paste(out[i], colour[i], covered[i])
    carried = {names[i]: n for i, n in sorted(carried_to.items())}
    out, n, whole = inpaint_rest(out, masks, known, method, model, radius, names=names)
    report = {"references": [names[r] for r in refs], "depth_carried_px": carried,
              "depth_carried_share": sum(int(c.sum()) for c in covered) / total if total else 0.0,
              "inpainted_rest_px": n, "seconds": time.perf_counter() - t0, **fully_masked_report(whole, names)}
    log.info("what no photo saw: painted in %s and carried by depth to %d frame(s); %.0f %% of it painted once, "
             "%d pixel(s) left to each frame's own painting", ", ".join(report["references"]) or "no frame", len(carried),
             100 * report["depth_carried_share"], n)
    return out, report
