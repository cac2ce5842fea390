"""Where the scene's content is: the cube the field's grid spends its voxels on.

The normalization puts every camera and the content inside [-1, 1]^3, so an object-centred
capture (lego: cameras on a sphere four radii out) leaves the object a fifth of the cube, about 20
voxels of a 128^3 grid. :func:`content_cube` fits a cube around the content's points, robustly
(per-axis quantiles, a margin), and the field's grid frame (``FieldSpec.center`` / ``half``) is
set to it; everything outside stays in the grid's contracted shell at coarser resolution.

The points come from the scene's depth (:func:`depth_points`: sensor or estimated, the training
rays' own) or, without depth, from a coarse field (:func:`field_points`: where its training rays
terminate), as DVGO's coarse pass finds the object's box.
"""

from __future__ import annotations

import numpy as np

from nerase.rays import ray_box_intersect

#: per-axis quantile of the points cut on each side (flying pixels, a far wall's last metres)
QUANTILE = 0.01
#: the cube's half edge grows by this fraction past the points' extent (content at the border)
MARGIN = 0.15
#: the cube never shrinks below this half edge (normalized units), nor grows past the normalization's
MIN_HALF, MAX_HALF = 0.05, 1.0
#: fewer points than this and no fit is made (the normalization's cube is kept)
MIN_POINTS = 100


def content_cube(points: np.ndarray, quantile: float = QUANTILE, margin: float = MARGIN) -> tuple[np.ndarray, float] | None:
    """``(center, half)`` of the cube around the points' robust extent (normalized units), or None
    with fewer than ``MIN_POINTS`` finite points."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < MIN_POINTS:
        return None
    # the normalization holds the content in [-1, 1]^3; what lies past it (a far background, rays
    # ending in the contracted shell) stays in the grid's shell, and pulls the cube to that side only
    p = np.clip(p, -MAX_HALF, MAX_HALF)
    lo, hi = np.quantile(p, [quantile, 1.0 - quantile], axis=0)
    half = float(np.clip(0.5 * np.max(hi - lo) * (1.0 + margin), MIN_HALF, MAX_HALF))
    center = np.clip(0.5 * (lo + hi), -MAX_HALF + half, MAX_HALF - half)  # the cube inside the normalization's
    return center, half


def depth_points(origins: np.ndarray, dirs: np.ndarray, ray_depth: np.ndarray, rng: np.random.Generator,
                 count: int = 200_000) -> np.ndarray:
    """Up to ``count`` points where rays with a depth (ray distance > 0) end, drawn at random."""
    idx = np.flatnonzero(ray_depth > 0)
    if len(idx) > count:
        idx = rng.choice(idx, count, replace=False)
    return origins[idx] + dirs[idx] * ray_depth[idx, None]


def field_points(fld, origins: np.ndarray, dirs: np.ndarray, near: float, far: float, rng: np.random.Generator,
                 count: int = 32_768, min_acc: float = 0.5) -> np.ndarray:
    """Where ``count`` random rays of the field terminate inside the normalization's cube
    (expected distance over opacity, the rays cut where they leave it), for the rays at least
    ``min_acc`` opaque there. Cut, because a young field fills the contracted shell with fog (a
    white background's misses end there): what the shell holds is not content to fit."""
    idx = rng.choice(len(origins), min(count, len(origins)), replace=False)
    o, d = origins[idx], dirs[idx]
    _, t_exit, hit = ray_box_intersect(o, d, np.zeros(3), np.eye(3), np.full(3, MAX_HALF))
    o, d, t_exit = o[hit], d[hit], t_exit[hit]
    ok = t_exit > near
    o, d, t_exit = o[ok], d[ok], np.minimum(t_exit[ok], far)
    out = fld.render(o, d, near, t_exit.astype(np.float32))
    ok = out["acc"] >= min_acc
    t = out["depth"][ok] / out["acc"][ok]
    return o[ok] + d[ok] * t[:, None]
