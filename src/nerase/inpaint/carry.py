"""Carrying one inpainted never-seen area to every frame: the plane's homography and Poisson blending.

NeRaser section 3.7: the NSA lies on the support plane, so a patch painted in one reference frame
maps into any other frame by the homography that plane induces between the two cameras. With
world-to-camera maps ``X_k = R_k X + t_k`` (OpenCV axes) and the plane ``n . X + d = 0`` (world),
the plane in camera 1 is ``n1 . X_1 + d1 = 0`` with ``n1 = R_1 n``, ``d1 = d - n1 . t_1``; the relative
motion ``R = R_2 R_1^T``, ``t = t_2 - R t_1`` maps points of that plane by ``X_2 = (R - t n1^T / d1) X_1``,
so ``H = K_2 (R - t n1^T / d1) K_1^-1`` (pixel centres at integer coordinates, as everywhere here).

The warped patch is blended into the target frame by Poisson image editing (Perez et al. 2003):
inside the region the result keeps the patch's gradients (its texture) while its boundary values
come from the target frame, so a patch painted under the reference frame's lighting meets each
frame's own colours without a seam. :func:`poisson_blend` solves that sparse system directly (one
factorisation for the three channels), which, unlike ``cv2.seamlessClone``, works for regions that
touch the image border (the border pixels get a zero-gradient condition).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from nerase.camera import camera_rays


def warp_patch(image: np.ndarray, H: np.ndarray, size: tuple[int, int], border: float | None = None) -> np.ndarray:
    """``image`` (float HxW[xC]) warped by ``H`` into a ``size = (width, height)`` frame (bilinear);
    outside the source: its edge replicated, or the constant ``border``."""
    mode = {"borderMode": cv2.BORDER_REPLICATE} if border is None else {"borderMode": cv2.BORDER_CONSTANT, "borderValue": border}
    return cv2.warpPerspective(np.asarray(image, np.float32), np.asarray(H, np.float64), size, flags=cv2.INTER_LINEAR, **mode)


def poisson_blend(target: np.ndarray, source: np.ndarray, region: np.ndarray) -> np.ndarray:
    """``target`` with ``region`` replaced by ``source``'s gradients, matched to ``target`` at the edge.

    Solves ``laplacian(f) = laplacian(source)`` inside ``region`` with ``f = target`` on the pixels
    around it; at the image border a missing neighbour is dropped (Neumann condition). Float images
    in [0, 1]; the result is clipped to [0, 1].
    """
    tgt = np.asarray(target, np.float64)
    src = np.asarray(source, np.float64)
    reg = np.asarray(region, bool)
    if tgt.shape != src.shape or reg.shape != tgt.shape[:2]:
        raise ValueError(f"poisson_blend: shapes differ: target {tgt.shape}, source {src.shape}, region {reg.shape}")
    out = tgt.copy()
    if not reg.any():
        return out.astype(np.float32)
    h, w = reg.shape
    vs, us = np.nonzero(reg)
    idx = -np.ones((h, w), np.int64)
    idx[vs, us] = np.arange(len(vs))
    n = len(vs)
    chans = tgt.shape[2] if tgt.ndim == 3 else 1
    tgt3 = tgt.reshape(h, w, chans)
    src3 = src.reshape(h, w, chans)
    rows, cols, vals = [], [], []
    b = np.zeros((n, chans))
    diag = np.zeros(n)
    for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        nv, nu = vs + dv, us + du
        inside = (nv >= 0) & (nv < h) & (nu >= 0) & (nu < w)
        k = np.flatnonzero(inside)
        diag[k] += 1.0
        b[k] += src3[vs[k], us[k]] - src3[nv[k], nu[k]]  # the guidance field
        j = idx[nv[k], nu[k]]
        unknown = j >= 0
        rows.append(k[unknown])
        cols.append(j[unknown])
        vals.append(-np.ones(int(unknown.sum())))
        known = k[~unknown]
        b[known] += tgt3[nv[known], nu[known]]
    if not np.any(diag > 0):
        return out.astype(np.float32)
    a = sp.csc_matrix(
        (np.concatenate([diag, *vals]), (np.concatenate([np.arange(n), *rows]), np.concatenate([np.arange(n), *cols]))),
        shape=(n, n),
    )
    # a region that touches no known pixel (the whole image) has no boundary values: anchor its mean
    if not _has_boundary(reg):
        return src.astype(np.float32)
    solve = spla.factorized(a)
    x = np.stack([solve(b[:, c]) for c in range(chans)], axis=1)
    res = out.reshape(h, w, chans)
    res[vs, us] = x
    return np.clip(res.reshape(tgt.shape), 0.0, 1.0).astype(np.float32)


def _has_boundary(region: np.ndarray) -> bool:
    return bool((cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0).sum() > region.sum())


def polygon_mask(polygon: Sequence[Sequence[float]], width: int, height: int) -> np.ndarray:
    """Pixels (centres at integers) inside a polygon given in pixel coordinates."""
    from nerase.geometry.nsa import points_in_polygon

    poly = np.asarray(polygon, np.float64).reshape(-1, 2)
    out = np.zeros((height, width), bool)
    if len(poly) < 3:
        return out
    lo = np.clip(np.floor(poly.min(axis=0)).astype(int), 0, [width - 1, height - 1])
    hi = np.clip(np.ceil(poly.max(axis=0)).astype(int), 0, [width - 1, height - 1])
    vv, uu = np.mgrid[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
    inside = points_in_polygon(np.stack([uu.ravel(), vv.ravel()], axis=1), poly)
    out[vv.ravel()[inside], uu.ravel()[inside]] = True
    return out


def plane_region_mask(K, c2w, polygon_3d, normal, offset: float, grow: float, width: int, height: int) -> np.ndarray:
    """Pixels whose ray meets the plane ``normal . X + offset = 0`` (in front of the camera) within
    ``grow`` of the plane polygon ``polygon_3d`` (M, 3), or inside it.

    The region is grown ON THE PLANE, not in the image: grown in pixels, a region seen at a grazing
    angle reaches up off the plane into what stands behind it, which the plane's homography then
    carries to the wrong place in the other frames. The polygon is rasterized in the plane's own 2D
    coordinates (cells of ``grow / 8``, or 1/256 of its extent when ``grow`` is 0) and dilated by a
    disc of radius ``grow``; each pixel looks up its plane point there.
    """
    poly = np.asarray(polygon_3d, np.float64).reshape(-1, 3)
    out = np.zeros((height, width), bool)
    if len(poly) < 3:
        return out
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    p2 = np.stack([poly @ e1, poly @ e2], axis=1)
    extent = float(np.ptp(p2, axis=0).max())
    cell = grow / 8.0 if grow > 0 else extent / 256.0
    cell = max(cell, extent / 2048.0, 1e-9)
    lo = p2.min(axis=0) - grow - 2 * cell
    shape = np.ceil((p2.max(axis=0) + grow + 2 * cell - lo) / cell).astype(int) + 1
    grid = np.zeros((shape[1], shape[0]), np.uint8)
    cv2.fillPoly(grid, [np.round((p2 - lo) / cell).astype(np.int32)], 1)
    r = int(np.ceil(grow / cell))
    if r > 0:
        grid = cv2.dilate(grid, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    o, dirs, _ = camera_rays(K, c2w, width, height, dtype=np.float64)
    dirs = dirs.reshape(height, width, 3)
    o = o[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(o @ n + float(offset)) / (dirs @ n)
    hit = np.isfinite(t) & (t > 0)
    pts = o + dirs * np.where(hit, t, 0.0)[..., None]
    cu = np.round((pts @ e1 - lo[0]) / cell).astype(np.int64)
    cv = np.round((pts @ e2 - lo[1]) / cell).astype(np.int64)
    hit &= (cu >= 0) & (cu < shape[0]) & (cv >= 0) & (cv < shape[1])
    out[hit] = grid[cv[hit], cu[hit]] > 0
    return out


def choose_reference(scene, nsa_polygon: np.ndarray, normal: np.ndarray, frames: Sequence[int] | None = None):
    """The frame that sees the NSA most frontally and largest: max of (projected area x cos of view angle).

    ``nsa_polygon`` (M, 3) normalized world; the view angle is between the plane normal and the ray
    from the polygon's centre to the camera. Returns ``(index, scores)``; ``scores[i]`` is 0 for a
    frame that does not see the polygon (or sees it from below).
    """
    from nerase.geometry.nsa import project_polygon

    poly = np.asarray(nsa_polygon, np.float64).reshape(-1, 3)
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    centre = poly.mean(axis=0)
    frames = list(range(len(scene))) if frames is None else list(frames)
    scores = np.zeros(len(scene))
    for i in frames:
        fr = scene.frames[i]
        to_cam = fr.c2w[:3, 3] - centre
        cos = float(to_cam @ n / max(np.linalg.norm(to_cam), 1e-12))
        if cos <= 0:
            continue
        uv = project_polygon(poly, fr.K, fr.c2w, fr.width, fr.height)
        if len(uv) < 3:
            continue
        scores[i] = abs(cv2.contourArea(uv.astype(np.float32))) * cos
    if not scores.any():
        raise ValueError("choose_reference: no frame sees the never-seen area's polygon from above the plane")
    return int(np.argmax(scores)), scores
