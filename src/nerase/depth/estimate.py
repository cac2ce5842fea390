"""Depth for every frame of a scene without depth: neighbours, plane sweep, consistency filter.

Per frame of ``indices`` (default: the scene's TRAINING frames; the source views are drawn from
``indices`` only, so a held-out frame never informs a training frame's depth):

1. its source views (:func:`nerase.depth.neighbours.choose_neighbours`);
2. the sweep's z-depth range (:func:`sweep_range`): the normalized scene holds the cameras and the
   content of interest in the box [-1, 1]^3; ``near`` is the smallest z-depth of the box's corners
   and centre in the camera, clamped up to ``NEAR_FRACTION`` times the largest corner z-depth
   (the box's far side) and to :data:`MIN_NEAR` (a camera inside the box would get 0: the planes
   would crowd into the first few centimetres); ``far`` is :data:`FAR_MULTIPLE` times the box's far
   side: the background beyond the box (walls, a floor, the room behind a forward-facing capture)
   gets depth too, at little cost in resolution, as the planes are uniform in inverse depth;
3. a COARSE pass (``refine``, the default): plane sweep and consistency filter of the images
   resized by :data:`COARSE_SCALE` over that range, and from its consistent depths the range the
   content spans (:func:`_content_ranges`): the generic range is wide (from near the cameras to
   far past the box), and 64 planes over it step by 10 % of depth or more at the content of a
   forward-facing capture;
4. plane sweep (:func:`nerase.depth.plane_sweep.plane_sweep_depth`) at full size over the content range;
5. the multi-view consistency filter over all frames' sweeps
   (:func:`nerase.depth.consistency.consistency_filter`, against the same neighbours).

Depths are Z-DEPTHS in the scene's NORMALIZED units (``Scene.depth(i, normalized=True)``'s units;
divide by ``scene.scale`` for source units), 0 = no depth; confidences are in [0, 1], 0 = none.
A frame without neighbours is all invalid and its report says why; nothing raises for it.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from nerase.camera import world_to_camera
from nerase.depth.consistency import MAX_REPROJ_PX, MIN_VIEWS, REL_TOL, consistency_filter
from nerase.depth.neighbours import K_NEIGHBOURS, Camera, cameras_of, choose_neighbours
from nerase.depth.plane_sweep import N_DEPTHS, WINDOW, plane_sweep_depth
from nerase.depth.refine import needs_refinement, tracks_for_refinement
from nerase.depth.refine import refine_poses as refine_poses_ba

log = logging.getLogger("nerase.depth")

#: Half edge of the normalized scene's box (normalized units): cameras and content lie in it.
SCENE_HALF = 1.0
#: ``near`` is at least this share of ``far``: 64 planes from 0.1 far to far step by about 1.5 %
#: of the inverse-depth range each.
NEAR_FRACTION = 0.1
#: ``near`` is at least this (normalized units; :data:`nerase.camera.NEAR_T`).
MIN_NEAR = 0.05
#: ``far`` is this many times the z-depth of the box's far side. Planes uniform in inverse depth
#: from ``near = 0.1 x`` the box's far side: to 8 x that far side they step by 10 % more inverse
#: depth than to the far side alone. Measured on the orbit test scene (96x72, floor and dome
#: reaching past the box, one pass): completeness 54 % -> 60 %, median error 0.89 % -> 0.96 %.
FAR_MULTIPLE = 8.0
#: The coarse pass (``refine``) sweeps the images resized by this factor.
COARSE_SCALE = 0.5
#: The content range: these percentiles of the coarse pass's consistent z-depths over all frames,
#: widened by RANGE_WIDEN (near divided, far multiplied), used when at least MIN_RANGE_SHARE of
#: the coarse pixels got a depth. On the SPIn-NeRF statue (forward-facing, the generic range 0.2 to
#: 17 normalized units, the content 1.1 to 7.5): 64 planes over the generic range leave 6.6 % of
#: the pixels consistent, over the content range 40 %.
RANGE_PERCENTILES = (1.0, 99.0)
RANGE_WIDEN = 1.3
MIN_RANGE_SHARE = 0.005


@dataclass
class DepthEstimates:
    """Per estimated frame (aligned with ``indices``): z-depth, confidence and a report."""

    indices: list[int]
    depths: list[np.ndarray]
    confidences: list[np.ndarray]
    reports: list[dict] = field(default_factory=list)
    pose_refinement: dict = field(default_factory=dict)


def sweep_range(cam: Camera, half: float = SCENE_HALF, far_multiple: float = FAR_MULTIPLE) -> tuple[float, float]:
    """``(near, far)`` z-depths of the sweep from ``cam``: the box ``[-half, half]^3``'s nearest
    point, and ``far_multiple`` times its far side (module docstring)."""
    corners = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)] + [[0.0, 0.0, 0.0]])
    z = world_to_camera(corners, cam.c2w)[:, 2]
    far = float(z[:8].max())
    if far <= MIN_NEAR:  # the whole box behind the camera: sweep the box's size in front of it
        far = 2.0 * math.sqrt(3.0) * half
    near = max(float(z.min()), NEAR_FRACTION * far, MIN_NEAR)
    return near, max(far * far_multiple, near * 1.01)


def estimate_depths(
    scene,
    indices: Sequence[int] | None = None,
    n_depths: int = N_DEPTHS,
    k: int = K_NEIGHBOURS,
    window: int = WINDOW,
    rel_tol: float = REL_TOL,
    min_views: int = MIN_VIEWS,
    max_reproj_px: float = MAX_REPROJ_PX,
    images: Sequence[np.ndarray] | None = None,
    sweep_options: dict | None = None,
    refine: bool = True,
    refine_poses: str = "auto",
) -> DepthEstimates:
    """Depth and confidence of the frames ``indices`` of ``scene`` (default its training frames).

    ``scene`` is a :class:`nerase.scene.Scene` (or anything with ``frames`` of ``K``, ``c2w``,
    ``width``, ``height``, ``name`` and an ``image(i)`` method); ``images`` (aligned with
    ``indices``) replaces the ``image(i)`` reads. ``sweep_options`` go to
    :func:`~nerase.depth.plane_sweep.plane_sweep_depth` (thresholds). Each report holds the frame's
    ``index``, ``name``, ``neighbours`` (scene indices), ``near``, ``far``, ``range`` (``scene box``
    or ``content (coarse pass)``), ``valid_share_coarse`` (with ``refine``), ``valid_share_sweep``
    (after the sweep), ``valid_share`` (after the filter), ``seconds`` (its sweep's) and ``reason``
    (None, or why the frame has no depth at all: no neighbour, nothing through the sweep, nothing
    through the filter). ``refine`` (default): the two passes of the module docstring; False: one
    sweep over the scene box's range. ``refine_poses``: ``auto`` (default: the poses the sweep uses
    are refined by :mod:`nerase.depth.refine` when the given ones reproject feature tracks worse
    than REFINE_ABOVE_PX), ``on`` or ``off``; the depth maps are along each photo's own (refined)
    camera axis, and ``DepthEstimates.pose_refinement`` reports it.
    """
    if refine_poses not in ("auto", "on", "off"):
        raise ValueError(f"refine_poses must be auto, on or off, got {refine_poses!r}")
    if indices is None:
        indices = scene.indices("train") if hasattr(scene, "indices") else list(range(len(scene.frames)))
    indices = [int(i) for i in indices]
    cams_all = cameras_of(scene)
    imgs = {i: np.asarray(images[n]) for n, i in enumerate(indices)} if images is not None else {}

    def image(i: int) -> np.ndarray:
        if i not in imgs:
            imgs[i] = scene.image(i)
        return imgs[i]

    pos = {i: n for n, i in enumerate(indices)}
    neighbours = {i: choose_neighbours(cams_all, i, k=k, candidates=indices) for i in indices}
    local_nb = [[pos[j] for j in neighbours[i]] for i in indices]  # the neighbours as positions in indices
    refinement = {"refined": False, "mode": refine_poses}
    if refine_poses != "off":  # relative poses good to a pixel, or refined for the sweep (nerase.depth.refine)
        cams_all, refinement = _refined_cameras(cams_all, indices, local_nb, image, refine_poses)
    ranges = {i: sweep_range(cams_all[i]) for i in indices}
    sweep = dict(n_depths=n_depths, window=window, **(sweep_options or {}))
    filt = dict(rel_tol=rel_tol, min_views=min_views, max_reproj_px=max_reproj_px)
    coarse_share = None
    if refine:  # a coarse pass over the generic range finds where the content is
        small = [_scaled(c, COARSE_SCALE) for c in cams_all]
        sw, cf, _ = _sweep_frames(indices, neighbours, small, lambda i: _resized(image(i), small[i]), ranges, sweep, "coarse")
        coarse, _, _ = consistency_filter(sw, cf, [small[i] for i in indices], neighbours=local_nb, **filt)
        coarse_share = [float(np.mean(d > 0)) for d in coarse]
        ranges = _content_ranges(indices, coarse, ranges)
    sweeps, confs, reports = _sweep_frames(indices, neighbours, cams_all, image, ranges, sweep, "plane sweep")
    for n, rep in enumerate(reports):
        rep["name"] = getattr(scene.frames[rep["index"]], "name", str(rep["index"]))
        rep["range"] = "content (coarse pass)" if refine and ranges[rep["index"]][2] else "scene box"
        if coarse_share is not None:
            rep["valid_share_coarse"] = coarse_share[n]
    depths, confidences, _ = consistency_filter(sweeps, confs, [cams_all[i] for i in indices], neighbours=local_nb, **filt)
    for rep, d in zip(reports, depths, strict=True):
        rep["valid_share"] = float(np.mean(d > 0))
        if rep["reason"] is None and rep["valid_share"] == 0.0:
            rep["reason"] = (
                "no pixel passed the plane sweep's tests (texture, match, range)" if rep["valid_share_sweep"] == 0.0
                else "no pixel's depth agreed with enough neighbour views (consistency filter)"
            )
    return DepthEstimates(indices, depths, confidences, reports, refinement)


def _refined_cameras(cams_all: list, indices: list[int], local_nb: list[list[int]], image, mode: str):
    """``cams_all`` with the poses of ``indices`` refined (mode ``on``, or ``auto`` when the tracks'
    median reprojection error with the given poses is above REFINE_ABOVE_PX), and the report;
    ``local_nb``: each frame's neighbours as positions in ``indices``."""
    local = [cams_all[i] for i in indices]
    pts, tracks, xs, errs = tracks_for_refinement([image(i) for i in indices], local, local_nb)
    need, med = needs_refinement(errs)
    report = {"mode": mode, "tracks": len(tracks), "reprojection_px_median_given": med}
    if mode == "auto" and not need:
        return cams_all, {**report, "refined": False,
                          "reason": f"the given poses reproject the tracks within {med:.2f} px (median): kept"}
    c2ws, rep = refine_poses_ba(local, pts, tracks, xs)
    out = list(cams_all)
    for i, m in zip(indices, c2ws, strict=True):
        c = cams_all[i]
        out[i] = Camera(c.K, m, c.width, c.height)
    log.info("poses refined for the sweep: reprojection %.2f -> %.2f px (median), largest rotation %.2f deg",
             rep["reprojection_px_before"]["median"], rep["reprojection_px_after"]["median"], max(rep["rotation_deg"]))
    return out, {**report, **rep}


def _sweep_frames(indices, neighbours, cams, image, ranges, sweep: dict, what: str):
    """Plane sweep of every frame of ``indices`` against its ``neighbours`` over ``ranges[i][:2]``;
    returns the depths, confidences and per-frame reports (``index``, ``neighbours``, ``near``,
    ``far``, ``valid_share_sweep``, ``seconds``, ``reason``)."""
    sweeps, confs, reports = [], [], []
    for i in indices:
        t0 = time.perf_counter()
        cam, nb = cams[i], neighbours[i]
        near, far = ranges[i][0], ranges[i][1]
        rep = {"index": i, "neighbours": nb, "near": near, "far": far, "reason": None}
        if not nb:
            d = np.zeros((cam.height, cam.width), np.float32)
            c = d.copy()
            rep["reason"] = (
                "no neighbour view: no other frame sees this one's scene from a usable baseline "
                "(triangulation angle and viewing direction; a pure rotation has no baseline)"
            )
        else:
            res = plane_sweep_depth(image(i), cam.K, cam.c2w, [image(j) for j in nb], [cams[j].K for j in nb],
                                    [cams[j].c2w for j in nb], near, far, **sweep)
            d, c = res.depth, res.confidence
        rep["valid_share_sweep"] = float(np.mean(d > 0))
        rep["seconds"] = time.perf_counter() - t0
        sweeps.append(d)
        confs.append(c)
        reports.append(rep)
        if len(reports) % 10 == 0 or len(reports) == len(indices):
            log.info("%s: %d of %d frames (last %.2f s, %.0f %% of its pixels)", what, len(reports), len(indices),
                     rep["seconds"], 100 * rep["valid_share_sweep"])
    return sweeps, confs, reports


def _scaled(cam: Camera, factor: float) -> Camera:
    """``cam`` for its image resized by ``factor`` (pixel centres: ``u' = (u + 0.5) f - 0.5``)."""
    w, h = max(1, round(cam.width * factor)), max(1, round(cam.height * factor))
    sx, sy = w / cam.width, h / cam.height
    K = np.asarray(cam.K, dtype=np.float64).copy()
    K[0, 0], K[0, 1], K[0, 2] = K[0, 0] * sx, K[0, 1] * sx, (K[0, 2] + 0.5) * sx - 0.5
    K[1, 1], K[1, 2] = K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5
    return Camera(K, cam.c2w, w, h)


def _resized(img: np.ndarray, cam: Camera) -> np.ndarray:
    return cv2.resize(np.asarray(img), (cam.width, cam.height), interpolation=cv2.INTER_AREA)


def _content_ranges(indices, coarse: list[np.ndarray], ranges: dict) -> dict:
    """Per frame ``(near, far, refined)``: the z-depths the coarse pass's consistent depths span (their
    :data:`RANGE_PERCENTILES` over every frame, widened by :data:`RANGE_WIDEN`), within the frame's
    own scene-box range; the scene-box range unchanged (``refined`` False) when fewer than
    :data:`MIN_RANGE_SHARE` of the coarse pixels got a depth."""
    z = np.concatenate([d[d > 0] for d in coarse]) if coarse else np.zeros(0)
    total = sum(d.size for d in coarse)
    if total == 0 or z.size < MIN_RANGE_SHARE * total:
        return {i: (*ranges[i][:2], False) for i in indices}
    lo, hi = np.percentile(z, RANGE_PERCENTILES)
    lo, hi = float(lo) / RANGE_WIDEN, float(hi) * RANGE_WIDEN
    out = {}
    for i in indices:
        near, far = ranges[i][:2]
        n2, f2 = max(near, lo), min(far, hi)
        out[i] = (n2, f2, True) if f2 > n2 * 1.01 else (near, far, False)
    return out
