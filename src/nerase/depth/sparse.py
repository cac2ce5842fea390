"""Sparse depth: SIFT features matched between neighbour views and triangulated with the poses held fixed.

The sparse alternative to the plane sweep (DS-NeRF's supervision: COLMAP's points, here from the
capture's own poses). For the frames of a scene and their neighbour views
(:func:`nerase.depth.neighbours.choose_neighbours`):

1. SIFT keypoints and descriptors per frame (OpenCV, up to ``max_features``);
2. per neighbour pair, nearest-neighbour matches that pass Lowe's ratio test (``ratio``) both ways
   (mutual) and the EPIPOLAR test of the known poses: the Sampson distance to the epipolar line of
   the fundamental matrix ``K_j^-T [t]x R K_i^-1`` below ``max_epipolar_px``;
3. tracks: the matches joined across pairs (union-find over (frame, keypoint)); a track that holds
   two keypoints of one frame is dropped (an ambiguous chain of matches);
4. each track of at least ``min_track`` views triangulated linearly (DLT over all its views), kept
   when it lies in front of every
   view, every view reprojects within ``max_reproj_px`` and the widest angle between its rays is at
   least ``min_angle_deg`` (a narrower one leaves its depth undetermined);
5. per frame, each observation of a kept track gives the z-depth of its point at the keypoint's
   nearest pixel, with a confidence in (0, 1]: ``(1 - err / max_reproj_px)`` times
   ``min(1, angle / GOOD_ANGLE_DEG)``.

Depths are z-depths in the units of the poses (a scene's NORMALIZED units), 0 = no depth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from nerase.camera import project_points
from nerase.depth.neighbours import Camera
from nerase.depth.plane_sweep import to_gray

#: SIFT features per frame at most.
MAX_FEATURES = 4000
#: Lowe's ratio: best match distance below this share of the second best.
RATIO = 0.8
#: Largest Sampson distance (pixels) of a match to the epipolar geometry of the known poses.
MAX_EPIPOLAR_PX = 1.5
#: Largest reprojection error (pixels) of a triangulated point in any of its views.
MAX_REPROJ_PX = 1.5
#: Smallest widest angle (degrees) between a point's rays.
MIN_ANGLE_DEG = 1.0
#: Fewest views of a kept track: two views agree with ANY match along the epipolar line (a repeated
#: texture matched one period off triangulates to a wrong depth that reprojects perfectly), a third
#: view checks it. On the 96x72 checker-floor test scene: two views, 98 pixels with a median error
#: of 2.2 % and some off by a factor of 3; three, see tests/test_depth_source.py.
MIN_TRACK = 3
#: Rays this far apart (degrees) or more give a point full confidence.
GOOD_ANGLE_DEG = 5.0


def _features(img: np.ndarray, max_features: int):
    gray = np.round(to_gray(img) * 255.0).astype(np.uint8)
    kp, desc = cv2.SIFT_create(nfeatures=max_features).detectAndCompute(gray, None)
    pts = np.array([k.pt for k in kp], dtype=np.float64).reshape(-1, 2)  # OpenCV: pixel centres at integers
    return pts, (desc if desc is not None else np.zeros((0, 128), np.float32))


def _skew(t: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])


def fundamental(cam_i: Camera, cam_j: Camera) -> np.ndarray:
    """``F`` with ``x_j^T F x_i = 0`` for homogeneous pixels ``x`` of the same point in views i, j."""
    w2c_i, w2c_j = np.linalg.inv(cam_i.c2w), np.linalg.inv(cam_j.c2w)
    rel = w2c_j @ cam_i.c2w  # camera i -> camera j
    r, t = rel[:3, :3], rel[:3, 3]
    del w2c_i
    e = _skew(t) @ r
    return np.linalg.inv(np.asarray(cam_j.K)).T @ e @ np.linalg.inv(np.asarray(cam_i.K))


def sampson_distance(f: np.ndarray, xi: np.ndarray, xj: np.ndarray) -> np.ndarray:
    """Sampson distance (pixels) of pixel pairs (N, 2) to the epipolar geometry ``f``."""
    hi = np.concatenate([xi, np.ones((len(xi), 1))], axis=1)
    hj = np.concatenate([xj, np.ones((len(xj), 1))], axis=1)
    fx, ftx = hi @ f.T, hj @ f
    num = np.sum(hj * fx, axis=1) ** 2
    den = fx[:, 0] ** 2 + fx[:, 1] ** 2 + ftx[:, 0] ** 2 + ftx[:, 1] ** 2
    return np.sqrt(num / np.maximum(den, 1e-300))


def _mutual_matches(da: np.ndarray, db: np.ndarray, ratio: float) -> np.ndarray:
    """(M, 2) index pairs of mutual nearest neighbours that pass the ratio test both ways."""
    if len(da) < 2 or len(db) < 2:
        return np.zeros((0, 2), int)
    bf = cv2.BFMatcher(cv2.NORM_L2)

    def one_way(x, y):
        best = {}
        for m in bf.knnMatch(x, y, k=2):
            if len(m) == 2 and m[0].distance < ratio * m[1].distance:
                best[m[0].queryIdx] = m[0].trainIdx
        return best

    ab, ba = one_way(da, db), one_way(db, da)
    return np.array([(a, b) for a, b in ab.items() if ba.get(b) == a], dtype=int).reshape(-1, 2)


def _triangulate(cams: list[Camera], uv: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation of one point from its pixels ``uv`` (V, 2) in ``cams``."""
    rows = []
    for cam, (u, v) in zip(cams, uv, strict=True):
        p = np.asarray(cam.K) @ np.linalg.inv(cam.c2w)[:3]
        rows += [u * p[2] - p[0], v * p[2] - p[1]]
    a = np.asarray(rows)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    x = np.linalg.svd(a)[2][-1]
    return x[:3] / x[3] if abs(x[3]) > 1e-12 else np.full(3, np.nan)


def _widest_angle(point: np.ndarray, cams: list[Camera]) -> float:
    rays = np.array([point - c.c2w[:3, 3] for c in cams])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    cos = np.clip(rays @ rays.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def match_tracks(images: Sequence[np.ndarray], cams: Sequence[Camera], neighbours: Sequence[Sequence[int]],
                 max_features: int = MAX_FEATURES, ratio: float = RATIO,
                 max_epipolar_px: float = MAX_EPIPOLAR_PX) -> tuple[list[np.ndarray], list[list[tuple[int, int]]], int]:
    """Steps 1-3 of the module docstring: the keypoints (pixels, N x 2) of every view, the tracks
    (each a list of ``(view, keypoint)``, one keypoint per view at most) and the number of matches
    that passed the epipolar test."""
    n = len(images)
    feats = [_features(img, max_features) for img in images]
    parent: dict[tuple[int, int], tuple[int, int]] = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    pairs = sorted({(min(i, j), max(i, j)) for i in range(n) for j in neighbours[i] if j != i})
    n_matches = 0
    for i, j in pairs:
        m = _mutual_matches(feats[i][1], feats[j][1], ratio)
        if not len(m):
            continue
        xi, xj = feats[i][0][m[:, 0]], feats[j][0][m[:, 1]]
        ok = sampson_distance(fundamental(cams[i], cams[j]), xi, xj) < max_epipolar_px
        for a, b in m[ok]:
            ra, rb = find((i, int(a))), find((j, int(b)))
            if ra != rb:
                parent[ra] = rb
        n_matches += int(ok.sum())
    groups: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for node in list(parent):
        groups.setdefault(find(node), []).append(node)
    tracks = [sorted(obs) for obs in groups.values() if len({v for v, _ in obs}) == len(obs)]
    return [f[0] for f in feats], tracks, n_matches


def triangulate_track(cams: Sequence[Camera], pts: Sequence[np.ndarray], track: list[tuple[int, int]]):
    """Step 4 for one track: ``(point, reprojection errors per view, z-depths per view, widest angle)``,
    or None when the point is not finite."""
    tc = [cams[v] for v, _ in track]
    uv = np.array([pts[v][k] for v, k in track])
    x = _triangulate(tc, uv)
    if not np.all(np.isfinite(x)):
        return None
    errs, zs = [], []
    for cam, p in zip(tc, uv, strict=True):
        q, z = project_points(x[None], cam.K, cam.c2w)
        errs.append(float(np.linalg.norm(q[0] - p)) if z[0] > 0 else math.inf)
        zs.append(float(z[0]))
    return x, np.asarray(errs), np.asarray(zs), _widest_angle(x, tc)


def sparse_depths(
    images: Sequence[np.ndarray],
    cams: Sequence[Camera],
    neighbours: Sequence[Sequence[int]],
    max_features: int = MAX_FEATURES,
    ratio: float = RATIO,
    max_epipolar_px: float = MAX_EPIPOLAR_PX,
    max_reproj_px: float = MAX_REPROJ_PX,
    min_angle_deg: float = MIN_ANGLE_DEG,
    min_track: int = MIN_TRACK,
) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """Sparse z-depth and confidence maps of every view (module docstring) and a report
    (``features``, ``matches`` after the epipolar test, ``tracks``, ``points`` kept).

    ``neighbours[i]`` are the views view ``i`` is matched with (local indices into ``images``).
    """
    pts, tracks, n_matches = match_tracks(images, cams, neighbours, max_features, ratio, max_epipolar_px)
    depths = [np.zeros((c.height, c.width), np.float32) for c in cams]
    confs = [np.zeros((c.height, c.width), np.float32) for c in cams]
    kept = 0
    for track in tracks:
        if len(track) < min_track:
            continue
        tri = triangulate_track(cams, pts, track)
        if tri is None:
            continue
        _, errs, zs, angle = tri
        if errs.max() > max_reproj_px or angle < min_angle_deg:
            continue
        kept += 1
        for (v, k), err, z in zip(track, errs, zs, strict=True):
            u, vv = pts[v][k]
            iu, iv = int(round(u)), int(round(vv))
            if 0 <= iv < depths[v].shape[0] and 0 <= iu < depths[v].shape[1]:
                c = max(1e-3, (1.0 - err / max_reproj_px) * min(1.0, angle / GOOD_ANGLE_DEG))
                if c > confs[v][iv, iu]:
                    depths[v][iv, iu], confs[v][iv, iu] = z, c
    report = {"features": [len(p) for p in pts], "matches": n_matches, "tracks": len(tracks), "points": kept}
    return depths, confs, report
