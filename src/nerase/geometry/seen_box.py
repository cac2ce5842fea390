"""The object's box where the cameras see it from one side (a forward-facing capture).

A visual hull is bounded on a side only by views that look along that side. A sweep of 20-40
degrees in front of a box sees its front, perhaps one side face and the top; behind the object
every silhouette cone widens with distance, so the hull is an open column that only the grid's
bounds end, and past the side face no camera sees it widens into a wedge. Depth carving cannot
help there: that space is behind the object in every view. :func:`fit_box` of such a hull follows
the column and the wedge (on the forward-facing bench sims: a box turned 12 degrees off the
object's, reaching 3-9 cm past its unseen side and back, IoU 0.51-0.66).

:func:`fit_seen_box` keeps :func:`~nerase.geometry.box.fit_box`'s box wherever the cameras see
every side of it (the sides' outward normals each face some camera by at least
``SEEN_DEG``: an orbit's box is unchanged) or the hull is closed (:func:`hull_open`: no occupied
vertex on the grid's border above the plane; a plaque on a wall, the fox's head, whose sides in
the wall's plane the silhouettes bound, keep their box). Where some side faces no camera and the
hull is open:

1. **orientation** from the object's visible faces: its surface points (the depth inside its
   masks) projected onto the plane lie on lines where a vertical face was seen; the footprint's
   axes are the dominant direction of those lines, modulo 90 degrees
   (:func:`face_direction`); the hull's own rectangle where no face is seen;
2. **seen sides** where the visible surface lies (its ``EXTENT_Q`` / ``1 - EXTENT_Q`` quantile along
   the axis, within the hull): a seen face's depth places it, the hull past it is depth noise that
   did not carve;
3. **unseen sides** not past the hull, and no farther from the opposite side than the object's
   visible width (the larger of its surface's two footprint extents): the prior that an object
   seen from one side is no deeper than it is wide. A side the surface reaches past that keeps
   the surface's extent.

The height is the hull's, as in :func:`~nerase.geometry.box.fit_box`. What was done is returned
for ``box.json``: which sides no camera sees, where the orientation came from, the visible width
and how far the hull reached past each side of the box (normalized units).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from nerase.geometry.box import fit_box, grow_box, points_in_box, strictly_above
from nerase.geometry.occupancy import OccupancyGrid
from nerase.geometry.plane import PlaneFit
from nerase.rays import Box

#: A side is seen when some camera centre lies in front of its face at least this many degrees
#: off the face's plane (a face seen only at grazing angles places nothing).
SEEN_DEG = 10.0
#: The four footprint sides of a box, as (axis, sign): +first, -first, +second, -second.
SIDES = ((0, 1), (0, -1), (1, 1), (1, -1))
SIDE_NAMES = ("+first", "-first", "+second", "-second")
#: Quantile of the surface points' coordinate that places a seen side (robust to stray depth).
EXTENT_Q = 0.01
#: Face direction: neighbourhood radius (share of the footprint's extent), the fewest neighbours,
#: and how line-like a neighbourhood must be (1 - minor / major eigenvalue of its scatter).
FACE_RADIUS, FACE_MIN_NEIGHBOURS, FACE_LINEARITY = 0.12, 8, 0.9
#: Points on lines, at least, for a face direction (else the hull's rectangle is kept).
FACE_MIN_POINTS = 30
#: The hull is open where occupied vertices lie on the grid's border more than this many voxels
#: above the plane.
OPEN_ABOVE_VOXELS = 2.0


def unseen_sides(box: Box, cameras: np.ndarray, seen_deg: float = SEEN_DEG) -> list[bool]:
    """For each footprint side of ``box`` (:data:`SIDES`), whether no camera centre (N, 3) sees
    its face: lies in front of it by at least ``seen_deg`` degrees off the face's plane."""
    c, a, h = (np.asarray(v, np.float64) for v in box)
    cams = np.asarray(cameras, np.float64).reshape(-1, 3)
    out = []
    for axis, sign in SIDES:
        n = sign * a[axis]
        to = cams - (c + sign * h[axis] * a[axis])
        sin = (to @ n) / np.maximum(np.linalg.norm(to, axis=1), 1e-300)
        out.append(not bool(np.any(sin >= np.sin(np.radians(seen_deg)))))
    return out


def face_direction(xy: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The dominant direction (unit 2-vector, modulo 90 degrees) of the line-like parts of 2D
    points ``xy`` (the visible surface projected onto the plane), and how many points lie on lines;
    ``(None, n)`` where fewer than ``FACE_MIN_POINTS`` do.

    Each point's neighbours within ``FACE_RADIUS`` of the points' extent give its local direction
    where they lie on a line (linearity >= ``FACE_LINEARITY``); the directions are folded modulo 90
    degrees (angle x 4 on the circle) and the densest one, refined by the mean of those within 10
    degrees of it, is returned."""
    q = np.asarray(xy, np.float64).reshape(-1, 2)
    q = q[np.all(np.isfinite(q), axis=1)]
    if len(q) < FACE_MIN_POINTS:
        return None, 0
    extent = float(np.max(np.ptp(q, axis=0)))
    if extent <= 0:
        return None, 0
    tree = cKDTree(q)
    groups = tree.query_ball_point(q, FACE_RADIUS * extent)
    angles = []
    for g in groups:
        if len(g) < FACE_MIN_NEIGHBOURS:
            continue
        d = q[g] - q[g].mean(axis=0)
        w, v = np.linalg.eigh(d.T @ d)
        if w[1] <= 0 or 1.0 - w[0] / w[1] < FACE_LINEARITY:
            continue
        angles.append(np.arctan2(v[1, 1], v[0, 1]))
    if len(angles) < FACE_MIN_POINTS:
        return None, len(angles)
    four = np.mod(4.0 * np.asarray(angles), 2 * np.pi)  # a face and its perpendicular fold together
    hist, edges = np.histogram(four, bins=72, range=(0, 2 * np.pi))
    smooth = hist + 0.5 * (np.roll(hist, 1) + np.roll(hist, -1))
    k = int(np.argmax(smooth))
    peak = 0.5 * (edges[k] + edges[k + 1])
    near = np.abs(np.angle(np.exp(1j * (four - peak)))) <= np.radians(40.0)  # 10 degrees before folding
    mean = np.angle(np.mean(np.exp(1j * four[near]))) if near.any() else peak
    theta = mean / 4.0
    return np.array([np.cos(theta), np.sin(theta)]), len(angles)


def hull_open(grid: OccupancyGrid, plane: PlaneFit, above_voxels: float = OPEN_ABOVE_VOXELS) -> bool:
    """Whether the occupied vertices of ``grid`` reach its border more than ``above_voxels`` voxels
    above ``plane`` (its normal toward the object): there the views do not bound the hull (a
    forward-facing sweep's column behind the object), and only the grid's bounds end it. The space
    behind a support (a wall a plaque hangs on) is never seen either; below the plane it does not
    count."""
    vol = grid.volume()
    border = np.zeros(vol.shape, bool)
    border[[0, -1]], border[:, [0, -1]], border[:, :, [0, -1]] = True, True, True
    pts = grid.points.reshape(*vol.shape, 3)[vol & border]
    return bool(len(pts)) and bool(np.any(plane.signed_distance(pts) > above_voxels * grid.voxel))


def fit_seen_box(hull_points: np.ndarray, surface_points: np.ndarray | None, plane: PlaneFit,
                 cameras: np.ndarray, margin: float = 0.0, open_hull: bool = True) -> tuple[Box, dict]:
    """The object's box on ``plane`` (normal toward the object) from its occupied hull vertices
    and its visible surface points (both (N, 3), normalized; those outside the hull's box grown by
    half its size are another object's; ``surface_points`` None or empty: the hull's box), seen from ``cameras`` (centres, (N, 3)), grown by ``margin`` on its sides and top
    (:func:`~nerase.geometry.box.fit_box`'s margin). ``open_hull`` (:func:`hull_open`): whether the
    views leave the hull open above the plane; a closed hull (a plaque on a wall, whose in-plane
    sides the silhouettes bound) keeps its own box. Returns the box and what was done."""
    hull_box = fit_box(hull_points, plane, oriented=True)
    unseen = unseen_sides(hull_box, cameras)
    info = {"unseen_sides": [n for n, u in zip(SIDE_NAMES, unseen, strict=True) if u], "hull_open": bool(open_hull)}
    surf = None if surface_points is None else np.asarray(surface_points, np.float64).reshape(-1, 3)
    if surf is not None:  # this object's surface: inside its hull's box grown by half its size
        surf = surf[points_in_box(surf, Box(hull_box.center, hull_box.axes, 1.5 * np.asarray(hull_box.half_extents)))]
    kept = hull_box if margin == 0 else fit_box(hull_points, plane, margin=margin, oriented=True)
    if not any(unseen) or not open_hull or surf is None or len(surf) < FACE_MIN_POINTS:
        return kept, {**info, "fit": "occupancy"}
    n = np.asarray(plane.normal, np.float64)
    u, v, _ = plane.basis()
    hull = np.asarray(hull_points, np.float64).reshape(-1, 3)
    hull = hull[strictly_above(hull, plane.signed_distance(hull))]
    surf = surf[plane.signed_distance(surf) > 0]
    if len(surf) < FACE_MIN_POINTS:
        return kept, {**info, "fit": "occupancy", "why": "too few visible surface points above the plane"}
    origin = plane.point
    d, on_lines = face_direction(np.stack([(surf - origin) @ u, (surf - origin) @ v], axis=1))
    if d is None:
        axes = np.asarray(hull_box.axes, np.float64)
        info["orientation"] = f"occupancy (no visible face: {on_lines} surface points on lines)"
    else:
        a0 = d[0] * u + d[1] * v
        a0 /= np.linalg.norm(a0)
        axes = np.stack([a0, np.cross(n, a0), n])
        info["orientation"] = f"visible faces ({on_lines} surface points on lines)"
    hl, sl = (hull - origin) @ axes[:2].T, (surf - origin) @ axes[:2].T
    lo, hi = hl.min(axis=0), hl.max(axis=0)
    # the surface inside the hull: depth past it (a background pixel at the mask's edge) is not the object's
    s_lo = np.clip(np.quantile(sl, EXTENT_Q, axis=0), lo, hi)
    s_hi = np.clip(np.quantile(sl, 1.0 - EXTENT_Q, axis=0), s_lo, hi)
    width = float(np.max(s_hi - s_lo))
    height = float(plane.signed_distance(hull).max())
    box = Box(origin + 0.5 * height * n + ((lo + hi) / 2) @ axes[:2], axes,
              np.array([(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, height / 2]))
    unseen = unseen_sides(box, cameras)  # in the box's own orientation
    new_lo, new_hi = s_lo.copy(), s_hi.copy()  # seen sides: where the visible surface lies
    for (axis, sign), no_view in zip(SIDES, unseen, strict=True):
        if not no_view:
            continue
        if sign > 0:
            new_hi[axis] = max(s_hi[axis], min(hi[axis], new_lo[axis] + width))
        else:
            new_lo[axis] = min(s_lo[axis], max(lo[axis], new_hi[axis] - width))
    mid, half = (new_lo + new_hi) / 2, (new_hi - new_lo) / 2
    box = grow_box(Box(origin + 0.5 * height * n + mid @ axes[:2], axes, np.array([half[0], half[1], height / 2])), n, margin)
    info.update(fit="visible surface and occupancy", unseen_sides=[nm for nm, uu in zip(SIDE_NAMES, unseen, strict=True) if uu],
                visible_width=width,  # normalized units, as the box
                hull_past_box={nm: float(hi[a] - new_hi[a] if sg > 0 else new_lo[a] - lo[a])
                               for nm, (a, sg) in zip(SIDE_NAMES, SIDES, strict=True)})
    return box, info
