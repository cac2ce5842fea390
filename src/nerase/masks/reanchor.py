"""Re-anchoring flow-propagated masks on the poses: the masks' 3D hull, projected back into every frame.

Optical flow carries a mask from frame to frame and its errors pile up (the mask drifts onto the
background, or loses a part that turned out of view). The poses know better: an object point is
inside the mask of every frame that sees it. :func:`reanchor` votes an occupancy grid from all
frames' masks (:func:`nerase.geometry.occupancy.vote_occupancy`, with a tolerant ``tau`` so that a
minority of drifted masks does not carve the object away), keeps its largest component, projects
it into every frame (a splat of the occupied voxels, closed over the voxel's footprint in pixels)
and, where a frame's mask disagrees with that projection (IoU below ``agree``), replaces the mask by
the projection refined on the frame's colours (GrabCut, interior sure, a band probable).

With a depth source (sensor depth, or the stage-one field's rendered depth) the vote also carves
free space in front of the observed surface, which makes the hull tighter; without depth the hull
is the masks' visual hull, which is exact enough for re-anchoring where the cameras go around the
object and elongated along the view direction for forward-facing captures (their frames see it
from nearly the same direction, so the projection stays close).

A frame the hull does not reach (the object out of view) keeps its flow mask; the report lists
which frames were replaced and the IoU of each frame's flow mask with the projection. The hull must
reproduce the protected (prompt) frames' masks (IoU >= ``agree``): when masks that lost the object
carved it too small, nothing is replaced.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from nerase.camera import NEAR, in_image, project_points
from nerase.geometry.occupancy import vote_occupancy
from nerase.masks.grabcut import BAND_PX
from nerase.masks.refine import refine_region
from nerase.morphology import close_splat, iou
from nerase.scene import Scene

log = logging.getLogger("nerase.masks")

#: Defaults: least fraction of observing frames voting occupied; IoU below which a frame is re-anchored.
TAU, AGREE = 0.9, 0.8
#: Fewest frames with a mask for a hull (fewer: nothing is re-anchored).
MIN_FRAMES = 4


@dataclass
class Reanchored:
    masks: list[np.ndarray]
    replaced: list[int] = field(default_factory=list)
    agreement: list[float | None] = field(default_factory=list)  # IoU of each input mask with the hull
    voxels: int = 0


def hull_masks(scene: Scene, points: np.ndarray, voxel: float) -> list[np.ndarray]:
    """The projection of occupied voxel centres ``points`` (normalized) into every frame, closed."""
    out = []
    for fr in scene.frames:
        uv, z = project_points(points, fr.K, fr.c2w)
        ok = (z > NEAR) & in_image(uv, fr.width, fr.height)
        u = np.clip(np.rint(uv[ok, 0]).astype(int), 0, fr.width - 1)
        v = np.clip(np.rint(uv[ok, 1]).astype(int), 0, fr.height - 1)
        cover, _ = close_splat((fr.height, fr.width), u, v, z[ok], voxel, fr.K[0, 0])
        out.append(ndimage.binary_fill_holes(cover) if cover.any() else cover)
    return out


def reanchor(
    scene: Scene,
    masks: list[np.ndarray],
    refine: Callable[[np.ndarray, np.ndarray], np.ndarray],
    tau: float = TAU,
    agree: float = AGREE,
    depth=None,
    protect: tuple[int, ...] = (),
) -> Reanchored:
    """Replace the masks that disagree with the pose-consistent hull of all masks.

    Args:
        masks: one bool mask per frame (flow-propagated).
        refine: ``refine(image, seed) -> mask``: the refinement of a projected hull on the frame.
        tau: vote threshold of :func:`~nerase.geometry.occupancy.vote_occupancy`.
        agree: a frame whose mask has IoU >= ``agree`` with the hull's projection is kept.
        depth: optional depth source for the vote (``"sensor"`` or ``i -> normalized z-depth``).
        protect: frames never replaced (the prompt frame).
    """
    n_masked = sum(1 for m in masks if m is not None and m.any())
    if n_masked < MIN_FRAMES:
        log.info("re-anchoring skipped: only %d frames have a mask", n_masked)
        return Reanchored([m.copy() for m in masks], [], [None] * len(masks))
    grid = vote_occupancy(scene, masks, tau=tau, min_views=3, depth=depth)
    if not grid.occupied.any():
        log.warning("re-anchoring skipped: the masks share no 3D hull (tau %.2f); the poses and masks disagree", tau)
        return Reanchored([m.copy() for m in masks], [], [None] * len(masks))
    grid = grid.largest_component()
    pts = grid.occupied_points
    hulls = hull_masks(scene, pts, grid.voxel)
    trusted = [i for i in protect if hulls[i].any()]
    if trusted and min(iou(masks[i], hulls[i]) for i in trusted) < agree:
        # the prompt frame's mask is the one mask known to be right: a hull that does not reproduce
        # it was carved by masks that lost the object, and would cut the good masks down
        worst = min(iou(masks[i], hulls[i]) for i in trusted)
        log.warning("re-anchoring skipped: the hull reproduces the prompt frame's mask with IoU %.3f only", worst)
        return Reanchored(
            [m.copy() for m in masks],
            [],
            [iou(m, h) if h.any() else None for m, h in zip(masks, hulls, strict=True)],
            len(pts),
        )
    out, replaced, agreement = [], [], []
    for i, (m, h) in enumerate(zip(masks, hulls, strict=True)):
        if not h.any():
            out.append(m.copy())
            agreement.append(None)
            continue
        a = iou(m, h)
        agreement.append(a)
        if a >= agree or i in protect:
            out.append(m.copy())
            continue
        seed = m & h
        if not seed.any():
            out.append(m.copy())
            continue
        new = refine(scene.image(i), seed)
        out.append(new if new.any() else seed)
        replaced.append(i)
    log.info(
        "re-anchoring on the poses: hull of %d voxels; %d of %d frames replaced (median IoU with the hull %.3f)",
        len(pts),
        len(replaced),
        len(masks),
        float(np.median([a for a in agreement if a is not None] or [0.0])),
    )
    return Reanchored(out, replaced, agreement, len(pts))


def refine_on_colour(segmenter=None) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The default refinement: the propagation's GrabCut (or segmenter) around the seed
    (:func:`~nerase.masks.refine.refine_region`)."""

    def run(image: np.ndarray, seed: np.ndarray) -> np.ndarray:
        return refine_region(image, seed, BAND_PX, segmenter=segmenter)

    return run
