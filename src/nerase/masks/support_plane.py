"""The support plane in ONE depth image: the surface the prompted object stands on, cut off its region.

The mask step works in one frame at a time, so its plane is fitted to the back-projected depth of
that frame alone (:func:`fit_support_plane`): RANSAC with an inlier distance relative to the
clicked depth, among the planes that have the camera and the clicked points on the same side, then
two least-squares refits on the inliers; the plane carries its removal distance ``tau`` (from the
fit residual). :func:`plane_around_mask` fits it around a mask (the propagation's start) and
:func:`refine_plane` refits it per frame near where it was.

This is not :func:`nerase.geometry.plane.fit_plane`: that one fits the support points sampled
beside the object in EVERY frame (multi-view, after the masks exist) with a least-median start and
IRLS, no inlier threshold and no camera-side rule, and returns a
:class:`~nerase.geometry.plane.PlaneFit` with fit-quality fields. The two give different planes on
the same points and are kept apart on purpose; :class:`SupportPlane` is not a ``PlaneFit`` either
(its signed distance is ``points @ normal + offset`` on arrays of any leading shape, and it holds
the removal distance and an inlier count instead of the fit's quality).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nerase.masks.depth import backproject, fill_depth
from nerase.morphology import dilate, erode

#: RANSAC inlier distance of the support plane, as a fraction of the clicked point's depth.
PLANE_REL = 0.01
#: The plane removal distance is at least this fraction of the depth (and 4 robust sigmas).
PLANE_MIN_REL = 0.0015
#: RANSAC hypotheses and the most points they are scored on.
RANSAC_ITERS = 300
RANSAC_POINTS = 4000


@dataclass
class SupportPlane:
    """A plane ``normal . x + offset = 0`` with the camera on its positive side, its removal distance
    ``tau`` and its inlier count (not a :class:`~nerase.geometry.plane.PlaneFit`: module docstring)."""

    normal: np.ndarray
    offset: float
    tau: float
    inliers: int

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return points @ self.normal + self.offset


def _orient(normal: np.ndarray, offset: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    side = normal @ camera + offset
    flip = np.where(side < 0, -1.0, 1.0)
    return normal * flip[..., None], offset * flip


def _lsq_plane(points: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, float]:
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    n, d = _orient(n[None], np.array([-n @ c]), camera)
    return n[0], float(d[0])


def plane_tau(residuals: np.ndarray, depth_scale: float) -> float:
    """Removal distance from the inliers' residuals: 4 robust sigmas, at least :data:`PLANE_MIN_REL` of the depth."""
    sigma = 1.4826 * float(np.median(np.abs(residuals))) if residuals.size else 0.0
    return max(4.0 * sigma, PLANE_MIN_REL * depth_scale)


def _clicks_above(side: np.ndarray, above: float, behind: float, min_above: float) -> np.ndarray:
    """Per hypothesis (columns of ``side``, signed distances [M, H]): enough clicks above, few behind."""
    frac_above = (side > above).mean(axis=0)
    frac_behind = (side < -behind).mean(axis=0)
    return (frac_above >= min_above - 1e-9) & (frac_behind <= 0.05)


def fit_support_plane(
    points: np.ndarray,
    clicks: np.ndarray,
    camera: np.ndarray,
    depth_scale: float,
    min_above: float = 1.0,
    seed: int = 0,
) -> SupportPlane | None:
    """RANSAC plane under the clicked points, in one frame's depth.

    Only planes with the camera and the clicks on the same side, the clicks clearly off the plane,
    compete. For a convex object every one of its own faces has the camera on the other side from
    the rest of the object, so the best-supported of them is the surface the object stands on (or
    leans against). The winner's inliers are refitted by least squares twice.

    Args:
        points: [N, 3] world points of the region grown from the click (object and support).
        clicks: [M, 3] world points on the object: at least the fraction ``min_above`` of them
            must lie clearly (half the RANSAC distance) on the camera's side, and at most 5% of
            them behind the plane.
        camera: the camera centre.
        depth_scale: a typical depth (the clicks'), which sets the RANSAC inlier distance.
        min_above: see ``clicks`` (1.0 for clicks; less for a mask's points, whose foot touches
            the plane).

    Returns:
        the plane, or None when no plane with enough support (1/10 of the points, >= 30) exists.
    """
    pts = points[np.isfinite(points).all(axis=1)]
    if len(pts) < 30:
        return None
    rng = np.random.default_rng(seed)
    if len(pts) > RANSAC_POINTS:
        pts = pts[rng.choice(len(pts), RANSAC_POINTS, replace=False)]
    thr = PLANE_REL * depth_scale
    tri = pts[rng.integers(0, len(pts), (RANSAC_ITERS, 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-12
    n, tri = n[good] / norm[good, None], tri[good]
    d = -np.einsum("ij,ij->i", n, tri[:, 0])
    n, d = _orient(n, d, camera)
    allowed = _clicks_above(clicks @ n.T + d, 0.5 * thr, thr, min_above)
    if not allowed.any():
        return None
    n, d = n[allowed], d[allowed]
    score = (np.abs(pts @ n.T + d) < thr).sum(axis=0)
    best = int(np.argmax(score))
    if score[best] < max(30, len(pts) // 10):
        return None
    inl = pts[np.abs(pts @ n[best] + d[best]) < thr]
    normal, offset = _lsq_plane(inl, camera)
    res = inl @ normal + offset
    inl = inl[np.abs(res) < thr]
    normal, offset = _lsq_plane(inl, camera)
    res = inl @ normal + offset
    tau = plane_tau(res, depth_scale)
    if not _clicks_above((clicks @ normal + offset)[:, None], min(tau, 0.5 * thr), thr, min_above)[0]:
        return None
    return SupportPlane(normal=normal, offset=offset, tau=tau, inliers=len(inl))


def plane_around_mask(mask: np.ndarray, depth: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> SupportPlane | None:
    """The support plane under a masked object, fitted to the depth around it.

    The points are those with depth in a window around the mask (its bounding box grown by its
    size on every side), outside the mask; the mask's own interior points play the clicks of
    :func:`fit_support_plane` (the camera and the object on one side).
    """
    d = fill_depth(depth)
    pts = backproject(d, K, c2w)
    valid = d > 0
    inner = erode(mask, 2) & valid
    if not inner.any():
        inner = mask & valid
    if not inner.any():
        return None
    vs, us = np.nonzero(mask)
    h, w = mask.shape
    sv, su = vs.max() - vs.min() + 1, us.max() - us.min() + 1
    window = np.zeros_like(mask)
    window[max(0, vs.min() - sv) : vs.max() + sv + 1, max(0, us.min() - su) : us.max() + su + 1] = True
    around = window & valid & ~dilate(mask, 2)
    obj = pts[inner]
    # the object's highest points stand for the clicks: its foot lies on the plane
    rng = np.random.default_rng(0)
    sample = obj[rng.choice(len(obj), min(len(obj), 200), replace=False)]
    camera = np.asarray(c2w, np.float64)[:3, 3]
    zc = float(np.median(d[inner]))
    best = None
    for top in (0.5, 0.25):  # the half (then quarter) of the object farthest from a candidate plane
        best = fit_support_plane(pts[around], sample, camera, zc, min_above=top)
        if best is not None:
            break
    return best


def refine_plane(plane: SupportPlane, points: np.ndarray, camera: np.ndarray, depth_scale: float) -> SupportPlane:
    """Refit a plane to the points near it (within 3x the RANSAC distance); keep it when too few are."""
    sd = points @ plane.normal + plane.offset
    near = points[np.abs(sd) < 3.0 * PLANE_REL * depth_scale]
    if len(near) < 30:
        return plane
    c = near.mean(axis=0)
    _, _, vt = np.linalg.svd(near - c, full_matrices=False)
    n = vt[2]
    if n @ plane.normal < 0:
        n = -n
    off = -float(n @ c)
    if n @ camera + off < 0:
        return plane
    res = near @ n + off
    res = res[np.abs(res) < PLANE_REL * depth_scale]
    return SupportPlane(normal=n, offset=off, tau=plane_tau(res, depth_scale), inliers=len(res))
