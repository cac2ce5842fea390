"""The removal-geometry step: plane, occupancy, box and never-seen area files of a scene.

The records it writes are :mod:`nerase.geometry.records` (which also reads them back).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import replace

import numpy as np

from nerase.field.render import field_depth
from nerase.geometry.box import principal_axes_box, unrectified_boxes
from nerase.geometry.nsa import never_seen_area
from nerase.geometry.occupancy import vote_occupancy
from nerase.geometry.plane import fit_plane, plane_through_points
from nerase.geometry.plot import draw_geometry
from nerase.geometry.ply import write_ply
from nerase.geometry.records import (
    box_record,
    no_nsa_record,
    no_plane_record,
    nsa_record,
    objects_record,
    plane_record,
)
from nerase.geometry.seen_box import fit_seen_box, hull_open
from nerase.geometry.support_points import SupportPoints, lift_clicks, region_points, sample_support_points
from nerase.geometry.support_search import contact, describe, object_points, object_radius, search_support_plane
from nerase.io import InputError, atomic_dir, write_json
from nerase.morphology import erode
from nerase.scene import Scene, load_masks, open_scene

log = logging.getLogger("nerase.geometry")

#: Masks over several objects: an occupied component counts as an object (its own box and NSA)
#: when it has at least this fraction of the largest one's vertices; smaller ones are stray votes.
MIN_OBJECT_FRACTION = 0.05


def removal_geometry(scene_dir, masks_dir, out_dir, checkpoint=None, tau: float = 0.9, margin: float = 0.0,
                     plane_mode: str = "fit", depth: str = "sensor", depth_dir=None, mask_dilation_px: int = 0) -> dict:
    """Write ``plane.json``, ``occupancy.ply`` (occupied vertices, source world), ``box.json``,
    ``nsa.json``, ``box_pca.json`` and ``nsa_pca.json`` (the occupancy's principal-axes boxes and
    their never-seen areas: the removal table's baseline d) and ``geometry.png`` (all in
    normalized coordinates plus source-world copies).

    ``plane_mode={"frame": NAME, "points": [[u, v]] * 3}`` (scene option ``geometry: {plane: {...}}``,
    the last resort where no fit finds the plane): the plane through the three clicked pixels of
    that training frame, lifted by the depth (``plane.json``'s ``mode`` is ``clicked``).
    ``plane_mode="none"`` (scene option ``geometry: {plane: none}``, for objects with no support
    plane the depth can show, e.g. a statue on a plinth seen from the front): no plane is fitted,
    the box follows the occupancy's principal axes, and there is no never-seen area to carry
    (``plane.json`` and ``nsa.json`` say so; the erase step then inpaints what no photo saw per frame).

    Only the scene's training frames are read (:meth:`~nerase.scene.Scene.training`): their images,
    depth and poses. ``masks_dir`` is the mask step's output: a mask for every training frame, at
    the frame's size; a frame without one is an :class:`~nerase.io.InputError` naming the missing file.
    ``depth`` / ``depth_dir``: the depth the plane, the occupancy and the never-seen area use
    (:func:`~nerase.scene.open_scene`: the capture's, the depth step's estimate); a scene without
    depth takes the stage-one field's rendered depth (``checkpoint``).

    ``mask_dilation_px``: how far the mask step grew the object's masks (its ``dilation_px``, a
    margin for erasing). The occupancy votes with the masks shrunk back by it (the object's own
    silhouettes, up to gaps narrower than the dilation, :func:`object_silhouettes`): a grown mask
    grows the visual hull by its margin's footprint on every side wherever no depth carves it away
    (a box 10 % too large each way on the grazing sim without depth). The plane's support points
    and the never-seen area keep the grown masks: for them more cover is the safe side.
    """
    clicks = plane_mode if isinstance(plane_mode, dict) else None
    if clicks is None and plane_mode not in ("fit", "none"):
        raise ValueError(f"plane_mode must be fit, none or {{frame, points}}, got {plane_mode!r}")
    # the training frames alone (held-out views reach nothing but the scoring), each with the mask
    # step's mask: a missing mask or one of another size is an error naming the file, not a frame
    # silently left out
    scene = open_scene(scene_dir, depth, depth_dir).training()
    masks = load_masks(scene, masks_dir, strict=True)
    if not any(m.any() for m in masks):
        raise InputError(f"{masks_dir}: no frame has an object mask")
    silhouettes = object_silhouettes(masks, mask_dilation_px)
    sensor = all(f.depth is not None for f in scene.frames)  # the scene's depth maps (sensor or estimated)
    if not sensor and checkpoint is None:
        raise InputError(f"{scene.root}: no depth (depth_source {depth}) and no stage-one field to take depth from")
    source = _depth_source(scene, sensor)
    depth = _map_depth(scene) if sensor else field_depth(scene, checkpoint)
    if plane_mode == "none":
        return _geometry_without_plane(scene, masks, silhouettes, out_dir, depth, source, tau, margin)
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    obj = _object_surface(scene, silhouettes, depth)
    support, plane, found = _support_plane(scene, masks, depth, source, obj, clicks)
    t["plane_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    voted = vote_occupancy(scene, silhouettes, tau=tau, depth=depth)
    objects = voted.components(MIN_OBJECT_FRACTION)  # masks over several objects: one box each
    grid = replace(voted, occupied=np.logical_or.reduce([g.occupied for g in objects]))
    t["occupancy_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cameras = np.array([f.c2w[:3, 3] for f in scene.frames])
    fitted = [object_box(g, obj, plane, cameras, margin) for g in objects]  # on the cameras' side
    boxes = [b for b, _ in fitted]
    t["box_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nsas = [never_seen_area(scene, b, plane, masks=masks, depth=depth) for b in boxes]
    t["nsa_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # baseline (d) of the removal table: the same occupancy's principal-axes boxes, not on the plane
    pca_boxes = unrectified_boxes(grid.occupied_points, boxes, 0.0)
    pca_nsas = [never_seen_area(scene, b, plane, masks=masks, depth=depth) for b in pca_boxes]
    t["principal_axes_s"] = time.perf_counter() - t0
    inside = box_holds_object(obj, boxes, grid.voxel)
    s = scene.scale
    box, nsa = boxes[0], nsas[0]
    with atomic_dir(out_dir) as tmp:
        record = {**plane_record(scene, plane, source), **found}
        if clicks is not None:
            record.update(mode="clicked", clicks={"frame": clicks["frame"], "points": clicks["points"]})
        write_json(tmp / "plane.json", record)
        write_ply(tmp / "occupancy.ply", scene.to_world(grid.occupied_points))
        for name, records in (
            ("box", [{**box_record(scene, b, g), "object_depth_inside": inside, "fit": how}
                     for (b, how), g in zip(fitted, objects, strict=True)]),
            ("nsa", [nsa_record(scene, a) for a in nsas]),
            ("box_pca", [{**box_record(scene, b, g), "rectified": False} for b, g in zip(pca_boxes, objects, strict=True)]),
            ("nsa_pca", [nsa_record(scene, a) for a in pca_nsas]),
        ):
            write_json(tmp / f"{name}.json", objects_record(records))
        i = _best_masked_frame(masks)
        fr = scene.frames[i]
        draw_geometry(scene.image(i), fr.K, fr.c2w, plane, box, nsa, points=support.points[support.frame == i],
                      path=tmp / "geometry.png", more_boxes=boxes[1:], more_nsas=nsas[1:])
    return {"timing_s": t, "plane_confidence": plane.confidence, "objects": len(boxes), "object_depth_inside": inside,
            "nsa_area_world_m2": nsa.area / s**2, "nsa_areas_world_m2": [a.area / s**2 for a in nsas],
            "box_half_extents_world": (np.asarray(box.half_extents) / s).tolist(), "depth": source}


def object_box(grid, obj: np.ndarray | str, plane, cameras: np.ndarray, margin: float):
    """One object's box and how it was fitted (``box.json``'s ``fit``): :func:`fit_seen_box` of its
    occupancy ``grid`` (one component; whether it is open, :func:`hull_open`) and the object's surface
    points ``obj`` (:func:`_object_surface`; none where it is a reason), grown by ``margin`` on its
    sides and top."""
    surface = None if isinstance(obj, str) else obj
    box, how = fit_seen_box(grid.occupied_points, surface, plane, cameras, margin, open_hull=hull_open(grid, plane))
    if how["unseen_sides"]:
        log.info("box: no camera sees its %s side(s); fitted to the %s (%s)", "/".join(how["unseen_sides"]), how["fit"],
                 how.get("orientation", "occupancy orientation"))
    return box, how


#: The boxes should hold at least this share of the depth inside the masks (the object's visible
#: surface), within INSIDE_TOL of the box's largest half extent (noisy depth); a warning below.
MIN_INSIDE, INSIDE_TOL = 0.8, 0.1


def _object_surface(scene: Scene, silhouettes, depth) -> np.ndarray | str:
    """The object's surface points (:func:`~nerase.geometry.support_search.object_points` of its
    silhouettes), read once for the plane's contact check, the search around the object and the box
    check; or why there are none (the message)."""
    try:
        return object_points(scene, silhouettes, depth)
    except InputError as exc:  # no depth on the object: nothing to check a plane or a box against
        return str(exc)


def box_holds_object(obj: np.ndarray | str, boxes, voxel: float) -> float | None:
    """The share of the object's surface points ``obj`` (:func:`_object_surface`) that lie inside
    one of ``boxes`` grown by a voxel or ``INSIDE_TOL`` of its size; a warning below ``MIN_INSIDE``
    (the box misses the object), None without such points (``obj`` says why)."""
    if isinstance(obj, str):
        log.info("box check skipped: %s", obj)
        return None
    pts = obj
    hit = np.zeros(len(pts), bool)
    for b in boxes:
        local = (pts - np.asarray(b.center)) @ np.asarray(b.axes).T
        half = np.asarray(b.half_extents)
        hit |= np.all(np.abs(local) <= half + max(voxel, INSIDE_TOL * float(half.max())), axis=1)
    share = float(hit.mean())
    if share < MIN_INSIDE:
        log.warning("the box holds only %.0f %% of the object's depth points (the depth inside its masks): it misses the "
                    "object; see geometry.png", 100 * share)
    return share


def _map_depth(scene: Scene):
    """depth_fn(i) -> the scene's normalized depth map, each read once: the plane, the occupancy and
    every never-seen area (one per box and principal-axes box) share the reads."""
    return functools.cache(lambda i: scene.depth(i, normalized=True))


def _depth_source(scene: Scene, maps: bool) -> str:
    """What the geometry's depth is, for its records: ``sensor``, ``estimated`` (the depth step's
    multi-view depth) or ``stage-one field`` (its rendered depth)."""
    return scene.depth_origin if maps else "stage-one field"


def _best_masked_frame(masks) -> int:
    """The frame the picture is drawn over: the one with the largest mask."""
    return int(np.argmax([m.sum() if m is not None else -1 for m in masks]))


def _support_plane(scene: Scene, masks, depth, source: str, obj: np.ndarray | str, clicks: dict | None = None):
    """The support points, the plane and what ``plane.json`` says of how it was found.

    With ``clicks``: the plane fitted to the depth of the region the three clicked pixels span
    (:func:`_clicked_plane`). Else the side-region fit (:func:`sample_support_points`, NeRaser's
    sampling) where it finds a plane that touches the object
    (:func:`~nerase.geometry.support_search.contact`); where it finds none, or one the object does
    not touch (the ground below a bench, the bench's front face), the plane found in 3D around the
    object (:func:`~nerase.geometry.support_search.search_support_plane`). Every normal points
    toward the mean camera centre. Where the search finds none either, a side-region plane the
    object does not touch is kept with a warning (``contact.touches`` false in ``plane.json``); an
    :class:`~nerase.io.InputError` saying why and what the user can do when there is no plane at all."""
    toward = np.mean([f.c2w[:3, 3] for f in scene.frames], axis=0)
    if clicks is not None:
        return _clicked_plane(scene, clicks, masks, depth, toward)
    support = sample_support_points(scene, masks, depth)
    regions = sorted(set(support.regions.values())) if getattr(support, "regions", None) else []
    obj, no_object = (None, obj) if isinstance(obj, str) else (obj, None)  # no depth on the object: no check, no search
    kept = None  # a side-region plane the object does not touch: kept, with a warning, when the search finds none
    try:
        plane = fit_plane(support.points).oriented_toward(toward)
    except InputError as exc:
        refused = (f"the side-region fit ({len(support.points)} points sampled in the {'/'.join(regions) or 'side'} "
                   f"region(s) next to the masks): {exc}")
    else:
        if obj is None:
            log.warning("support plane: the side-region fit is not checked against the object: %s", no_object)
            return support, plane, {"search": "side regions", "contact": None}
        radius = object_radius(obj)
        meets = contact(plane, obj, radius)
        if meets.touches:
            return support, plane, {"search": "side regions", "contact": meets.as_dict()}
        refused = (f"the side-region fit's plane does not touch the object (its lowest point {meets.lowest:+.2f} object "
                   f"radii off it, {meets.behind:.0%} of it behind the plane)")
        kept = (plane, meets)
    if obj is not None:
        log.info("support plane: %s; searching around the object in 3D", refused)
        found = search_support_plane(scene, masks, depth, toward, obj=obj)
        if found.plane is not None:
            ring = SupportPoints(found.ring, found.ring_frame, np.zeros((len(found.ring), 2)), {})
            info = {"search": "around the object in 3D", "side_regions": refused,
                    "contact": contact(found.plane, found.object_points, found.radius).as_dict(), **found.as_dict()}
            return ring, found.plane, info
        around = f"around the object in 3D, {describe(found)}"
        if kept is not None:
            log.warning("support plane: %s, and %s; the side-region plane is kept: check geometry.png", refused, around)
            return support, kept[0], {"search": "side regions", "contact": kept[1].as_dict(), "side_regions": refused,
                                      "around": around, **found.as_dict()}
    else:
        around = f"no search around the object in 3D: {no_object}"
    hint = ("; multi-view depth from the photos (scene option depth_source: estimated, the default for "
            "captures without depth) often shows the support where the field's rendered depth does not"
            if source == "stage-one field" else "")
    raise InputError(
        f"{scene.root}: no support plane under the object from the {source} depth: {refused}; and {around}. "
        "What to do: if the object stands on (or hangs from) a flat surface, give that plane by three "
        "clicks on it in one view, geometry: {plane: {frame: NAME, points: [[u, v], [u, v], [u, v]]}}; "
        "if it has no support plane the photos show (a statue on a plinth seen from the front), "
        f"geometry: {{plane: none}} (no never-seen area is carried){hint}"
    )


#: A clicked plane that differs from the robust fit to the depth of the clicked region by more
#: than this (degrees) is reported with a warning.
CLICK_DISAGREEMENT_DEG = 5.0


def _clicked_plane(scene: Scene, clicks: dict, masks, depth, toward: np.ndarray):
    """Support points, plane and record of the scene option ``geometry.plane: {frame, points}``:
    the plane fitted robustly to the depth inside the triangle the three clicks span (the
    object's mask left out); the plane through the three lifted clicks where that region gives
    no plane. The record gives both and the angle between them."""
    frame, pixels = clicks.get("frame"), clicks.get("points")
    if frame not in scene.names:
        raise InputError(f"{scene.root}: geometry.plane clicks frame {frame!r} is not a training frame of the scene")
    if pixels is None or np.asarray(pixels).shape != (3, 2):
        raise InputError(f"{scene.root}: geometry.plane needs exactly three clicked pixels [[u, v], [u, v], [u, v]], "
                         f"got {pixels}")
    i = scene.names.index(frame)
    pts = lift_clicks(scene, i, pixels, depth)
    through = plane_through_points(pts).oriented_toward(toward)
    region = region_points(scene, i, pixels, masks, depth)
    info = {"search": "clicked", "through_clicks": {"normal": through.normal.tolist(), "offset": float(through.offset)},
            "region_points": int(len(region))}
    try:
        plane = fit_plane(region).oriented_toward(toward)
    except InputError as exc:
        info["region_fit"] = f"no plane from the depth of the clicked region: {exc}; the plane through the clicks is used"
        log.warning("geometry.plane clicks in %s: %s", frame, info["region_fit"])
        support = SupportPoints(pts, np.full(3, i), np.asarray(pixels, dtype=np.float64), {frame: "clicked"})
        return support, through, info
    angle = float(np.degrees(np.arccos(np.clip(abs(plane.normal @ through.normal), 0.0, 1.0))))
    info["disagreement_deg"] = angle
    if angle > CLICK_DISAGREEMENT_DEG:
        log.warning("geometry.plane clicks in %s: the plane through the three clicks is %.1f degrees off the depth of "
                    "the region they span (%d points); the region's fit is used", frame, angle, len(region))
    support = SupportPoints(region, np.full(len(region), i), np.zeros((len(region), 2)), {frame: "clicked region"})
    return support, plane, info


def object_silhouettes(masks: list[np.ndarray], dilation_px: int) -> list[np.ndarray]:
    """The mask step's masks shrunk back by the ``dilation_px`` it grew them by (an erosion of a
    dilation: the object's own mask with gaps narrower than the margin closed)."""
    if dilation_px < 0:
        raise ValueError(f"mask_dilation_px must be >= 0, got {dilation_px}")
    return [erode(m, dilation_px) if dilation_px else m for m in masks]


def _geometry_without_plane(scene, masks, silhouettes, out_dir, depth, source: str, tau: float, margin: float) -> dict:
    t0 = time.perf_counter()
    grid = vote_occupancy(scene, silhouettes, tau=tau, depth=depth).largest_component()
    if not grid.occupied.any():
        raise InputError(f"{scene.root}: the masks share no occupied 3D region (tau {tau}); check the masks and poses")
    box = principal_axes_box(grid.occupied_points, margin)
    s = scene.scale
    reason = "scene option geometry.plane: none"
    with atomic_dir(out_dir) as tmp:
        write_json(tmp / "plane.json", no_plane_record(reason, source))
        write_ply(tmp / "occupancy.ply", scene.to_world(grid.occupied_points))
        # without a plane every box is on principal axes: baseline (d) is baseline (c) here
        for suffix in ("", "_pca"):
            write_json(tmp / f"box{suffix}.json", {**box_record(scene, box, grid), "rectified": False})
            write_json(tmp / f"nsa{suffix}.json", no_nsa_record(reason))
        i = _best_masked_frame(masks)
        fr = scene.frames[i]
        draw_geometry(scene.image(i), fr.K, fr.c2w, None, box, None, path=tmp / "geometry.png")
    return {"timing_s": {"occupancy_and_box_s": time.perf_counter() - t0}, "plane": None,
            "box_half_extents_world": (np.asarray(box.half_extents) / s).tolist(), "depth": source}
