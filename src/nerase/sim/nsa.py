"""The true never-seen area (NSA) of each object: support-plane cells that no camera ever observed.

The plane is sampled on a square grid of cells around the object's footprint. A cell (its centre
point P) is SEEN by a camera when the camera is above the plane, P projects inside the image (with
the lens distortion, if any) and the segment from the camera centre to P crosses no object. The NSA
of object k is the set of never-seen cells on the support whose connected region (8-connected, after
taking out the other objects' footprints, which stay hidden when only k is removed) touches k's
footprint. It is returned as a raster, an area and contour polygons.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from nerase.sim.camera import Intrinsics
from nerase.sim.geometry import intersect_culled, mul3
from nerase.sim.scene import FIRST_OBJECT, SimScene

#: Automatic grid: cells of footprint radius / CELLS_PER_RADIUS (coarser if the grid would exceed
#: MAX_CELLS across); the margin starts at the footprint radius and grows by MARGIN_GROWTH while the
#: never-seen area reaches the grid's edge, up to 1.5 x max(footprint radius, object height).
CELLS_PER_RADIUS, MAX_CELLS, MARGIN_GROWTH = 60, 1500, 2.5


@dataclass
class NSAResult:
    raster: np.ndarray  # (rows, cols) bool; cell (r, c) centre = origin + (c, r) * cell_size (xy)
    origin: np.ndarray  # support-frame xy of cell (0, 0)'s centre
    cell_size: float
    area: float  # m^2
    outers: list[np.ndarray]  # contour polygons (M, 2) in support-frame xy
    holes: list[np.ndarray]
    truncated: bool  # the NSA reaches the grid's edge: it may extend beyond the grid


def _footprint_radius(scene: SimScene, k: int) -> float:
    fp = scene.objects[k].footprint
    return float(np.max(np.linalg.norm(fp - fp.mean(axis=0), axis=1)))


def _grid(scene: SimScene, k: int, cell_size: float | None, margin: float):
    fp = scene.objects[k].footprint
    lo = fp.min(axis=0) - margin
    hi = fp.max(axis=0) + margin
    width = float(np.max(hi - lo))
    if cell_size is None:
        cell_size = max(_footprint_radius(scene, k) / CELLS_PER_RADIUS, width / MAX_CELLS)
    shape = np.ceil((hi - lo) / cell_size).astype(int) + 1  # (cols, rows)
    return lo, cell_size, (int(shape[1]), int(shape[0]))


def _footprint_raster(poly: np.ndarray, origin, cell, shape) -> np.ndarray:
    pts = np.round((poly - origin) / cell * 16.0).astype(np.int32)  # 4 fractional bits
    img = np.zeros(shape, np.uint8)
    cv2.fillPoly(img, [pts], 1, lineType=cv2.LINE_8, shift=4)
    return img > 0


def seen_cells(
    scene: SimScene, intr: Intrinsics, c2w_local: list[np.ndarray], points: np.ndarray, candidates: np.ndarray
) -> np.ndarray:
    """Which of ``points`` (N, 3, on the plane z = 0) some camera sees; only ``candidates`` are tested."""
    seen = np.zeros(points.shape[0], bool)
    todo = candidates.copy()
    prims = [s.prim for s in scene.surfaces[FIRST_OBJECT:]]
    for c2w in c2w_local:
        rot, center = c2w[:3, :3], c2w[:3, 3]
        if center[2] <= 0:  # below the plane: it sees the support's underside
            continue
        idx = np.flatnonzero(todo)
        if idx.size == 0:
            break
        p = points[idx]
        _, _, inside = intr.project(mul3(p - center, rot))
        idx, p = idx[inside], p[inside]
        if idx.size == 0:
            continue
        seg = p - center  # the segment camera -> P is t in (0, 1)
        free = np.ones(idx.size, bool)
        for prim in prims:
            t, _ = intersect_culled(prim, center[None, :], seg)
            free &= ~(t < 1.0 - 1e-9)
        seen[idx[free]] = True
        todo[idx[free]] = False
    return seen


def true_never_seen_area(
    scene: SimScene,
    intr: Intrinsics,
    c2w_local: list[np.ndarray],
    k: int,
    cell_size: float | None = None,
    margin: float | None = None,
) -> NSAResult:
    """The exact NSA of object ``k`` seen from the cameras ``c2w_local`` (support frame, true poses);
    the simulator's ground truth (the pipeline's own estimate is :func:`nerase.geometry.nsa.never_seen_area`).

    ``cell_size`` / ``margin`` (m) fix the grid; ``None`` chooses them (see ``CELLS_PER_RADIUS``).
    """
    if margin is not None:
        return _nsa_on_grid(scene, intr, c2w_local, k, cell_size, margin)
    radius = _footprint_radius(scene, k)
    limit = 1.5 * max(radius, scene.objects[k].height)
    m = min(radius, limit)
    while True:
        res = _nsa_on_grid(scene, intr, c2w_local, k, cell_size, m)
        if not res.truncated or m >= limit:
            return res
        m = min(m * MARGIN_GROWTH, limit)


def _nsa_on_grid(scene, intr, c2w_local, k, cell_size, margin) -> NSAResult:
    origin, cell, (rows, cols) = _grid(scene, k, cell_size, margin)
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    xy = origin + np.stack([cc.ravel(), rr.ravel()], axis=1) * cell
    points = np.concatenate([xy, np.zeros((xy.shape[0], 1))], axis=1)
    on_support = scene.on_support(xy)
    seen = seen_cells(scene, intr, c2w_local, points, on_support)
    unseen = (on_support & ~seen).reshape(rows, cols)

    others = np.zeros((rows, cols), bool)
    for j, obj in enumerate(scene.objects):
        if j != k:
            others |= _footprint_raster(obj.footprint, origin, cell, (rows, cols))
    own = _footprint_raster(scene.objects[k].footprint, origin, cell, (rows, cols))
    region = unseen & ~others
    n_lab, labels = cv2.connectedComponents(region.astype(np.uint8), connectivity=8)
    touching = np.unique(labels[region & own])
    raster = np.isin(labels, touching[touching > 0]) & region

    contours, hierarchy = cv2.findContours(raster.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    outers, holes = [], []
    for i, c in enumerate(contours):
        poly = origin + c.reshape(-1, 2).astype(float) * cell
        (holes if hierarchy[0][i][3] >= 0 else outers).append(poly)
    truncated = bool(raster[0].any() or raster[-1].any() or raster[:, 0].any() or raster[:, -1].any())
    return NSAResult(raster, origin, cell, float(raster.sum()) * cell * cell, outers, holes, truncated)
