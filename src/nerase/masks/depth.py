"""Depth images in the mask step: small holes filled, pixels lifted to world points, depth-continuous regions.

All functions take the scene conventions (:mod:`nerase.scene`): OpenCV camera axes, the centre of
the top-left pixel at (0, 0), z-depth with 0 = unknown.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from nerase.camera import lift_depth

#: Depth holes up to this many pixels from a valid depth are filled with the nearest valid depth.
FILL_PX = 2
#: Neighbouring pixels belong to one surface when their depths differ by less than this fraction.
REL_JUMP = 0.05


def fill_depth(depth: np.ndarray, max_px: float = FILL_PX) -> np.ndarray:
    """Fill holes (depth <= 0 or not finite) within ``max_px`` pixels of valid depth with its nearest value."""
    d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    holes = d <= 0
    if not holes.any() or holes.all() or max_px <= 0:
        return d
    dist, (iy, ix) = ndimage.distance_transform_edt(holes, return_indices=True)
    out = d[iy, ix]
    out[dist > max_px] = 0.0
    return out


def backproject(depth: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """World points [H, W, 3] (float64) of every pixel's z-depth (:func:`nerase.camera.lift_depth`);
    NaN where there is no depth (z <= 0)."""
    pts = lift_depth(depth, K, c2w)
    pts[depth <= 0] = np.nan
    return pts


def depth_components(depth: np.ndarray, candidate: np.ndarray, rel_jump: float = REL_JUMP) -> np.ndarray:
    """Label the 4-connected regions of ``candidate`` pixels that are continuous in depth.

    Two neighbours are linked when both are candidates with depth and
    ``|z1 - z2| < rel_jump * min(z1, z2)``. Returns int32 labels, 0 outside the candidates.
    """
    h, w = depth.shape
    z = depth.astype(np.float64)
    cand = candidate & (z > 0)
    idx = np.arange(h * w).reshape(h, w)

    def links(a, b, za, zb, ca, cb):
        ok = ca & cb & (np.abs(za - zb) < rel_jump * np.minimum(za, zb))
        return a[ok], b[ok]

    r1, c1 = links(idx[:, :-1], idx[:, 1:], z[:, :-1], z[:, 1:], cand[:, :-1], cand[:, 1:])
    r2, c2 = links(idx[:-1, :], idx[1:, :], z[:-1, :], z[1:, :], cand[:-1, :], cand[1:, :])
    rows = np.concatenate([r1, r2])
    cols = np.concatenate([c1, c2])
    graph = coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(h * w, h * w))
    _, lab = connected_components(graph, directed=False)
    lab = lab.reshape(h, w).astype(np.int32) + 1
    lab[~cand] = 0
    return lab
