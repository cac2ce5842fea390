"""Sparse depth from the 3D points of an SfM model the capture ships, at the pixels that saw them.

The DS-NeRF way: each observation of a model point (a photo's keypoint of it) gives that photo a
z-depth at one pixel. The points and observations are given in the scene's NORMALIZED world
(the caller aligns the model's world, :mod:`nerase.steps.depth`). Per observation the point is
projected with the frame's own camera; it counts when it lies in front of the camera, inside the
image and, where the observation carries its keypoint, within :data:`MAX_OFFSET_PX` of it (a
keypoint of a point that does not project back onto it belongs to another world or another
photo). Its pixel is the keypoint's (rounded) where known, else the projection's. Points seen by
fewer than :data:`MIN_TRACK` photos or with a mean reprojection error above
:data:`MAX_ERROR_PX` give nothing. The confidence is ``(1 - error / MAX_ERROR_PX)`` times
``min(1, (track - 1) / (GOOD_TRACK - 1))``; where two points fall in one pixel the more confident
one is kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from nerase.camera import in_image, project_points
from nerase.depth.neighbours import Camera

#: Fewest photos that must see a point, and the track length that gives full confidence.
MIN_TRACK, GOOD_TRACK = 2, 4
#: Largest mean reprojection error (pixels, as the model reports it) of a point used.
MAX_ERROR_PX = 2.0
#: Largest distance (pixels, the scene's resolution) between a point's projection and its keypoint.
MAX_OFFSET_PX = 3.0


def model_point_depths(
    cams: Sequence[Camera],
    xyz: np.ndarray,
    error: np.ndarray,
    obs_point: np.ndarray,
    obs_frame: np.ndarray,
    obs_uv: np.ndarray,
) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """Sparse z-depth and confidence maps of every camera of ``cams`` (module docstring) and a report.

    ``xyz`` [P, 3] normalized world, ``error`` [P]; per observation ``obs_point`` (into ``xyz``),
    ``obs_frame`` (into ``cams``; -1: a photo not among them) and ``obs_uv`` [O, 2] (the keypoint in
    that camera's pixels, NaN when unknown). The report counts the observations ``used``, those
    ``behind_or_outside`` (in front and inside is what a true observation must be), ``off_keypoint``
    and those of points left out for their ``track_or_error``.
    """
    xyz = np.asarray(xyz, np.float64)
    obs_point, obs_frame = np.asarray(obs_point, np.int64), np.asarray(obs_frame, np.int64)
    obs_uv = np.asarray(obs_uv, np.float64).reshape(-1, 2)
    track = np.bincount(obs_point[obs_frame >= 0], minlength=len(xyz))
    good_point = (track >= MIN_TRACK) & (np.asarray(error, np.float64) <= MAX_ERROR_PX)
    conf_point = np.clip(1.0 - np.asarray(error, np.float64) / MAX_ERROR_PX, 1e-3, 1.0) * np.minimum(
        1.0, (track - 1) / (GOOD_TRACK - 1))
    depths = [np.zeros((c.height, c.width), np.float32) for c in cams]
    confs = [np.zeros((c.height, c.width), np.float32) for c in cams]
    counts = {"observations": int(np.sum(obs_frame >= 0)), "used": 0, "behind_or_outside": 0, "off_keypoint": 0,
              "track_or_error": 0}
    for f, cam in enumerate(cams):
        sel = np.flatnonzero(obs_frame == f)
        if not sel.size:
            continue
        p = obs_point[sel]
        uv, z = project_points(xyz[p], cam.K, cam.c2w)
        seen = (z > 0) & in_image(uv, cam.width, cam.height)
        counts["behind_or_outside"] += int(np.sum(~seen))
        kp = obs_uv[sel]
        has_kp = np.isfinite(kp).all(axis=1)
        off = has_kp & (np.hypot(*(uv - kp).T) > MAX_OFFSET_PX)
        counts["off_keypoint"] += int(np.sum(seen & off))
        ok = seen & ~off
        counts["track_or_error"] += int(np.sum(ok & ~good_point[p]))
        ok &= good_point[p]
        px = np.where(has_kp[:, None], kp, uv)[ok]
        iu = np.clip(np.round(px[:, 0]).astype(np.int64), 0, cam.width - 1)
        iv = np.clip(np.round(px[:, 1]).astype(np.int64), 0, cam.height - 1)
        c, zz = conf_point[p[ok]], z[ok]
        for k in np.argsort(c, kind="stable"):  # the more confident point last: it stays where two share a pixel
            depths[f][iv[k], iu[k]] = zz[k]
            confs[f][iv[k], iu[k]] = c[k]
        counts["used"] += int(ok.sum())
    return depths, confs, counts
