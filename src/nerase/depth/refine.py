"""Relative pose refinement for multi-view depth: bundle adjustment of the capture's poses, held near them.

Multi-view stereo needs the views' relative poses to about a pixel: a phone's tracked poses are off
by a few tenths of a degree and millimetres (two pixels and more at 256 x 192), and the plane
sweep's windows then match along the wrong epipolar lines (on the phone-like simulated capture, the
estimated depth's median error goes from 0.5 % to 3 % and its completeness from 76 % to 14 %).
:func:`refine_poses` corrects them for the depth step only (the depth maps are z-depths along each
photo's own, refined, camera axis; every other step keeps the capture's poses):

1. SIFT tracks between neighbour views (:func:`nerase.depth.sparse.match_tracks`) with a loose
   epipolar test (``max_epipolar_px``: the poses are what is wrong);
2. each track of two views or more triangulated with the given poses, kept when it is in front of
   its views, its rays at least ``MIN_ANGLE_DEG`` apart and it reprojects within ``max_epipolar_px``;
3. ``scipy.optimize.least_squares`` over a correction per view (rotation vector and translation in
   the camera frame, ``X' = exp(w) X + t``) and the points: Huber-robust reprojection residuals
   (1 px scale) plus a prior on each correction (``prior_rot_deg``, ``prior_trans`` in pose units),
   which also fixes the gauge (the refined poses stay in the capture's frame and scale).

:func:`refine_poses` returns the refined camera-to-world matrices and a report (reprojection error
before and after, the corrections). Refining poses that are already right changes them by about
the features' noise: :func:`needs_refinement` tells (median reprojection error above
:data:`REFINE_ABOVE_PX` with the given poses).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

from nerase.depth.neighbours import Camera
from nerase.depth.sparse import match_tracks, triangulate_track

#: Loosest epipolar distance (pixels) of a match used to refine the poses.
MAX_EPIPOLAR_PX = 6.0
#: Smallest widest ray angle (degrees) of a refinement track.
MIN_ANGLE_DEG = 1.0
#: Priors on the per-view corrections: a standard deviation of this many degrees of rotation and
#: this much translation (normalized units of the scene: 0.01 is about 1 cm in the demo).
PRIOR_ROT_DEG, PRIOR_TRANS = 1.0, 0.01
#: Refine when the median reprojection error of the tracks with the given poses is above this (pixels).
REFINE_ABOVE_PX = 0.75
#: Function evaluations of the adjustment at most (about 6 s for 30 views and 750 points on 2 cores).
MAX_NFEV = 200
#: At most this many tracks enter the adjustment (the longest ones).
MAX_TRACKS = 4000


def _initial_points(cams, pts, tracks, max_err: float):
    keep, xs, errs = [], [], []
    for t in tracks:
        tri = triangulate_track(cams, pts, t)
        if tri is None:
            continue
        x, e, z, angle = tri
        if np.all(z > 0) and angle >= MIN_ANGLE_DEG and e.max() <= max_err:
            keep.append(t)
            xs.append(x)
            errs.append(e)
    return keep, xs, errs


def tracks_for_refinement(images: Sequence[np.ndarray], cams: Sequence[Camera], neighbours: Sequence[Sequence[int]],
                          max_epipolar_px: float = MAX_EPIPOLAR_PX):
    """The tracks, their points and their reprojection errors with the given poses (steps 1-2)."""
    pts, tracks, _ = match_tracks(images, cams, neighbours, max_epipolar_px=max_epipolar_px)
    tracks = sorted(tracks, key=len, reverse=True)[:MAX_TRACKS]
    keep, xs, errs = _initial_points(cams, pts, tracks, 2.0 * max_epipolar_px)
    return pts, keep, xs, errs


def needs_refinement(errs: list[np.ndarray]) -> tuple[bool, float]:
    """Whether the tracks' median reprojection error with the given poses is above REFINE_ABOVE_PX."""
    med = float(np.median(np.concatenate(errs))) if errs else 0.0
    return med > REFINE_ABOVE_PX, med


def refine_poses(cams: Sequence[Camera], pts, tracks, xs, prior_rot_deg: float = PRIOR_ROT_DEG,
                 prior_trans: float = PRIOR_TRANS) -> tuple[list[np.ndarray], dict]:
    """Step 3: refined camera-to-world matrices of ``cams`` and a report."""
    nc, npnt = len(cams), len(tracks)
    if npnt == 0:
        return [np.asarray(c.c2w, dtype=np.float64).copy() for c in cams], {"points": 0, "refined": False}
    obs_cam = np.array([v for t in tracks for v, _ in t])
    obs_pt = np.array([n for n, t in enumerate(tracks) for _ in t])
    obs_uv = np.array([pts[v][k] for t in tracks for v, k in t])
    w2c = np.array([np.linalg.inv(c.c2w) for c in cams])
    ks = np.array([np.asarray(c.K, dtype=np.float64) for c in cams])
    rot_sigma = np.radians(prior_rot_deg)

    def unpack(x):
        return x[: 6 * nc].reshape(nc, 6), x[6 * nc:].reshape(npnt, 3)

    def residuals(x):
        corr, p3 = unpack(x)
        rots = Rotation.from_rotvec(corr[:, :3]).as_matrix()
        xc = np.einsum("nij,nj->ni", w2c[obs_cam, :3, :3], p3[obs_pt]) + w2c[obs_cam, :3, 3]
        xc = np.einsum("nij,nj->ni", rots[obs_cam], xc) + corr[obs_cam, 3:]
        z = np.maximum(xc[:, 2], 1e-9)
        k = ks[obs_cam]
        u = k[:, 0, 0] * xc[:, 0] / z + k[:, 0, 1] * xc[:, 1] / z + k[:, 0, 2]
        v = k[:, 1, 1] * xc[:, 1] / z + k[:, 1, 2]
        rep = np.stack([u - obs_uv[:, 0], v - obs_uv[:, 1]], axis=1).ravel()
        prior = np.concatenate([(corr[:, :3] / rot_sigma).ravel(), (corr[:, 3:] / prior_trans).ravel()])
        return np.concatenate([rep, prior])

    nobs = len(obs_cam)
    sparsity = lil_matrix((2 * nobs + 6 * nc, 6 * nc + 3 * npnt), dtype=np.int8)
    rows = np.arange(nobs)
    for d in range(6):
        sparsity[2 * rows, 6 * obs_cam + d] = 1
        sparsity[2 * rows + 1, 6 * obs_cam + d] = 1
    for d in range(3):
        sparsity[2 * rows, 6 * nc + 3 * obs_pt + d] = 1
        sparsity[2 * rows + 1, 6 * nc + 3 * obs_pt + d] = 1
    sparsity[2 * nobs + np.arange(6 * nc), np.arange(6 * nc)] = 1
    x0 = np.concatenate([np.zeros(6 * nc), np.asarray(xs, dtype=np.float64).ravel()])
    before = np.hypot(*residuals(x0)[: 2 * nobs].reshape(-1, 2).T)
    sol = least_squares(residuals, x0, jac_sparsity=sparsity, loss="huber", f_scale=1.0,
                        method="trf", max_nfev=MAX_NFEV)
    after = np.hypot(*residuals(sol.x)[: 2 * nobs].reshape(-1, 2).T)
    corr, _ = unpack(sol.x)
    rots = Rotation.from_rotvec(corr[:, :3]).as_matrix()
    out = []
    for i in range(nc):
        m = np.eye(4)
        m[:3, :3] = rots[i] @ w2c[i, :3, :3]
        m[:3, 3] = rots[i] @ w2c[i, :3, 3] + corr[i, 3:]
        out.append(np.linalg.inv(m))
    report = {
        "refined": True, "points": npnt, "observations": nobs,
        "reprojection_px_before": {"median": float(np.median(before)), "p90": float(np.percentile(before, 90))},
        "reprojection_px_after": {"median": float(np.median(after)), "p90": float(np.percentile(after, 90))},
        "rotation_deg": [float(np.degrees(np.linalg.norm(c[:3]))) for c in corr],
        "translation": [float(np.linalg.norm(c[3:])) for c in corr],
    }
    return out, report
