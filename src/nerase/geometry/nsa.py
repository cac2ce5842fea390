"""The never-seen area (NSA, NeRaser section 3.6): the part of the object's footprint no camera sees.

The support plane around the box's footprint (grown by a margin) is sampled on a square grid of
cells aligned with the box. A cell (its centre P) is SEEN by a camera when

* the camera is on the object's side of the plane,
* P is in front of the camera and projects inside the image, and
* the ray from the camera to P is not blocked by the object box: it does not enter the box before
  reaching P (:func:`nerase.rays.ray_box_intersect`, with a tiny epsilon so that a ray leaving the
  box through its bottom face exactly at P, i.e. P on the face's edge, does not count as blocked).

With ``masks`` (optional, recommended) a ray the box blocks still sees P when no mask covers P's
pixel: the box over-approximates round objects (a can's box has 27 % more footprint than the can, a
ball's box hides far more than the ball), the silhouettes do not. The masks must show everything
that can hide the support near the object, i.e. the union of all objects' masks (``scene.mask``),
not the object's alone, which leaves out its parts hidden behind other objects. A pixel position
is covered when the bilinear mask value there exceeds ``MASK_COVER`` (0.05: almost any overlap with
the 2 x 2 pixels around it): with exact masks a truly hidden cell is then (almost) never called
seen, and the overshoot is a fraction of a pixel.
``mask_margin_px`` dilates the masks further, for masks that may be too tight.

With ``depth`` (the scene's depth maps or a depth function, as the occupancy vote takes) a camera
also does not see P when the depth at P's pixel is clearly nearer than P (by more than
:data:`HIDDEN_REL` of P's depth): something stands in front, the object where its mask falls
short, or another object the masks do not cover (the can in front of the phone-like sim's box in
the views that look past it at its footprint: with the box's mask alone those views saw the whole
footprint and the never-seen area shrank to nothing). Where the depth has no value the box and the
masks decide, as without depth.

The support ends somewhere (a bench's end, a table's edge), and its plane runs on beyond it in
mid-air: a forward-facing sweep sees none of the plane behind an object at a bench's end, where no
support is, and the area grew into that mid-air (ff_bench_b's never-seen area reached 0.33 m past
the bench's back edge, four times the box's footprint, and was painted as stone over the paving and
the hedge behind). With depth, each view that sees a cell also says whether a surface is there: its
depth at the cell's pixel within :data:`ON_PLANE_REL` of the cell's (the support) or beyond it
(the view looks past the plane there: no support). The support is the convex hull of the cells more
views put on it than past it, and of the footprint (the object stands on it); never-seen cells
outside it are left out (``off_support_area``; the removal fills them as the rest of what no photo
saw). Without depth, or where no view looks past the plane, nothing is left out.

The NSA is the set of never-seen cells whose 8-connected region touches the footprint, returned as
a raster, an area, 3D polygons on the plane (tracing the cells' outer edges, so the polygon covers
every NSA cell) and the main polygon projected into every frame (clipped to the near plane and the
image; frames that see none of it get no entry). This is tighter than NeRaser's whole footprint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from nerase.camera import NEAR, camera_to_pixels, in_image, project_points, sample_bilinear, world_to_camera
from nerase.geometry.box import box_corners
from nerase.geometry.plane import PlaneFit
from nerase.geometry.sources import DepthSource, MaskSource, depth_getter, mask_getter
from nerase.io import InputError
from nerase.rays import Box, ray_box_intersect
from nerase.scene import Scene

#: Automatic grid: cells of footprint radius / CELLS_PER_RADIUS, at most MAX_CELLS across; the margin
#: starts at MARGIN_START x the footprint radius and grows by MARGIN_GROWTH while the NSA reaches the
#: grid's edge, up to MARGIN_LIMIT x max(footprint radius, box height).
CELLS_PER_RADIUS, MAX_CELLS = 60, 1500
MARGIN_START, MARGIN_GROWTH, MARGIN_LIMIT = 0.25, 2.5, 1.5
#: A pixel position is covered when the bilinear mask value there exceeds this. 0 (any of the 2 x 2
#: pixels around it masked) is strictly conservative but overshoots by up to a pixel, which is 18 % of
#: the area of a 3-pixel NSA (the multi scene's ball); 0.05 ignores positions ~1 px from the nearest
#: masked pixel centre: ball 13 % with 0.997 of the true NSA inside, and 0.97-0.999 inside on every
#: built-in scene; 0.1 already drops grazing and small_object below 0.95 inside. Measured by
#: benchmarks/geometry_bench.py.
MASK_COVER = 0.05
#: With depth: a view does not see a cell whose pixel's depth is nearer than the cell by more than
#: this share of the cell's depth: about the estimate's median error (sensor noise is a few tenths
#: of a percent). Along the footprint's edges the object's own surface is within it of the plane,
#: so a view whose mask falls short still sees a band there (3 % left a 3.6 cm band at 1.2 m; on
#: the test's analytic box 1 % brings the area back to 85 % of what exact masks give).
HIDDEN_REL = 0.01
#: A pixel whose depth is within this share of the plane's along its ray lies on the plane (the
#: support is there); beyond it, the view looks past the plane. Estimated depth's median error is a
#: few percent; a support's end drops by far more (a bench's 0.45 m to the paving).
ON_PLANE_REL = 0.05
#: A ray entering the box less than this (relative to its length) before the cell is not blocked.
BLOCK_EPS = 1e-9


@dataclass
class NSA:
    """A never-seen area on the support plane (normalized coordinates).

    ``raster[r, c]`` is the cell with centre ``grid["origin"] + (c * u_axis + r * v_axis) * cell_size``.
    ``area`` counts NSA cells (cell_size^2 each). ``polygon_3d`` is the largest outer polygon,
    ``polygons_3d`` all of them; ``frame_polygons`` maps frame names to ``[[u, v], ...]`` pixels.
    ``seen_count`` is the number of frames seeing each cell; ``truncated`` says that the NSA reaches
    the grid's edge (it may extend beyond); ``off_support_area`` is the never-seen area left out as
    lying off the support (module docstring).
    """

    polygon_3d: np.ndarray
    polygons_3d: list[np.ndarray]
    area: float
    raster: np.ndarray
    grid: dict
    frame_polygons: dict[str, list[list[float]]] = field(default_factory=dict)
    seen_count: np.ndarray | None = None
    truncated: bool = False
    off_support_area: float = 0.0


# --------------------------------------------------------------------------------------------
# polygon helpers
# --------------------------------------------------------------------------------------------


def _clip(poly: np.ndarray, inside, cross) -> np.ndarray:
    """One Sutherland-Hodgman pass: keep the part of ``poly`` where ``inside`` holds."""
    if len(poly) == 0:
        return poly
    out = []
    prev = poly[-1]
    prev_in = inside(prev)
    for cur in poly:
        cur_in = inside(cur)
        if cur_in != prev_in:
            out.append(cross(prev, cur))
        if cur_in:
            out.append(cur)
        prev, prev_in = cur, cur_in
    return np.asarray(out, dtype=np.float64).reshape(-1, poly.shape[1])


def _axis_clip(poly: np.ndarray, axis: int, value: float, keep_greater: bool) -> np.ndarray:
    def inside(p):
        return p[axis] >= value if keep_greater else p[axis] <= value

    def cross(a, b):
        t = (value - a[axis]) / (b[axis] - a[axis])
        return a + t * (b - a)

    return _clip(poly, inside, cross)


def project_polygon(poly3d: np.ndarray, K: np.ndarray, c2w: np.ndarray, width: int, height: int,
                    near: float = NEAR) -> np.ndarray:
    """A 3D polygon's image in a camera: clipped to ``z >= near``, projected, clipped to the image.

    Returns (M, 2) pixel coordinates (pixel centres at integers), empty when nothing is visible.
    """
    cam = _axis_clip(world_to_camera(poly3d, c2w), 2, near, keep_greater=True)
    if len(cam) < 3:
        return np.zeros((0, 2))
    uv = camera_to_pixels(cam, K)  # clipped to z >= near, so not project_points' clamp to NEAR
    for axis, value, greater in ((0, -0.5, True), (0, width - 0.5, False), (1, -0.5, True), (1, height - 0.5, False)):
        uv = _axis_clip(uv, axis, value, greater)
        if len(uv) < 3:
            return np.zeros((0, 2))
    return uv


def points_in_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of (N, 2) points against a simple (M, 2) polygon, vectorised."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    inside = np.zeros(len(p), bool)
    x, y = p[:, 0], p[:, 1]
    for a, b in zip(q, np.roll(q, -1, axis=0), strict=True):
        straddles = (a[1] > y) != (b[1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= straddles & (x < x_cross)
    return inside


def raster_polygons(raster: np.ndarray) -> list[np.ndarray]:
    """Outer polygons (K, 2) in cell units (column, row) tracing the outer EDGES of the set cells.

    A corner raster (corner (r, c) at cell coordinates (c - 0.5, r - 0.5)) marks every corner of a set
    cell; the outer contours of that raster run along the cells' outer edges.
    """
    rows, cols = raster.shape
    corners = np.zeros((rows + 1, cols + 1), np.uint8)
    r = raster.astype(bool)
    corners[:-1, :-1] |= r
    corners[:-1, 1:] |= r
    corners[1:, :-1] |= r
    corners[1:, 1:] |= r
    contours, _ = cv2.findContours(corners, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    polys = [c.reshape(-1, 2).astype(np.float64) - 0.5 for c in contours if len(c) >= 3]
    return sorted(polys, key=lambda p: -abs(cv2.contourArea(p.astype(np.float32))))


# --------------------------------------------------------------------------------------------
# the NSA
# --------------------------------------------------------------------------------------------


def _footprint(box: Box, plane: PlaneFit):
    """Plane frame (origin on the plane under the box, u, v along the box, n) and footprint extents."""
    c, a, _ = (np.asarray(x, dtype=np.float64) for x in box)
    if plane.signed_distance(c[None])[0] < 0:
        plane = plane.flipped()
    n = plane.normal
    u = a[0] - (a[0] @ n) * n
    if np.linalg.norm(u) < 1e-6:  # the box's first axis is the normal: use its second
        u = a[1] - (a[1] @ n) * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    origin = c - plane.signed_distance(c[None])[0] * n
    rel = box_corners(box) - origin
    uv = np.stack([rel @ u, rel @ v], axis=1)
    height = float(max((rel @ n).max(), 0.0))
    return plane, origin, u, v, uv.min(axis=0), uv.max(axis=0), height


def never_seen_area(
    scene: Scene,
    box: Box,
    plane: PlaneFit,
    cell: float | None = None,
    margin: float | None = None,
    masks: MaskSource | None = None,
    mask_margin_px: int = 0,
    frames: Sequence[int] | None = None,
    depth: DepthSource | None = None,
) -> NSA:
    """The NSA of ``box`` standing on ``plane`` seen from ``frames`` (default: all) of ``scene``.

    Args:
        cell: cell edge (normalized units); default footprint radius / CELLS_PER_RADIUS.
        margin: grid margin around the footprint; default automatic (grown while truncated).
        masks: masks of everything that may hide the support (normally the union of all objects'
            masks), in the forms :func:`~nerase.geometry.occupancy.vote_occupancy` accepts: a ray the
            box blocks still sees a cell when no mask covers its pixel.
        mask_margin_px: masks are dilated by this many pixels first (covering more, seeing less).
        depth: None, ``"sensor"`` or ``depth_fn(i)`` (normalized z-depth, 0 = none): a view whose
            depth at a cell's pixel is nearer than the cell does not see it (module docstring).
    """
    plane, origin, u, v, lo, hi, height = _footprint(box, plane)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    if radius <= 0:
        raise ValueError("never_seen_area: the box has an empty footprint")
    get_mask = mask_getter(scene, masks) if masks is not None else None
    frames = list(range(len(scene))) if frames is None else list(frames)
    views = _views(scene, frames, get_mask, mask_margin_px, depth_getter(scene, depth))
    if margin is not None:
        return _nsa_on_grid(scene, box, plane, origin, u, v, lo, hi, cell, margin, views)
    limit = MARGIN_LIMIT * max(radius, height)
    m = MARGIN_START * radius
    while True:
        res = _nsa_on_grid(scene, box, plane, origin, u, v, lo, hi, cell, m, views)
        if not res.truncated or m >= limit:
            return res
        m = min(m * MARGIN_GROWTH, limit)


def _views(scene, frames, get_mask, margin_px, get_depth=None):
    """(frame index, float mask or None, normalized depth or None) for the frames, masks dilated
    by ``margin_px``."""
    out = []
    kernel = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8) if margin_px > 0 else None
    for i in frames:
        m = get_mask(i) if get_mask is not None else None
        if m is not None:
            m = m.astype(np.uint8)
            if kernel is not None:
                m = cv2.dilate(m, kernel)
            m = m.astype(np.float32)
        d = get_depth(i) if get_depth is not None else None
        if d is not None:
            d = np.where(np.isfinite(d), d, 0)  # its own dtype: the comparison promotes exactly
            fr = scene.frames[i]
            if d.shape != (fr.height, fr.width):
                raise InputError(f"frame {fr.name}: depth is {d.shape[::-1]}, the frame {fr.width}x{fr.height}")
        out.append((i, m, d))
    return out


def _nsa_on_grid(scene, box, plane, origin, u, v, lo, hi, cell, margin, views) -> NSA:
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    width = float(np.max(hi - lo)) + 2 * margin
    if cell is None:
        cell = max(radius / CELLS_PER_RADIUS, width / MAX_CELLS)
    glo = lo - margin
    cols, rows = (np.ceil((hi + margin - glo) / cell).astype(int) + 1).tolist()
    g0 = origin + glo[0] * u + glo[1] * v  # centre of cell (0, 0)
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    local = np.stack([glo[0] + cc.ravel() * cell, glo[1] + rr.ravel() * cell], axis=1)
    pts = origin + local[:, :1] * u + local[:, 1:] * v

    seen = np.zeros(len(pts), np.int32)
    on_support = np.zeros(len(pts), np.int32)  # views whose depth puts a surface at the cell
    past = np.zeros(len(pts), np.int32)  # views whose depth lies beyond it
    for i, mask, depth in views:
        fr = scene.frames[i]
        cam = fr.c2w[:3, 3]
        if plane.signed_distance(cam[None])[0] <= 0:  # on the other side: it sees the support's underside
            continue
        uv, z = project_points(pts, fr.K, fr.c2w)
        idx = np.flatnonzero((z > NEAR) & in_image(uv, fr.width, fr.height))
        if idx.size == 0:
            continue
        ray = pts[idx] - cam
        dist = np.linalg.norm(ray, axis=1)
        t_enter, _, hit = ray_box_intersect(np.broadcast_to(cam, ray.shape), ray / dist[:, None], *box,
                                            dtype=np.float64)
        blocked = hit & (t_enter < dist * (1.0 - BLOCK_EPS))
        if mask is not None:
            blocked &= sample_bilinear(mask, uv[idx]) > MASK_COVER
        if depth is not None:  # something nearer at the cell's pixel hides it
            px = np.clip(np.round(uv[idx]).astype(np.int64), 0, [fr.width - 1, fr.height - 1])
            d = depth[px[:, 1], px[:, 0]]
            blocked |= (d > 0) & (d < z[idx] * (1.0 - HIDDEN_REL))
            on_support[idx] += ~blocked & (d > 0) & (np.abs(d - z[idx]) <= ON_PLANE_REL * z[idx])
            past[idx] += ~blocked & (d > z[idx] * (1.0 + ON_PLANE_REL))
        seen[idx[~blocked]] += 1

    seen_r = seen.reshape(rows, cols)
    inside_fp = np.all((local >= lo - 1e-12) & (local <= hi + 1e-12), axis=1).reshape(rows, cols)
    unseen = seen_r == 0
    off_support = unseen & ~_support_hull((on_support > past).reshape(rows, cols), inside_fp) \
        if past.any() else np.zeros_like(unseen)
    unseen &= ~off_support
    _, labels = cv2.connectedComponents(unseen.astype(np.uint8), connectivity=8)
    touching = np.unique(labels[unseen & inside_fp])
    raster = np.isin(labels, touching[touching > 0]) & unseen
    truncated = bool(raster[0].any() or raster[-1].any() or raster[:, 0].any() or raster[:, -1].any())
    # the mid-air cells left out, as far as they join the area (its unseen region with them kept)
    _, joined = cv2.connectedComponents((unseen | off_support).astype(np.uint8), connectivity=8)
    near = np.unique(joined[raster])
    off_area = float((off_support & np.isin(joined, near[near > 0])).sum()) * cell * cell

    polys = [g0 + (p[:, :1] * u + p[:, 1:] * v) * cell for p in raster_polygons(raster)]
    main = polys[0] if polys else np.zeros((0, 3))
    frame_polys: dict[str, list[list[float]]] = {}
    if len(main):
        for i, _, _ in views:
            fr = scene.frames[i]
            uv = project_polygon(main, fr.K, fr.c2w, fr.width, fr.height)
            if len(uv) >= 3:
                frame_polys[fr.name] = uv.tolist()
    grid = {
        "origin": g0,
        "u_axis": u,
        "v_axis": v,
        "normal": plane.normal,
        "cell_size": float(cell),
        "shape": [rows, cols],
        "note": "cell (row r, col c) centre = origin + (c * u_axis + r * v_axis) * cell_size",
    }
    return NSA(main, polys, float(raster.sum()) * cell * cell, raster, grid, frame_polys, seen_r, truncated, off_area)


def _support_hull(support: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """The cells inside the convex hull of the ``support`` cells and the ``footprint`` (grid rasters)."""
    rr, cc = np.nonzero(support | footprint)
    hull = np.zeros(support.shape, np.uint8)
    if len(rr):
        pts = cv2.convexHull(np.stack([cc, rr], axis=1).astype(np.int32))
        cv2.fillConvexPoly(hull, pts, 1)
    return hull.astype(bool)
