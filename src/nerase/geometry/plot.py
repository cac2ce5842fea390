"""One picture of the estimated geometry over a frame: support samples, plane grid, box, NSA.

Every primitive is clipped to the camera's near plane in 3D before projection (lines and polygons
behind the camera are cut, never wrapped around), then drawn anti-aliased with OpenCV.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import cv2
import numpy as np

from nerase.camera import NEAR, in_image, project_points
from nerase.geometry.box import BOX_EDGES, box_corners
from nerase.geometry.nsa import NSA, project_polygon
from nerase.geometry.plane import PlaneFit
from nerase.io import atomic_file
from nerase.rays import Box

#: RGB colours of the layers.
COLORS = {"points": (255, 220, 0), "plane": (90, 200, 90), "box": (255, 60, 60), "nsa": (200, 60, 255)}
SHIFT = 4  # fractional bits for sub-pixel drawing


def _segment_uv(a: np.ndarray, b: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> np.ndarray | None:
    """A 3D segment clipped to the near plane and projected: (2, 2) pixels or None."""
    m = np.asarray(c2w, dtype=np.float64)
    ca, cb = (np.stack([a, b]) - m[:3, 3]) @ m[:3, :3]
    if ca[2] < NEAR and cb[2] < NEAR:
        return None
    if ca[2] < NEAR or cb[2] < NEAR:
        t = (NEAR - ca[2]) / (cb[2] - ca[2])
        p = ca + t * (cb - ca)
        ca, cb = (p, cb) if ca[2] < NEAR else (ca, p)
    cam = np.stack([ca, cb])
    k = np.asarray(K, dtype=np.float64)
    return np.stack([(k[0, 0] * cam[:, 0] + k[0, 1] * cam[:, 1]) / cam[:, 2] + k[0, 2],
                     k[1, 1] * cam[:, 1] / cam[:, 2] + k[1, 2]], axis=1)


def _clip_segment(a: np.ndarray, b: np.ndarray, lo: float, hi_x: float, hi_y: float):
    """Liang-Barsky: the part of segment a-b inside [lo, hi_x] x [lo, hi_y], or None (float64)."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for p, q in ((-d[0], a[0] - lo), (d[0], hi_x - a[0]), (-d[1], a[1] - lo), (d[1], hi_y - a[1])):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return None
    return a + t0 * d, a + t1 * d


def _fixed(p: np.ndarray, scale: int) -> tuple[int, int]:
    """Pixel coordinates of the original image to sub-pixel integers of the upscaled picture."""
    q = np.round((np.asarray(p) * scale + (scale - 1) / 2.0) * (1 << SHIFT)).astype(np.int64)
    return int(q[0]), int(q[1])


def _line(img: np.ndarray, uv: np.ndarray, color, thickness: int, scale: int) -> None:
    h, w = img.shape[0] // scale, img.shape[1] // scale
    seg = _clip_segment(uv[0], uv[1], -1.0, w, h)  # in float first: far-away ends stay exact
    if seg is not None:
        cv2.line(img, _fixed(seg[0], scale), _fixed(seg[1], scale), color, thickness, cv2.LINE_AA, SHIFT)


def draw_geometry(
    image: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    plane: PlaneFit | None,
    box: Box | None,
    nsa: NSA | None,
    points: np.ndarray | None = None,
    path: str | os.PathLike | None = None,
    scale: int = 2,
    grid_lines: int = 9,
    more_boxes: Sequence[Box] = (),
    more_nsas: Sequence[NSA] = (),
) -> np.ndarray:
    """Draw the geometry over ``image`` (uint8 HxWx3 RGB) seen by the camera ``K``, ``c2w``.

    Layers: the NSA polygon (translucent fill and outline), plane grid lines around the box (or
    around the plane point nearest the camera's view), the box's 12 edges and the ``points``
    (e.g. support samples); ``more_boxes`` / ``more_nsas``: the other objects' (masks over several
    objects), drawn the same way. The picture is upscaled ``scale`` times for legibility; with ``path``
    it is also written as PNG (atomically). Returns the RGB picture.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"draw_geometry: image must be HxWx3, got {img.shape}")
    h, w = img.shape[:2]
    out = cv2.resize(img.astype(np.uint8), (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    out = np.ascontiguousarray(out)
    out = _draw_nsas(out, [a for a in (nsa, *more_nsas) if a is not None and len(a.polygon_3d)], K, c2w, scale)
    if plane is not None:
        _draw_plane_grid(out, plane, box, K, c2w, grid_lines, scale)
    for b in (b for b in (box, *more_boxes) if b is not None):
        _draw_box(out, b, K, c2w, scale)
    if points is not None and len(points):
        _draw_points(out, points, K, c2w, scale)
    if path is not None:
        _write_png(path, out)
    return out


def _draw_nsas(out: np.ndarray, nsas: list[NSA], K: np.ndarray, c2w: np.ndarray, scale: int) -> np.ndarray:
    """The NSAs' polygons over ``out``: a translucent fill and an outline (a new picture)."""
    if not nsas:
        return out
    h, w = out.shape[0] // scale, out.shape[1] // scale
    layer = out.copy()
    for poly in (p for a in nsas for p in a.polygons_3d):
        uv = project_polygon(poly, K, c2w, w, h)
        if len(uv) >= 3:
            pts = np.array([_fixed(p, scale) for p in uv], dtype=np.int32)
            cv2.fillPoly(layer, [pts], COLORS["nsa"], cv2.LINE_AA, SHIFT)
            cv2.polylines(out, [pts], True, COLORS["nsa"], 1, cv2.LINE_AA, SHIFT)
    return cv2.addWeighted(layer, 0.45, out, 0.55, 0.0)


def _draw_plane_grid(out: np.ndarray, plane: PlaneFit, box: Box | None, K: np.ndarray, c2w: np.ndarray,
                     grid_lines: int, scale: int) -> None:
    """Plane grid lines (in place) around the box, or around the plane point nearest the camera's view."""
    if box is not None:
        center = np.asarray(box[0], dtype=np.float64)
        half = 3.0 * float(np.max(np.asarray(box[2])[:2]))
        hint = np.asarray(box[1], dtype=np.float64)[0]
    else:  # the plane point straight ahead of the camera, or the one closest to it
        m = np.asarray(c2w, dtype=np.float64)
        fwd = m[:3, 2]
        denom = float(fwd @ plane.normal)
        t = -float(plane.signed_distance(m[:3, 3][None])[0]) / denom if abs(denom) > 1e-9 else -1.0
        center = m[:3, 3] + t * fwd if t > 0 else m[:3, 3]
        half, hint = 1.0, None
    u, v, n = plane.basis(hint)
    center = center - plane.signed_distance(center[None])[0] * n
    for s in np.linspace(-half, half, grid_lines):
        for a, b in ((center + s * u - half * v, center + s * u + half * v),
                     (center - half * u + s * v, center + half * u + s * v)):
            for k in range(16):  # in pieces, so that perspective bends are followed
                p0 = a + (b - a) * (k / 16.0)
                p1 = a + (b - a) * ((k + 1) / 16.0)
                uv = _segment_uv(p0, p1, K, c2w)
                if uv is not None:
                    _line(out, uv, COLORS["plane"], 1, scale)


def _draw_box(out: np.ndarray, box: Box, K: np.ndarray, c2w: np.ndarray, scale: int) -> None:
    """The box's 12 edges (in place)."""
    corners = box_corners(box)
    for i, j in BOX_EDGES:
        uv = _segment_uv(corners[i], corners[j], K, c2w)
        if uv is not None:
            _line(out, uv, COLORS["box"], 2, scale)


def _draw_points(out: np.ndarray, points: np.ndarray, K: np.ndarray, c2w: np.ndarray, scale: int) -> None:
    """The points in front of the camera and inside the image, as dots (in place)."""
    h, w = out.shape[0] // scale, out.shape[1] // scale
    uv, z = project_points(points, K, c2w)
    ok = (z > NEAR) & in_image(uv, w, h)
    for p in uv[ok]:
        cv2.circle(out, _fixed(p, scale), max(1, scale // 2) << SHIFT, COLORS["points"], -1, cv2.LINE_AA, SHIFT)


def _write_png(path: str | os.PathLike, out: np.ndarray) -> None:
    """The RGB picture as a PNG file, atomically."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
    if not ok:
        raise OSError(f"{path}: could not encode the picture")
    with atomic_file(path, "wb") as fh:
        fh.write(buf.tobytes())
