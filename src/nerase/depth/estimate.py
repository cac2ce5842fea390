"""Depth for every frame of a scene without depth: neighbours, plane sweep, consistency filter.

Per frame of ``indices`` (default: the scene's TRAINING frames; the source views are drawn from
``indices`` only, so a held-out frame never informs a training frame's depth):

1. its source views (:func:`nerase.depth.neighbours.choose_neighbours`);
2. the sweep's z-depth range (:func:`sweep_range`): the normalized scene holds the cameras and the
   content in the box [-1, 1]^3, so ``far`` is the largest z-depth of the box's corners in the
   camera (no content inside the box is farther); ``near`` is the smallest z-depth of the corners
   and the centre, clamped up to ``NEAR_FRACTION * far`` and to :data:`MIN_NEAR` (a camera inside
   the box would get 0: the planes would crowd into the first few centimetres);
3. plane sweep (:func:`nerase.depth.plane_sweep.plane_sweep_depth`);
4. the multi-view consistency filter over all frames' sweeps
   (:func:`nerase.depth.consistency.consistency_filter`, against the same neighbours).

Depths are Z-DEPTHS in the scene's NORMALIZED units (``Scene.depth(i, normalized=True)``'s units;
divide by ``scene.scale`` for source units), 0 = no depth; confidences are in [0, 1], 0 = none.
A frame without neighbours is all invalid and its report says why; nothing raises for it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from nerase.camera import world_to_camera
from nerase.depth.consistency import MAX_REPROJ_PX, MIN_VIEWS, REL_TOL, consistency_filter
from nerase.depth.neighbours import K_NEIGHBOURS, Camera, cameras_of, choose_neighbours
from nerase.depth.plane_sweep import N_DEPTHS, WINDOW, plane_sweep_depth

#: Half edge of the normalized scene's box (normalized units): cameras and content lie in it.
SCENE_HALF = 1.0
#: ``near`` is at least this share of ``far``: 64 planes from 0.1 far to far step by about 1.5 %
#: of the inverse-depth range each.
NEAR_FRACTION = 0.1
#: ``near`` is at least this (normalized units; :data:`nerase.camera.NEAR_T`).
MIN_NEAR = 0.05


@dataclass
class DepthEstimates:
    """Per estimated frame (aligned with ``indices``): z-depth, confidence and a report."""

    indices: list[int]
    depths: list[np.ndarray]
    confidences: list[np.ndarray]
    reports: list[dict] = field(default_factory=list)


def sweep_range(cam: Camera, half: float = SCENE_HALF) -> tuple[float, float]:
    """``(near, far)`` z-depths of the box ``[-half, half]^3`` seen from ``cam`` (module docstring)."""
    corners = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)] + [[0.0, 0.0, 0.0]])
    z = world_to_camera(corners, cam.c2w)[:, 2]
    far = float(z[:8].max())
    if far <= MIN_NEAR:  # the whole box behind the camera: sweep the box's size in front of it
        far = 2.0 * math.sqrt(3.0) * half
    near = max(float(z.min()), NEAR_FRACTION * far, MIN_NEAR)
    return near, max(far, near * 1.01)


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
) -> DepthEstimates:
    """Depth and confidence of the frames ``indices`` of ``scene`` (default its training frames).

    ``scene`` is a :class:`nerase.scene.Scene` (or anything with ``frames`` of ``K``, ``c2w``,
    ``width``, ``height``, ``name`` and an ``image(i)`` method); ``images`` (aligned with
    ``indices``) replaces the ``image(i)`` reads. ``sweep_options`` go to
    :func:`~nerase.depth.plane_sweep.plane_sweep_depth` (thresholds). Each report holds the frame's
    ``index``, ``name``, ``neighbours`` (scene indices), ``near``, ``far``, ``valid_share_sweep``
    (after the sweep), ``valid_share`` (after the filter), ``seconds`` (its sweep's) and ``reason``
    (None, or why the frame has no depth at all: no neighbour, nothing through the sweep, nothing
    through the filter).
    """
    if indices is None:
        indices = scene.indices("train") if hasattr(scene, "indices") else list(range(len(scene.frames)))
    indices = [int(i) for i in indices]
    cams_all = cameras_of(scene)
    imgs = {i: np.asarray(images[n]) for n, i in enumerate(indices)} if images is not None else {}

    def image(i: int) -> np.ndarray:
        if i not in imgs:
            imgs[i] = scene.image(i)
        return imgs[i]

    sweeps, confs, reports, local_nb = [], [], [], []
    pos = {i: n for n, i in enumerate(indices)}
    for i in indices:
        t0 = time.perf_counter()
        cam = cams_all[i]
        nb = choose_neighbours(cams_all, i, k=k, candidates=indices)
        near, far = sweep_range(cam)
        rep = {"index": i, "name": getattr(scene.frames[i], "name", str(i)), "neighbours": nb,
               "near": near, "far": far, "reason": None}
        if not nb:
            d = np.zeros((cam.height, cam.width), np.float32)
            c = d.copy()
            rep["reason"] = (
                "no neighbour view: no other frame sees this one's scene from a usable baseline "
                "(triangulation angle and viewing direction; a pure rotation has no baseline)"
            )
        else:
            res = plane_sweep_depth(
                image(i), cam.K, cam.c2w, [image(j) for j in nb], [cams_all[j].K for j in nb],
                [cams_all[j].c2w for j in nb], near, far, n_depths=n_depths, window=window, **(sweep_options or {}),
            )
            d, c = res.depth, res.confidence
        rep["valid_share_sweep"] = float(np.mean(d > 0))
        rep["seconds"] = time.perf_counter() - t0
        sweeps.append(d)
        confs.append(c)
        reports.append(rep)
        local_nb.append([pos[j] for j in nb])

    depths, confidences, _ = consistency_filter(
        sweeps, confs, [cams_all[i] for i in indices], neighbours=local_nb,
        rel_tol=rel_tol, min_views=min_views, max_reproj_px=max_reproj_px,
    )
    for rep, d in zip(reports, depths, strict=True):
        rep["valid_share"] = float(np.mean(d > 0))
        if rep["reason"] is None and rep["valid_share"] == 0.0:
            rep["reason"] = (
                "no pixel passed the plane sweep's tests (texture, match, range)" if rep["valid_share_sweep"] == 0.0
                else "no pixel's depth agreed with enough neighbour views (consistency filter)"
            )
    return DepthEstimates(indices, depths, confidences, reports)
