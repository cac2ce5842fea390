"""Carrying each inpainted never-seen area to every frame: the carry loop and its math.

NeRaser section 3.7: the NSA lies on the support plane, so a patch painted in one reference frame
maps into any other frame by the homography that plane induces between the two cameras
(:func:`nerase.camera.plane_homography`, derived there).

The warped patch is blended into the target frame by Poisson image editing
(:func:`~nerase.inpaint.poisson.poisson_blend`), so a patch painted under the reference frame's
lighting meets each frame's own colours without a seam.

:func:`carry_nsa` runs it all for every object of a scene, in three phases: per NSA a reference
frame (:func:`choose_reference`, then the candidates judged on the hole's rim, :func:`_rim_error`)
and its carry plan (:func:`_plan_carry`: the hole grown on the plane, :func:`plane_region_mask`, and
where it lands in every other frame); what nothing fills painted in its own frame
(:func:`~nerase.inpaint.per_frame.inpaint_rest`); each hole painted once and blended into the other
frames.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import cv2
import numpy as np
from tqdm import tqdm

from nerase.camera import camera_rays, plane_homography
from nerase.geometry.nsa import ON_PLANE_REL, points_in_polygon, project_polygon
from nerase.geometry.plane import PlaneFit
from nerase.inpaint.backends import inpaint
from nerase.inpaint.depth_carry import complete_depth
from nerase.inpaint.mosaic import frame_cells, ground_cell, look_up, open_air, plane_mosaic, square_around
from nerase.inpaint.patch import DEPTH_WEIGHT
from nerase.inpaint.per_frame import fully_masked_report, inpaint_rest
from nerase.inpaint.poisson import poisson_blend
from nerase.morphology import dilate
from nerase.scene import Scene

log = logging.getLogger("nerase.inpaint")


def warp_patch(image: np.ndarray, H: np.ndarray, size: tuple[int, int], border: float | None = None) -> np.ndarray:
    """``image`` (float HxW[xC]) warped by ``H`` into a ``size = (width, height)`` frame (bilinear);
    outside the source: its edge replicated, or the constant ``border``."""
    mode = {"borderMode": cv2.BORDER_REPLICATE} if border is None else {"borderMode": cv2.BORDER_CONSTANT, "borderValue": border}
    return cv2.warpPerspective(np.asarray(image, np.float32), np.asarray(H, np.float64), size, flags=cv2.INTER_LINEAR, **mode)


def polygon_mask(polygon: Sequence[Sequence[float]], width: int, height: int) -> np.ndarray:
    """Pixels (centres at integers) inside a polygon given in pixel coordinates."""
    poly = np.asarray(polygon, np.float64).reshape(-1, 2)
    out = np.zeros((height, width), bool)
    if len(poly) < 3:
        return out
    lo = np.clip(np.floor(poly.min(axis=0)).astype(int), 0, [width - 1, height - 1])
    hi = np.clip(np.ceil(poly.max(axis=0)).astype(int), 0, [width - 1, height - 1])
    vv, uu = np.mgrid[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
    inside = points_in_polygon(np.stack([uu.ravel(), vv.ravel()], axis=1), poly)
    out[vv.ravel()[inside], uu.ravel()[inside]] = True
    return out


def plane_region_mask(K, c2w, polygon_3d, normal, offset: float, grow: float, width: int, height: int) -> np.ndarray:
    """Pixels whose ray meets the plane ``normal . X + offset = 0`` (in front of the camera) within
    ``grow`` of the plane polygon ``polygon_3d`` (M, 3), or inside it.

    The region is grown ON THE PLANE, not in the image: grown in pixels, a region seen at a grazing
    angle reaches up off the plane into what stands behind it, which the plane's homography then
    carries to the wrong place in the other frames. The polygon is rasterized in the plane's own 2D
    coordinates (cells of ``grow / 8``, or 1/256 of its extent when ``grow`` is 0) and dilated by a
    disc of radius ``grow``; each pixel looks up its plane point there.
    """
    poly = np.asarray(polygon_3d, np.float64).reshape(-1, 3)
    out = np.zeros((height, width), bool)
    if len(poly) < 3:
        return out
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    p2 = np.stack([poly @ e1, poly @ e2], axis=1)
    extent = float(np.ptp(p2, axis=0).max())
    cell = grow / 8.0 if grow > 0 else extent / 256.0
    cell = max(cell, extent / 2048.0, 1e-9)
    lo = p2.min(axis=0) - grow - 2 * cell
    shape = np.ceil((p2.max(axis=0) + grow + 2 * cell - lo) / cell).astype(int) + 1
    grid = np.zeros((shape[1], shape[0]), np.uint8)
    cv2.fillPoly(grid, [np.round((p2 - lo) / cell).astype(np.int32)], 1)
    r = int(np.ceil(grow / cell))
    if r > 0:
        grid = cv2.dilate(grid, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    o, dirs, _ = camera_rays(K, c2w, width, height, dtype=np.float64)
    dirs = dirs.reshape(height, width, 3)
    o = o[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(o @ n + float(offset)) / (dirs @ n)
    hit = np.isfinite(t) & (t > 0)
    pts = o + dirs * np.where(hit, t, 0.0)[..., None]
    cu = np.round((pts @ e1 - lo[0]) / cell).astype(np.int64)
    cv = np.round((pts @ e2 - lo[1]) / cell).astype(np.int64)
    hit &= (cu >= 0) & (cu < shape[0]) & (cv >= 0) & (cv < shape[1])
    out[hit] = grid[cv[hit], cu[hit]] > 0
    return out


def choose_reference(scene, nsa_polygon: np.ndarray, normal: np.ndarray, frames: Sequence[int] | None = None):
    """The frame that sees the NSA most frontally and largest: max of (projected area x cos of view angle).

    ``nsa_polygon`` (M, 3) normalized world; the view angle is between the plane normal and the ray
    from the polygon's centre to the camera. Returns ``(index, scores)``; ``scores[i]`` is 0 for a
    frame that does not see the polygon (or sees it from below).
    """
    poly = np.asarray(nsa_polygon, np.float64).reshape(-1, 3)
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    centre = poly.mean(axis=0)
    frames = list(range(len(scene))) if frames is None else list(frames)
    scores = np.zeros(len(scene))
    for i in frames:
        fr = scene.frames[i]
        to_cam = fr.c2w[:3, 3] - centre
        cos = float(to_cam @ n / max(np.linalg.norm(to_cam), 1e-12))
        if cos <= 0:
            continue
        uv = project_polygon(poly, fr.K, fr.c2w, fr.width, fr.height)
        if len(uv) < 3:
            continue
        scores[i] = abs(cv2.contourArea(uv.astype(np.float32))) * cos
    if not scores.any():
        raise ValueError("choose_reference: no frame sees the never-seen area's polygon from above the plane")
    return int(np.argmax(scores)), scores


# --------------------------------------------------------------------------------------------
# the carry loop
# --------------------------------------------------------------------------------------------


class _CarryPlan(NamedTuple):
    """One NSA's plan: its reference frame, the hole painted there, per other frame the plane's
    homography and the region the hole lands on, the reference's frontal score, the rim error
    of each candidate judged (frame name -> error; empty when none was), and the NSA's polygon
    (M, 3) with the plane's normal (to the object's side) and offset."""

    ref: int
    hole: np.ndarray
    carry: dict[int, tuple[np.ndarray, np.ndarray]]
    score: float
    checked: dict[str, float]
    polygon: np.ndarray
    normal: np.ndarray
    offset: float


def plane_guide(K: np.ndarray, c2w: np.ndarray, region: np.ndarray, plane: PlaneFit,
                own: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """What a patch painter of a never-seen area is given: its depth guide, and where its patches
    may come from. The guide: inside ``region`` (the frame's mask with the hole) the support
    plane's z-depth along each pixel's ray (the area lies on it; where a ray misses the plane, the
    nearest such depth), outside the photo's own depth ``own`` (0, unknown, where None). The
    sources: the pixels outside ``region`` whose own depth puts them on the plane (within
    :data:`ON_PLANE_REL`), so that the footprint is painted from the support around it, never from
    what lies beside the support in the image (paving below a bench's edge); None (anywhere)
    without depth."""
    everywhere = np.ones(region.shape, bool)
    on_plane = complete_depth(K, c2w, np.zeros(region.shape), np.zeros(region.shape), everywhere,
                              (plane.normal, plane.offset))
    if own is None:
        return np.where(region, on_plane, 0.0), None
    own = np.asarray(own, np.float64)
    source = ~region & (own > 0) & (np.abs(own - on_plane) <= ON_PLANE_REL * on_plane)
    return np.where(region, on_plane, own), source


def carry_nsa(
    scene: Scene,
    skipped: list[np.ndarray],
    masks: list[np.ndarray],
    plane: PlaneFit,
    nsas: list[dict],
    object_centers: list[np.ndarray],
    method: str = "telea",
    model=None,
    radius: int = 5,
    grow: float = 0.0,
    filled: list[np.ndarray] | None = None,
    validate: int = 8,
    progress: bool = True,
    paint_rest: Callable | None = None,
    photo_depth: Callable[[int], np.ndarray | None] | None = None,
    depth_weight: float = DEPTH_WEIGHT,
    on_plane: bool = False,
) -> tuple[list[np.ndarray], dict]:
    """The full method: each object's NSA (``nsas``, as in ``nsa.json``; ``object_centers`` the
    matching box centres) painted once in its reference frame, carried to all frames by the plane
    homography and Poisson-blended into their skip renders; several objects one after the other.
    Returns the images and a report (``areas``: per NSA its reference frame and carried pixels;
    the first one's also at the top level).

    ``filled`` (per frame, the masked pixels :func:`~nerase.inpaint.reproject.reproject_fill`
    coloured from photos): the other masked pixels outside the carried NSAs are not trusted to the
    field's colours and are painted in their frame first
    (:func:`~nerase.inpaint.per_frame.inpaint_rest`), so that the NSA is painted, and blended,
    against the scene around it rather than the object's blurred ghost; ``paint_rest(images, masks,
    filled) -> (images, report)`` paints them instead where given (the carry by depth,
    :func:`~nerase.inpaint.depth_carry.carry_by_depth`: painted once, carried to the other frames).
    Without ``filled`` the skip render keeps them.

    The reference frame: among the ``validate`` most frontal, largest views of the NSA
    (:func:`choose_reference`), the one whose painting, carried into the other frames, best matches
    what their photos show on the hole's rim (:func:`_rim_error`: the hole is the NSA grown by
    ``grow``, and that margin is seen from some views); ``validate`` 1 (or no ``filled``) takes the
    most frontal one.

    The patch painter (``patch``) paints a never-seen area from patches of the support around it
    (where the photo's own depth, ``photo_depth(i)``, puts a pixel on the plane) and is guided by
    depth (its log-depth term weighing ``depth_weight``): :func:`plane_guide`.

    ``on_plane``: each never-seen area is painted in the support plane's rectified picture from
    every photo (:func:`paint_on_plane`) instead of in its reference frame, and blended into every
    frame from there, the reference frame too (no candidate references are judged: none is painted);
    where no photo gives it context (no depth to put pixels on the plane) its reference frame is
    painted as without."""
    t0 = time.perf_counter()
    on_plane = on_plane and photo_depth is not None
    if on_plane:
        validate = 1
    report: dict = {"method": method, "areas": []}
    names = [f.name for f in scene.frames]

    def paint(image: np.ndarray, hole: np.ndarray, i: int) -> np.ndarray:
        """``hole`` painted in frame ``i`` (2D); a frame without a hole as it is."""
        if not hole.any():
            return image
        if method == "patch":
            fr = scene.frames[i]
            guide, source = plane_guide(fr.K, fr.c2w, masks[i] | hole, plane, photo_depth(i) if photo_depth else None)
            return inpaint(image, hole, method, radius, model, depth=guide, depth_weight=depth_weight, source=source)
        return inpaint(image, hole, method, radius, model)

    @functools.cache
    def plane_views() -> tuple[list[np.ndarray], Callable[[int], np.ndarray | None]]:
        """The photos and each one's depth for the plane's pictures (read once for every NSA): the
        frame's own depth (its holes unknown: enough other frames see each cell), the field's only
        for a frame without any (rendering it for every frame costs 2 s each)."""
        photos = [scene.image(i) for i in range(len(scene))]

        @functools.cache
        def depth(i: int) -> np.ndarray | None:
            own = scene.depth(i, normalized=True)
            return own if own is not None else photo_depth(i)

        return photos, depth

    @functools.cache
    def context() -> list[np.ndarray]:
        """The skip renders with what no photo saw painted (once, when a candidate is first judged):
        what the candidate references are painted in."""
        return inpaint_rest(list(skipped), masks, filled, method, model, radius, warn=False)[0]

    plans = []  # per NSA: reference, hole, homographies and regions in the other frames
    for nsa, center in zip(nsas, object_centers, strict=True):
        plan = _plan_nsa(scene, names, nsa, center, plane, grow, masks, filled, validate, context, paint)
        if plan is None:
            report["areas"].append({"reference": None})
        else:
            plans.append(plan)
    out = list(skipped)
    if filled is not None:  # what neither a photo nor a carried NSA fills: painted in its own frame
        # painted together with the carried regions, from the photos' pixels only: the regions still
        # hold the field's skip-rendered colours, and painted around them the rest would take those
        # in and hand them to the Poisson blend as its boundary (the carried patch then shows the
        # field's colours at its rim); phase three overwrites the regions
        if paint_rest is None:
            out, _, whole = inpaint_rest(out, masks, filled, method, model, radius, names=names)
            report.update(inpainted_rest_px=_unknown_px(masks, _known(filled, plans), whole),
                          **fully_masked_report(whole, names))
        else:
            out, rest = paint_rest(out, masks, filled)
            report.update(rest=rest, **rest_summary(rest))
    for plan in plans:
        area = paint_on_plane(scene, out, plan, masks, plane_views(), method, model, radius, grow, progress) \
            if on_plane else None
        report["areas"].append(area or _paint_and_carry(scene, names, out, plan, grow, paint, progress))
    first = next((a for a in report["areas"] if a.get("reference")), {"reference": None})
    report.update({k: v for k, v in first.items() if k != "carried_px"})
    report.update(seconds=time.perf_counter() - t0)
    return out, report


def rest_summary(rest: dict) -> dict:
    """The top-level report entries of a rest painter's report (:func:`~nerase.inpaint.depth_carry.carry_by_depth`):
    the pixels left to each frame's own painting and the frames masked all over, as the per-frame
    painting reports them."""
    return {k: rest[k] for k in ("inpainted_rest_px", "frames_fully_masked", "fully_masked_frames") if k in rest}


def _plan_nsa(scene: Scene, names: list[str], nsa: dict, center, plane: PlaneFit, grow: float, masks, filled,
              validate: int, context: Callable[[], list[np.ndarray]], paint) -> _CarryPlan | None:
    """Phase one, for one NSA: its reference frame (the most frontal view, or with ``filled`` and
    ``validate`` > 1 the candidate with the least rim error) and the carry plan from it; None (and a
    warning) for an object without a never-seen area."""
    poly3d = np.asarray(nsa["polygon_3d"], float).reshape(-1, 3)
    frame_polys = nsa.get("frame_polygons", {})
    if len(poly3d) < 3 or not frame_polys:
        log.warning("an object without a never-seen area: nothing to carry for it")
        return None
    normal = np.asarray(plane.normal, float)
    if (np.asarray(center, float) - poly3d.mean(axis=0)) @ normal < 0:
        normal = -normal  # the side the object (and the cameras) are on
    ref, scores = choose_reference(scene, poly3d, normal, [i for i, n in enumerate(names) if n in frame_polys])
    offset = _offset(plane, normal)
    checked, planned = {}, {}
    if filled is not None and validate > 1:
        # the frontal candidates, judged by how their painting of the hole matches what the
        # other photos show at the hole's grown rim (seen by some views; its centre by none)
        ctx = context()
        for cand in [int(k) for k in np.argsort(-scores)[:validate] if scores[k] > 0]:
            hole, carry = planned[cand] = _plan_carry(scene, cand, poly3d, normal, offset, grow, masks, filled)
            checked[names[cand]] = _rim_error(scene, paint(ctx[cand], hole, cand), hole, cand, carry, ctx, masks, filled)
        ref = names.index(min(checked, key=checked.get)) if checked else ref
    hole, carry = planned.get(ref) or _plan_carry(scene, ref, poly3d, normal, offset, grow, masks, filled)
    return _CarryPlan(ref, hole, carry, float(scores[ref]), checked, poly3d, normal, offset)


def _known(filled: list[np.ndarray], plans: list[_CarryPlan]) -> list[np.ndarray]:
    """Phase two's mask per frame: the pixels a photo filled or a carried NSA will cover."""
    known = [f.copy() for f in filled]
    for ref, hole, carry, *_ in plans:
        known[ref] |= hole
        for i, (_, region) in carry.items():
            known[i] |= region
    return known


def _unknown_px(masks: list[np.ndarray], known: list[np.ndarray], skipped_frames: list[int]) -> int:
    """The masked pixels nothing but the rest painting fills (``known``: :func:`_known`), in the
    frames it painted (not ``skipped_frames``)."""
    return sum(int((m & ~k).sum()) for i, (m, k) in enumerate(zip(masks, known, strict=True)) if i not in skipped_frames)


def _paint_and_carry(scene: Scene, names: list[str], out: list[np.ndarray], plan: _CarryPlan, grow: float, paint,
                     progress: bool) -> dict:
    """Phase three, for one NSA: its hole painted once in the reference frame of ``out`` and, carried
    by each homography, Poisson-blended into the other frames (``out`` is updated in place).
    Returns the NSA's report."""
    ref, hole, carry, score, checked, *_ = plan
    t1 = time.perf_counter()
    painted = paint(out[ref], hole, ref)
    area = {"reference": names[ref], "reference_score": score, "reference_hole_px": int(hole.sum()),
            "hole_grow": grow, "inpaint_seconds": time.perf_counter() - t1, "rim_error": checked}
    out[ref] = painted
    for i, (H, region) in tqdm(carry.items(), desc="carry", disable=not progress, mininterval=5.0):
        f = scene.frames[i]
        out[i] = poisson_blend(out[i], warp_patch(painted, H, (f.width, f.height)), region)
    area.update(carried_frames=len(carry), carried_px={names[i]: int(r.sum()) for i, (_, r) in carry.items()})
    return area


#: The plane's picture reaches this many times the never-seen area's radius beyond it (context for
#: the painter), at least PLANE_CONTEXT_CELLS cells.
PLANE_CONTEXT, PLANE_CONTEXT_CELLS = 1.0, 16


def paint_on_plane(scene: Scene, out: list[np.ndarray], plan: _CarryPlan, masks: list[np.ndarray],
                   views: tuple[list[np.ndarray], Callable[[int], np.ndarray | None]], method: str, model,
                   radius: int, grow: float, progress: bool = False) -> dict | None:
    """Phase three for one NSA, painted on the plane: a square of the support around the NSA
    (:func:`~nerase.inpaint.mosaic.square_around`, :data:`PLANE_CONTEXT` times its radius beyond
    it, cells a pixel's footprint across) pictured from every photo
    (:func:`~nerase.inpaint.mosaic.plane_mosaic` of ``views``, the photos and ``depth(i)``: the
    median of the frames whose depth puts the pixel on the plane, off the masks), its unseen cells painted once
    (the never-seen area among them; :func:`plane_picture`: the patches from the support only), and
    every frame's region of the hole (the reference's hole, the carried regions) filled from that
    picture along each pixel's ray and Poisson-blended in, but where the ray meets the plane past
    the support's end (those pixels keep the frame's own painting). ``out`` is updated in place. Returns the
    NSA's report (``plane_unseen_cells``: neither seen on the plane nor past the support's end;
    ``plane_air_cells``: past it; ``off_support_px``: the hole pixels left to their frame's painting
    for that), or None (nothing changed) when no photo sees the square's support on the plane
    (or all it sees there is past the support's end)."""
    t1 = time.perf_counter()
    frames = scene.frames
    Ks, c2ws = [f.K for f in frames], [f.c2w for f in frames]
    centre = plan.polygon.mean(axis=0)
    cell = ground_cell(Ks, c2ws, centre)
    r = float(np.linalg.norm(plan.polygon - centre, axis=1).max())
    sq = square_around(plan.polygon, plan.normal, plan.offset, cell,
                       max(PLANE_CONTEXT * r, PLANE_CONTEXT_CELLS * cell) + grow)
    photos, depth = views
    mosaic, count, past = plane_mosaic(sq, photos, Ks, c2ws, depth, masks)
    painted, support, air = plane_picture(mosaic, count, past, method, radius, model)
    if not support.any():
        log.warning("the never-seen area's support is seen on the plane by no photo (or only past its end): "
                    "painted in its reference frame")
        return None
    regions = {plan.ref: plan.hole, **{i: region for i, (_, region) in plan.carry.items()}}
    carried, off_support = {}, 0
    for i, region in tqdm(regions.items(), desc="carry from the plane", disable=not progress, mininterval=5.0):
        f = frames[i]
        cells, _, hit = frame_cells(sq, f.K, f.c2w, f.width, f.height)
        colours = look_up(painted, cells)
        beyond = look_up(air.astype(np.float32), cells) > 0.5  # past the support's end: left as painted in the frame
        ok = region & hit & np.isfinite(colours[..., 0])
        off_support += int((ok & beyond).sum())
        ok &= ~beyond
        if ok.any():
            source = np.where(np.isfinite(colours), colours, out[i])
            out[i] = poisson_blend(out[i], source, ok)
        carried[scene.names[i]] = int(ok.sum())
    return {"reference": scene.names[plan.ref], "reference_score": plan.score, "reference_hole_px": int(plan.hole.sum()),
            "hole_grow": grow, "painted_on": "plane", "plane_cells": sq.size, "plane_cell": sq.cell,
            "plane_unseen_cells": int((~support & ~air).sum()), "plane_air_cells": int(air.sum()),
            "off_support_px": off_support, "plane_views_median": float(np.median(count[support])),
            "inpaint_seconds": time.perf_counter() - t1, "rim_error": plan.checked,
            "carried_frames": len(carried) - 1, "carried_px": carried}


def plane_picture(mosaic: np.ndarray, count: np.ndarray, past: np.ndarray, method: str, radius: int = 5,
                  model=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The support's picture (:func:`~nerase.inpaint.mosaic.plane_mosaic`'s ``mosaic`` in 0-255 and
    its counts) with every cell that is not the support painted (float 0-1), which cells are the
    support (seen on the plane, not :func:`~nerase.inpaint.mosaic.open_air`) and which are past its
    end. Patches come from the support only: past its end (a bench's back edge, a table's rim) the
    few colours a smoothed depth puts on the plane are a wall's or a floor's."""
    air = open_air(count, past)
    support = np.isfinite(mosaic[..., 0]) & ~air
    picture = np.where(support[..., None], mosaic / 255.0, 0.0).astype(np.float32)
    if not support.any() or support.all():
        return picture, support, air
    return inpaint(picture, ~support, method, radius, model, source=support), support, air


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


def _offset(plane: PlaneFit, normal: np.ndarray) -> float:
    """The offset of ``plane`` written with ``normal``, which is its normal or the flipped one."""
    n0 = np.asarray(plane.normal, float)
    return float(plane.offset) * (1.0 if n0 @ normal > 0 else -1.0)

