"""A seed region refined into the object's mask on the frame's colours, and how unlike its surroundings a mask looks.

:func:`refine_region` is the refinement the propagation (every frame after the first) and the
re-anchoring share: GrabCut around the seed region (or an optional segmenter given the region as
its prior), the result kept connected to the region, small holes filled and the soft edge added.
:func:`ring_contrast` scores a candidate mask, to choose between candidates.
"""

from __future__ import annotations

import cv2
import numpy as np

from nerase.masks.grabcut import fill_small_holes, grabcut, keep_connected, trimap_from_region
from nerase.masks.soft_edge import add_soft_edge
from nerase.morphology import dilate, erode


def refine_region(image, region, band, unsure=None, core=None, segmenter=None, frozen=False) -> np.ndarray:
    """GrabCut (or the segmenter) around ``region``; the result stays connected to the region.

    ``region``'s interior (eroded by ``band``) is sure foreground, limited to ``core`` when given
    (the rest of the region is then probable); ``unsure`` pixels outside become probable
    background; ``frozen`` fixes the colour models (:func:`~nerase.masks.grabcut.grabcut`).
    """
    if not region.any():
        return region
    if segmenter is not None:
        prob = segmenter.predict(image, region)
        mask = (prob > 0.5) & dilate(region, 3 * band)
    else:
        tri = trimap_from_region(region, band, unsure=unsure)
        if core is not None:
            tri[(tri == cv2.GC_FGD) & ~erode(core, band)] = cv2.GC_PR_FGD
        mask = grabcut(image, tri, frozen=frozen)
    anchors = erode(region if core is None else core & region, band)
    mask = keep_connected(mask, anchors if anchors.any() else region)
    return add_soft_edge(image, fill_small_holes(mask))


def ring_contrast(image: np.ndarray, mask: np.ndarray) -> float:
    """How unlike its surroundings a region looks: 1 - Bhattacharyya coefficient of colour histograms.

    The histograms (8 bins per RGB channel) are of the region and of a ring around it as wide as
    a third of the region's equivalent radius (at least 3 pixels). An object differs from what
    surrounds it; a part of an object, or an object with a piece of its background, does less.
    """
    area = int(np.count_nonzero(mask))
    if area == 0:
        return 0.0
    ring = dilate(mask, max(3, int(0.33 * np.sqrt(area / np.pi)))) & ~mask
    if not ring.any():
        return 0.0
    q = (image[..., 0].astype(np.int32) >> 5) * 64 + (image[..., 1].astype(np.int32) >> 5) * 8 + (image[..., 2] >> 5)
    p_in = np.bincount(q[mask], minlength=512) / area
    p_out = np.bincount(q[ring], minlength=512) / np.count_nonzero(ring)
    return float(1.0 - np.sqrt(p_in * p_out).sum())
