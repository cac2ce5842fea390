"""Plane-sweep stereo with normalized cross-correlation (classical multi-view stereo, CPU).

For a reference view and a few source views (see :mod:`nerase.depth.neighbours`):

1. fronto-parallel planes ``z = d`` in the reference camera, ``n_depths`` of them uniform in
   INVERSE depth between ``near`` and ``far`` (plane 0 at ``near``, the last at ``far``);
2. per plane and source, the source image is warped into the reference by the plane-induced
   homography (:func:`nerase.camera.plane_homography`, the plane ``f . X - (f . C + d) = 0`` in world
   with ``f`` the reference's forward axis and ``C`` its centre) with ``cv2.warpPerspective``
   (bicubic, :data:`INTERP`; borders replicated);
3. NCC over a ``window`` x ``window`` box of the grayscale images (box filters of mean, variance,
   covariance; :data:`NCC_EPS` guards the division): 1 = same pattern, 0 = unrelated or flat;
   a reference pixel whose centre maps outside the source scores :data:`NCC_OUTSIDE`;
4. per pixel the sources' NCCs are aggregated robustly, as the mean of the best ``ceil(S / 2)`` of
   the ``S`` sources (an occlusion in one source does not kill a pixel);
5. per pixel the best plane, refined to a sub-plane position by a parabola through the aggregated
   scores of its two neighbours (in plane index, i.e. in inverse depth).

A pixel is VALID when its reference window is textured (standard deviation of the grayscale
values, in [0, 1] units, at least ``min_std``), its best plane is neither the first nor the last
(the last: sky, or anything farther than ``far``), it matches strictly better at its best plane than
at a sentinel plane at infinity (:data:`AT_INFINITY`; sky and very distant content, whose parallax
is below even the far plane's, match best there, and the noise of a small window can otherwise
put their best a few planes before the last), its cost curve is not flat (the best score is at
least ``min_prominence`` above the curve's median) and the best score is at least ``min_ncc``.
Its confidence is the aggregated NCC there, in (0, 1]; invalid pixels have depth 0 and confidence
0 (as in ``depth/*.npy``: 0 = no depth). Nothing is ever NaN or infinite.

Depth is Z-DEPTH along the reference camera's z axis, in the units of the poses (normalized units
for a :class:`nerase.scene.Scene`'s ``c2w``). Images are uint8 (0..255) or float (0..1), RGB or gray.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import cv2
import numpy as np

from nerase.camera import in_image, plane_homography

#: Default number of depth planes.
N_DEPTHS = 64
#: Default NCC window edge (pixels, odd).
WINDOW = 7
#: Added to the product of the variances under the square root of the NCC: no division by zero
#: on flat windows (grayscale in [0, 1]; 1e-10 is far below any texture that counts, see MIN_STD).
NCC_EPS = 1e-10
#: NCC of a source at a plane where the reference pixel's centre maps outside that source.
NCC_OUTSIDE = -1.0
#: Smallest standard deviation (grayscale, [0, 1] units, over the window) of a textured window:
#: about 2.5 grey levels of 255, above the sensor noise of a flat wall.
MIN_STD = 0.01
#: Smallest aggregated NCC of a valid pixel.
MIN_NCC = 0.5
#: Smallest lead of the best aggregated NCC over the median of the pixel's cost curve: a flatter
#: curve (every depth matches equally well or badly) is no depth.
MIN_PROMINENCE = 0.1
#: The sentinel plane "at infinity" is this many times farther than ``far`` (a finite plane, so that
#: :func:`nerase.camera.plane_homography` applies; its parallax is a millionth of the far plane's).
AT_INFINITY = 1e6
#: Interpolation of the warps. Bicubic, not bilinear: bilinear blurs a warped image by an amount
#: that depends on the sub-pixel shift, which pulls the best depth towards whole-pixel disparities
#: ("pixel locking"). Measured on a synthetic textured plane at 5.2 - 5.5 px of disparity, the 90th
#: percentile of the depth error: 0.5 - 0.65 % bilinear, 0.3 - 0.4 % bicubic, at the same speed.
INTERP = cv2.INTER_CUBIC


class SweepResult(NamedTuple):
    """Per-pixel z-depth (0 where invalid), confidence in [0, 1] (0 where invalid), validity (bool)."""

    depth: np.ndarray
    confidence: np.ndarray
    valid: np.ndarray


def to_gray(img: np.ndarray) -> np.ndarray:
    """Grayscale float32 in [0, 1] of a uint8 (0..255) or float (0..1) RGB or gray image."""
    a = np.asarray(img)
    scale = 1.0 / 255.0 if a.dtype == np.uint8 else 1.0
    a = a.astype(np.float32) * np.float32(scale)
    if a.ndim == 3:
        a = cv2.cvtColor(np.ascontiguousarray(a[..., :3]), cv2.COLOR_RGB2GRAY)
    return np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)


def inverse_depth_planes(near: float, far: float, n_depths: int) -> np.ndarray:
    """``n_depths`` plane depths (float64), uniform in inverse depth from ``near`` to ``far``."""
    if not (0.0 < near < far) or not math.isfinite(far):
        raise ValueError(f"plane sweep: need 0 < near < far < inf, got near={near}, far={far}")
    if n_depths < 3:
        raise ValueError(f"plane sweep: need at least 3 planes, got {n_depths}")
    return 1.0 / np.linspace(1.0 / near, 1.0 / far, int(n_depths))


def fronto_parallel_homography(ref_K, ref_c2w, src_K, src_c2w, depth: float) -> np.ndarray:
    """Homography from reference pixels to source pixels for the plane ``z = depth`` of the reference."""
    m = np.asarray(ref_c2w, np.float64)
    f = m[:3, 2] / np.linalg.norm(m[:3, 2])
    return plane_homography(ref_K, m, src_K, src_c2w, f, -(f @ m[:3, 3] + depth))


def _box(a: np.ndarray, window: int) -> np.ndarray:
    return cv2.boxFilter(a, cv2.CV_32F, (window, window), normalize=True, borderType=cv2.BORDER_REFLECT)


def _inside(h: np.ndarray, u: np.ndarray, v: np.ndarray, width: int, height: int) -> np.ndarray:
    """bool HxW: whether the homography maps the reference pixels (``u`` [1, W], ``v`` [H, 1]) into the source."""
    x = h[0, 0] * u + h[0, 1] * v + h[0, 2]
    y = h[1, 0] * u + h[1, 1] * v + h[1, 2]
    w = h[2, 0] * u + h[2, 1] * v + h[2, 2]
    ok = w > 1e-12
    w = np.where(ok, w, 1.0)
    uv = np.stack([x / w, y / w], axis=-1).reshape(-1, 2)
    return ok & in_image(uv, width, height).reshape(ok.shape)


def _insert_top(top: list[np.ndarray], x: np.ndarray) -> None:
    """Insert the plane ``x`` into the element-wise descending ``top`` planes (keeps the largest)."""
    for j in range(len(top)):
        hi = np.maximum(top[j], x)
        x = np.minimum(top[j], x)
        top[j] = hi


def plane_sweep_depth(
    ref_image: np.ndarray,
    ref_K: np.ndarray,
    ref_c2w: np.ndarray,
    src_images: Sequence[np.ndarray],
    src_Ks: Sequence[np.ndarray],
    src_c2ws: Sequence[np.ndarray],
    near: float,
    far: float,
    n_depths: int = N_DEPTHS,
    window: int = WINDOW,
    n_best: int | None = None,
    min_std: float = MIN_STD,
    min_ncc: float = MIN_NCC,
    min_prominence: float = MIN_PROMINENCE,
) -> SweepResult:
    """Z-depth, confidence and validity of the reference view by plane sweep (module docstring).

    Args:
        ref_image, src_images: HxW(x3) images (uint8 or float in [0, 1]); sources may differ in size.
        ref_K, src_Ks: 3x3 intrinsics; ref_c2w, src_c2ws: 4x4 camera-to-world (OpenCV axes).
        near, far: z-depth range of the sweep (units of the poses), ``0 < near < far``.
        n_depths: planes, uniform in inverse depth; window: NCC window edge (odd pixels).
        n_best: sources averaged per pixel (default ``ceil(S / 2)``, at least 1).
        min_std, min_ncc, min_prominence: validity thresholds (:data:`MIN_STD`, :data:`MIN_NCC`,
            :data:`MIN_PROMINENCE`).

    No source: every pixel invalid. Deterministic (same inputs, same arrays).
    """
    ref = to_gray(ref_image)
    hh, ww = ref.shape
    window = int(window) | 1
    zeros = np.zeros((hh, ww), np.float32)
    if not len(src_images):
        return SweepResult(zeros, zeros.copy(), np.zeros((hh, ww), bool))
    if not (len(src_images) == len(src_Ks) == len(src_c2ws)):
        raise ValueError("plane sweep: src_images, src_Ks and src_c2ws differ in length")
    depths = inverse_depth_planes(float(near), float(far), n_depths)
    n_src = len(src_images)
    m = max(1, min(n_src, math.ceil(n_src / 2) if n_best is None else int(n_best)))

    # the reference's window statistics, once (centred values: less float32 cancellation)
    r = ref - np.float32(0.5)
    mu_r = _box(r, window)
    var_r = np.maximum(_box(r * r, window) - mu_r * mu_r, 0.0)
    srcs = [to_gray(s) - np.float32(0.5) for s in src_images]
    u = np.arange(ww, dtype=np.float64)[None, :]
    v = np.arange(hh, dtype=np.float64)[:, None]

    planes = np.append(depths, depths[-1] * AT_INFINITY)  # the sweep, then the sentinel at infinity
    scores = np.empty((len(planes), hh, ww), np.float32)
    for di, d in enumerate(planes):
        top = [np.full((hh, ww), -np.inf, np.float32) for _ in range(m)]  # the best m NCCs so far
        for s, k_s, c_s in zip(srcs, src_Ks, src_c2ws, strict=True):
            h = fronto_parallel_homography(ref_K, ref_c2w, k_s, c_s, float(d))
            warped = cv2.warpPerspective(
                s, h, (ww, hh), flags=INTERP | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE
            )
            mu_w = _box(warped, window)
            var_w = np.maximum(_box(warped * warped, window) - mu_w * mu_w, 0.0)
            cov = _box(r * warped, window) - mu_r * mu_w
            c = cov / np.sqrt(var_r * var_w + np.float32(NCC_EPS))
            c = np.clip(c, -1.0, 1.0)
            inside = _inside(h, u, v, s.shape[1], s.shape[0])
            _insert_top(top, np.where(inside, c, np.float32(NCC_OUTSIDE)))
        scores[di] = sum(top[1:], top[0]) / np.float32(m)  # mean of the best m sources

    s_inf, scores = scores[-1], scores[:-1]
    best = np.argmax(scores, axis=0)  # first maximum: deterministic
    rows, cols = np.mgrid[0:hh, 0:ww]
    s0 = scores[best, rows, cols]
    interior = (best > 0) & (best < len(depths) - 1)
    bm = np.clip(best - 1, 0, len(depths) - 1)
    bp = np.clip(best + 1, 0, len(depths) - 1)
    sm, sp = scores[bm, rows, cols], scores[bp, rows, cols]
    curv = sm - 2.0 * s0 + sp
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(interior & (curv < -1e-9), 0.5 * (sm - sp) / np.where(curv < -1e-9, curv, -1.0), 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    inv = 1.0 / depths
    pos = best + delta
    inv_at = np.interp(pos.ravel(), np.arange(len(depths)), inv).reshape(hh, ww)
    depth = 1.0 / inv_at

    textured = np.sqrt(var_r) >= min_std
    prominent = s0 - np.median(scores, axis=0) >= min_prominence
    finite = s0 > s_inf  # matches better in range than at infinity
    valid = textured & interior & prominent & finite & (s0 >= min_ncc) & np.isfinite(depth)
    depth = np.where(valid, depth, 0.0).astype(np.float32)
    conf = np.where(valid, np.clip(s0, 0.0, 1.0), 0.0).astype(np.float32)
    return SweepResult(depth, conf, valid)
