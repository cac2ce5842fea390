"""The object's oriented box on the support plane (NeRaser section 3.5) and exact box IoU.

:func:`fit_box` stands the box on the plane: its third axis is the plane normal, pointing to the
side of the object; its first two axes and footprint are the minimum-area rectangle (rotating
calipers over the convex hull, float64) of the occupied points above the plane, projected onto it;
its bottom face lies ON the plane (the box never dips below the surface) and its top at the highest
occupied point, everything grown by ``margin``.

:func:`box_iou` is exact for any two oriented boxes: the intersection of two boxes is the convex
polytope of their twelve half-spaces, whose volume comes from Qhull.

:func:`principal_axes_box` is the box without a plane (along the occupied points' principal axes).
The erase step skips the object by a box grown past it: :func:`skip_box_for` (the geometry step's
box grown on its sides and top by :func:`grow_box`, never below the plane) and, for NeRaser's
ablation without plane estimation, :func:`unrectified_boxes`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from nerase.geometry.plane import PlaneFit
from nerase.io import InputError
from nerase.rays import Box

#: Points within this fraction of the points' spread from the plane count as ON it (rounding).
HEIGHT_EPS = 1e-9
#: The 12 edges of a box as index pairs into :func:`box_corners`.
BOX_EDGES = ((0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7))


def box_corners(box: Box) -> np.ndarray:
    """The 8 corners (8, 3) of a box; corner ``k`` has sign ``(-1)^bit`` on axis 2 - bit."""
    c, a, h = (np.asarray(v, dtype=np.float64) for v in box)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    return c + (signs * h) @ a


def points_in_box(points: np.ndarray, box: Box, tol: float = 0.0) -> np.ndarray:
    """Whether (N, 3) points lie in the (closed) box grown by ``tol``."""
    c, a, h = (np.asarray(v, dtype=np.float64) for v in box)
    local = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - c) @ a.T
    return np.all(np.abs(local) <= h + tol, axis=1)


def min_area_rect(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-area enclosing rectangle of 2D points (rotating calipers, float64).

    Returns ``(direction [2], lo [2], hi [2])``: the unit direction of the rectangle's first side
    (the longer one), and the extents ``[lo, hi]`` of the points along ``(direction, perpendicular)``.
    Degenerate inputs (one point, collinear points) give a zero-width rectangle.
    """
    q = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    try:
        hull = q[ConvexHull(q).vertices]
    except (QhullError, ValueError):  # fewer than 3 points, or all collinear
        d = q - q.mean(axis=0)
        _, _, vt = np.linalg.svd(d, full_matrices=False) if len(q) > 1 else (None, None, np.eye(2))
        dirs = vt[:1]
        hull = q
    else:
        e = np.roll(hull, -1, axis=0) - hull
        length = np.linalg.norm(e, axis=1)
        dirs = e[length > 0] / length[length > 0, None]
    perp = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    s = hull @ dirs.T  # (hull points, directions)
    t = hull @ perp.T
    area = (s.max(axis=0) - s.min(axis=0)) * (t.max(axis=0) - t.min(axis=0))
    k = int(np.argmin(area))
    d, p = dirs[k], perp[k]
    lo = np.array([s[:, k].min(), t[:, k].min()])
    hi = np.array([s[:, k].max(), t[:, k].max()])
    if hi[1] - lo[1] > hi[0] - lo[0]:  # first side = the longer one
        d, p = p, -d
        lo, hi = np.array([lo[1], -hi[0]]), np.array([hi[1], -lo[0]])
    if d[0] < 0 or (d[0] == 0 and d[1] < 0):  # a canonical sign
        d = -d
        lo, hi = np.array([-hi[0], -hi[1]]), np.array([-lo[0], -lo[1]])
    return d, lo, hi


def strictly_above(points: np.ndarray, signed_distance: np.ndarray) -> np.ndarray:
    """Which of ``points`` lie above their plane (their ``signed_distance`` to it) beyond rounding:
    by more than HEIGHT_EPS of the points' spread."""
    spread = float(np.abs(points - np.median(points, axis=0)).max())
    return signed_distance > HEIGHT_EPS * max(spread, 1e-300)


def fit_box(occupied_points: np.ndarray, plane: PlaneFit, margin: float = 0.0, oriented: bool = False) -> Box:
    """An oriented box standing on ``plane`` around the occupied points above it.

    Args:
        occupied_points: (N, 3) occupied grid vertices (e.g. ``OccupancyGrid.occupied_points``).
        plane: the support plane; its normal is flipped here if most points lie on its other side,
            unless ``oriented``: the normal already points to the object's side (the geometry
            step's plane, turned toward the cameras: the object is on the side they see the support
            from). The space behind a support is never seen, so the occupancy vote can keep more of
            it than of the object: a plaque on a wall, seen only from the front, has most of its
            occupied vertices behind the wall.
        margin: added to every side except the bottom (same units as the points). Grid vertices
            under-estimate the object by half a voxel on average, so ``0.5 * grid.voxel`` (plus any
            safety) is a sensible value.

    Returns:
        ``Box(center, axes, half_extents)`` with ``axes`` rows ``(first side, second side, normal)``
        (right-handed) and its bottom face on the plane.

    Raises:
        InputError: no finite point, or none strictly above the plane.
    """
    p = np.asarray(occupied_points, dtype=np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] == 0:
        raise InputError("fit_box: no occupied points")
    if margin < 0 or not np.isfinite(margin):
        raise ValueError(f"fit_box: margin must be finite and >= 0, got {margin}")
    sd = plane.signed_distance(p)
    if not oriented and np.median(sd) < 0:  # the normal must point to the object
        plane, sd = plane.flipped(), -sd
    above = strictly_above(p, sd)
    if not above.any():
        raise InputError("fit_box: no occupied point above the plane (the points have no height)")
    p, sd = p[above], sd[above]
    u, v, n = plane.basis()
    foot = p - sd[:, None] * n  # projections onto the plane
    origin = np.median(foot, axis=0)
    origin = origin - plane.signed_distance(origin[None])[0] * n
    xy = np.stack([(foot - origin) @ u, (foot - origin) @ v], axis=1)
    d, lo, hi = min_area_rect(xy)
    a0 = d[0] * u + d[1] * v
    a0 /= np.linalg.norm(a0)
    a1 = np.cross(n, a0)
    mid = (lo + hi) / 2.0
    height = float(sd.max()) + margin
    center = origin + mid[0] * a0 + mid[1] * a1 + 0.5 * height * n
    half = np.array([(hi[0] - lo[0]) / 2.0 + margin, (hi[1] - lo[1]) / 2.0 + margin, 0.5 * height])
    return Box(center, np.stack([a0, a1, n]), half)


# --------------------------------------------------------------------------------------------
# exact IoU
# --------------------------------------------------------------------------------------------


def _halfspaces(box: Box, shift: np.ndarray) -> np.ndarray:
    """Rows ``[a, b]`` with ``a . x + b <= 0`` inside the box (coordinates relative to ``shift``)."""
    c, a, h = (np.asarray(v, dtype=np.float64) for v in box)
    c = c - shift
    return np.concatenate([np.concatenate([a, (-(a @ c) - h)[:, None]], axis=1),
                           np.concatenate([-a, ((a @ c) - h)[:, None]], axis=1)])


def box_volume(box: Box) -> float:
    return float(8.0 * np.prod(np.asarray(box[2], dtype=np.float64)))


def intersection_volume(a: Box, b: Box) -> float:
    """Exact volume of the intersection of two oriented boxes (0 when they only touch)."""
    shift = np.asarray(a[0], dtype=np.float64)
    hs = np.concatenate([_halfspaces(a, shift), _halfspaces(b, shift)])
    norm = np.linalg.norm(hs[:, :3], axis=1)
    # Chebyshev centre: the deepest interior point, maximising the inscribed radius r
    res = linprog(np.array([0.0, 0.0, 0.0, -1.0]), A_ub=np.concatenate([hs[:, :3], norm[:, None]], axis=1),
                  b_ub=-hs[:, 3], bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    scale = max(float(np.max(np.asarray(a[2]))), float(np.max(np.asarray(b[2]))), 1e-300)
    if res.status != 0 or res.x[3] <= 1e-9 * scale:
        return 0.0
    try:
        inter = HalfspaceIntersection(hs, res.x[:3])
        return float(ConvexHull(inter.intersections).volume)
    except QhullError:
        return 0.0


def box_iou(a: Box, b: Box) -> float:
    """Exact intersection over union of two oriented boxes, in [0, 1]."""
    inter = intersection_volume(a, b)
    union = box_volume(a) + box_volume(b) - inter
    return float(inter / union) if union > 0 else 0.0


def principal_axes_box(points: np.ndarray, margin: float = 0.0) -> Box:
    """The box along the principal axes of ``points`` (no support plane), grown by ``margin`` on
    every side: the unrectified box of NeRaser's ablation, and the box when a scene has no plane."""
    p = np.asarray(points, float).reshape(-1, 3)
    if len(p) < 4:
        raise ValueError("principal_axes_box: needs at least 4 occupied points")
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    local = (p - c) @ vt.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    return Box(c + 0.5 * (lo + hi) @ vt, vt, 0.5 * (hi - lo) + margin)


# --------------------------------------------------------------------------------------------
# skip boxes of the erase step
# --------------------------------------------------------------------------------------------


def grow_box(box: Box, normal, margin: float) -> Box:
    """``box`` grown by ``margin`` on its sides and top, not below: the face on the plane stays.

    The stage-one field's surfaces are blurred over about a voxel, so the object's density reaches
    past the tight box fitted to the masks; the skip box must cover that, without cutting into the
    support under it.
    """
    c, a, h = (np.asarray(x, float) for x in box)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    k = int(np.argmax(np.abs(a @ n)))  # the box axis closest to the plane normal
    grow = np.full(3, float(margin))
    grow[k] = 0.5 * margin
    up = a[k] if a[k] @ n > 0 else -a[k]
    return Box(c + 0.5 * margin * up, a, h + grow)


def skip_box_for(box: Box, plane: PlaneFit | None, voxel: float, margin: float | str = "auto") -> tuple[Box, float]:
    """The skip box for a stage-one field: ``box`` grown by ``margin`` (``"auto"``: two voxels of
    the field's grid, ``voxel`` its edge in normalized units where the content is). ``plane`` (the
    support plane, None without one): grown on its sides and top (:func:`grow_box`), else on every
    side. Returns the box and the margin."""
    m = 2.0 * voxel if margin == "auto" else float(margin)
    if plane is None:  # no support plane (geometry.plane: none): grow on every side
        return Box(box.center, box.axes, np.asarray(box.half_extents) + m), m
    return grow_box(box, plane.normal, m), m


def unrectified_boxes(points: np.ndarray, boxes: list[Box], margin: float) -> list[Box]:
    """Baseline (c): per object, the principal-axes box of its occupied points (``points``,
    normalized; each assigned to the nearest of the rectified ``boxes``), grown by ``margin``; an
    object with fewer than 4 points keeps its rectified box."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if len(boxes) == 1:
        return [principal_axes_box(pts, margin)]
    # distance outside each box (0 inside), in the box's own axes
    dist = np.stack([np.linalg.norm(np.maximum(np.abs((pts - b.center) @ np.asarray(b.axes).T) - b.half_extents, 0), axis=1)
                     for b in boxes])
    owner = np.argmin(dist, axis=0)
    return [principal_axes_box(pts[owner == k], margin) if (owner == k).sum() >= 4 else b for k, b in enumerate(boxes)]
