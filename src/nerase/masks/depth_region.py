"""The depth region of a prompt: the pixels continuous in depth with the clicks, cut off the support plane.

1. holes in the depth map up to :data:`~nerase.masks.depth.FILL_PX` pixels wide are filled with
   the nearest valid depth (edge holes of phone depth, the dot pattern of structured-light sensors);
2. **region growing**: pixels are linked to their 4-neighbours when both have depth and their
   depths differ by less than :data:`~nerase.masks.depth.REL_JUMP` of the depth (a depth
   discontinuity cuts the link); the region connected to the click is the object *plus whatever
   it stands on*;
3. **support plane** (:func:`~nerase.masks.support_plane.fit_support_plane`): a plane is fitted to
   that region's 3D points, the camera and the clicks on its one side. Pixels within ``tau`` of
   the plane or behind it are dropped and the region is grown again from the click: now it stops
   at the object's foot, and the pixels near the plane next to it are the "unsure" foot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nerase.masks.depth import backproject, depth_components, fill_depth
from nerase.masks.grabcut import BAND_PX
from nerase.masks.support_plane import SupportPlane, fit_support_plane
from nerase.morphology import dilate


@dataclass
class DepthRegion:
    """What the depth tells about the prompted object in its frame."""

    region: np.ndarray  # bool: pixels continuous in depth with the click, off the support plane
    unsure: np.ndarray  # bool: pixels near the support plane next to the region (the object's foot)
    plane: SupportPlane | None
    depth: np.ndarray  # the hole-filled depth


#: A click this close (pixels) to a pixel with depth is moved onto it.
SNAP_PX = 6


def snap_clicks(points: np.ndarray, valid: np.ndarray, radius: int = SNAP_PX) -> np.ndarray:
    """Move each (u, v) click to the nearest ``valid`` pixel (within ``radius``); drop clicks with none near."""
    h, w = valid.shape
    out = []
    for u, v in points:
        if valid[v, u]:
            out.append((u, v))
            continue
        v0, v1, u0, u1 = max(0, v - radius), min(h, v + radius + 1), max(0, u - radius), min(w, u + radius + 1)
        vs, us = np.nonzero(valid[v0:v1, u0:u1])
        if len(vs):
            k = int(np.argmin((vs + v0 - v) ** 2 + (us + u0 - u) ** 2))
            out.append((int(us[k] + u0), int(vs[k] + v0)))
    return np.asarray(out, np.int64).reshape(-1, 2)


def depth_region(
    depth: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    clicks: np.ndarray,
    within: np.ndarray | None = None,
) -> DepthRegion | None:
    """Grow the clicked object's region in depth and cut it off its support plane.

    Args:
        depth: z-depth (0 = unknown).
        K, c2w: the frame's intrinsics and camera-to-world pose (any consistent world).
        clicks: [M, 2] (u, v) pixels on the object.
        within: optional bool mask the region must stay inside (a box prompt).

    Returns:
        the :class:`DepthRegion`, or None when no click has depth near it.
    """
    d = fill_depth(depth)
    valid = d > 0
    if within is not None:
        valid &= within
    clicks = snap_clicks(np.asarray(clicks, np.int64).reshape(-1, 2), valid)
    if len(clicks) == 0:
        return None
    pts = backproject(d, K, c2w)
    cu, cv_ = clicks[:, 0], clicks[:, 1]
    lab = depth_components(d, valid)
    grown = np.isin(lab, np.unique(lab[cv_, cu]))
    camera = np.asarray(c2w, np.float64)[:3, 3]
    plane = fit_support_plane(pts[grown], pts[cv_, cu], camera, float(np.median(d[cv_, cu])))
    if plane is None:
        return DepthRegion(region=grown, unsure=np.zeros_like(grown), plane=None, depth=d)
    sd = np.where(valid, plane.signed_distance(np.nan_to_num(pts)), -np.inf)
    off = valid & (sd > plane.tau)
    lab = depth_components(d, off)
    seeds = np.unique(lab[cv_, cu])
    seeds = seeds[seeds > 0]
    region = np.isin(lab, seeds) if seeds.size else np.zeros_like(off)
    # the object's foot: pixels close to the plane just next to the region
    foot = valid & (np.abs(sd) <= 3.0 * plane.tau) & dilate(region, 2 * BAND_PX) & ~region
    return DepthRegion(region=region, unsure=foot, plane=plane, depth=d)
