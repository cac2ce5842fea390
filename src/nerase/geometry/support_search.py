"""The support plane found in 3D around the object: the plane the object touches.

The side-region sampling of :mod:`nerase.geometry.support_points` takes, per frame, the nearest
image region beside the mask's box. On a forward-facing capture of a box on the end of a bench that
region holds the bench top, the bench's front face and the ground below it, and no single plane
fits. Here instead:

1. **the object's surface**: the depth of its masks (eroded, so that the mask's margin does not
   count) lifted to 3D in every frame (:func:`object_points`), and its size (``radius``: the 90th
   percentile distance of those points from their median);
2. **the ring**: the depth in an image band around each mask lifted to 3D and kept only within one
   object radius of the object's surface in 3D (:func:`ring_points`): the surfaces next to the
   object, whatever the view; the background far behind it drops out;
3. **candidate planes**: sequential RANSAC fits on the ring with an inlier distance of
   ``INLIER_RADII`` object radii, each removing its inliers (:func:`candidate_planes`), each
   normal turned toward the cameras;
4. **the support**: among the candidates, the planes the object touches (:func:`contact`): its
   lowest visible points lie on or a little above it and hardly any lie behind it (a box on a
   bench top, a plaque on a wall: it stands on or hangs from the plane; the bench's front face has
   the object behind it, the ground below a bench is far below it). Of those, the nearest to the
   object's lowest points.

:func:`contact` measures how a plane meets the object; the geometry step also uses it to check
the side-region fit before it keeps it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from nerase.camera import lift_depth
from nerase.geometry.plane import PlaneFit, fit_plane
from nerase.geometry.sources import DepthSource, MaskSource, depth_getter, mask_getter
from nerase.io import InputError
from nerase.scene import Scene

log = logging.getLogger("nerase.geometry")

#: Points per frame, at most, of the object's surface and of the ring.
PER_FRAME = 400
#: Frames read, at most (evenly spread over the training frames).
MAX_FRAMES = 24
#: The mask is eroded by this many pixels before its depth is taken as the object's.
ERODE_PX = 2
#: The ring's image band: from RING_GAP_PX pixels off the mask to RING_WIDTH times the mask's
#: square-root area.
RING_GAP_PX, RING_WIDTH = 2, 0.6
#: Ring points farther than this many object radii from the object's surface are not next to it.
RING_RADII = 1.0
#: RANSAC inlier distance of a candidate plane, in object radii.
INLIER_RADII = 0.04
#: Candidate planes at most, and the fewest ring points (share of the ring) one must hold.
MAX_PLANES, MIN_PLANE_SHARE = 5, 0.1
#: A plane touches the object when at most BEHIND_SHARE of the object's surface points lie behind
#: it by more than BEHIND_RADII object radii, and the object's CONTACT_QUANTILE lowest point is no
#: farther than GAP_RADII object radii above it (a ball's lowest visible points are well above its
#: contact point; a bench's ground is several radii below the box on it).
CONTACT_QUANTILE, BEHIND_RADII, BEHIND_SHARE, GAP_RADII = 0.02, 0.15, 0.2, 0.6


@dataclass(frozen=True)
class Contact:
    """How a plane meets the object: the signed distance of its ``quantile``-lowest point
    (``lowest``, in object radii), the share of its points behind the plane (``behind``), and
    whether that is touching (``touches``)."""

    lowest: float
    behind: float
    touches: bool

    def as_dict(self) -> dict:
        return {"lowest_radii": float(self.lowest), "behind_share": float(self.behind), "touches": bool(self.touches)}


@dataclass(frozen=True)
class Candidate:
    """A candidate plane: the fit, its ring points, how it meets the object."""

    plane: PlaneFit
    points: int
    contact: Contact

    def as_dict(self, up: np.ndarray | None = None) -> dict:
        d = {"normal": np.asarray(self.plane.normal).tolist(), "offset": float(self.plane.offset),
             "ring_points": int(self.points), **self.contact.as_dict()}
        if up is not None:
            d["angle_to_first_deg"] = float(np.degrees(np.arccos(np.clip(abs(self.plane.normal @ up), 0.0, 1.0))))
        return d


@dataclass(frozen=True)
class SupportSearch:
    """The search's result: the chosen plane (None when no candidate touches), every candidate,
    the object's surface points and radius, and the ring points (normalized coordinates) with
    their frame index."""

    plane: PlaneFit | None
    candidates: list[Candidate]
    object_points: np.ndarray
    radius: float
    ring: np.ndarray
    ring_frame: np.ndarray

    def as_dict(self) -> dict:
        up = self.candidates[0].plane.normal if self.candidates else None
        return {"object_radius": float(self.radius), "object_points": int(len(self.object_points)),
                "ring_points": int(len(self.ring)), "candidates": [c.as_dict(up) for c in self.candidates]}


def _frames(scene: Scene, get_mask, frames) -> list[int]:
    idx = [i for i in (range(len(scene)) if frames is None else frames)
           if (m := get_mask(i)) is not None and m.any()]
    if len(idx) > MAX_FRAMES:
        idx = [idx[k] for k in np.linspace(0, len(idx) - 1, MAX_FRAMES).round().astype(int)]
    return idx


def _lift(scene: Scene, i: int, d: np.ndarray, sel: np.ndarray, rng: np.random.Generator,
          at_most: int | None = PER_FRAME) -> np.ndarray:
    vv, uu = np.nonzero(sel & (d > 0) & np.isfinite(d))
    if at_most is not None and vv.size > at_most:
        pick = rng.choice(vv.size, at_most, replace=False)
        vv, uu = vv[pick], uu[pick]
    fr = scene.frames[i]
    return lift_depth(d[vv, uu], fr.K, fr.c2w, uu, vv)


#: The object's surface points are scattered, not a surface, when their radius exceeds this many
#: times the object's width as its masks and depth give it (mask side x depth / focal length).
MAX_SCATTER = 2.0


def object_points(scene: Scene, masks: MaskSource, depth: DepthSource, frames=None, seed: int = 0) -> np.ndarray:
    """The object's surface in 3D: each frame's mask, eroded by ``ERODE_PX``, lifted by its depth
    (at most ``PER_FRAME`` points of at most ``MAX_FRAMES`` frames); (N, 3) normalized.

    Raises:
        InputError: too little depth inside the masks, or points that scatter far beyond the
            object's width (``MAX_SCATTER``): depth that does not place the object."""
    get_mask, get_depth = mask_getter(scene, masks), depth_getter(scene, depth)
    rng = np.random.default_rng((seed, 1))
    kernel = np.ones((2 * ERODE_PX + 1, 2 * ERODE_PX + 1), np.uint8)
    out, widths = [], []
    for i in _frames(scene, get_mask, frames):
        d = get_depth(i)
        if d is None:
            continue
        d = np.asarray(d, np.float64)
        m = cv2.erode(get_mask(i).astype(np.uint8), kernel) > 0
        out.append(_lift(scene, i, d, m, rng))
        z = d[m & (d > 0) & np.isfinite(d)]
        if z.size:
            widths.append(np.sqrt(m.sum()) * np.median(z) / scene.frames[i].K[0, 0])
    pts = np.concatenate(out) if out else np.zeros((0, 3))
    if len(pts) < 10:
        raise InputError(f"{scene.root}: too little depth inside the object's masks to place it in 3D ({len(pts)} points)")
    radius, width = object_radius(pts), float(np.median(widths))
    if radius > MAX_SCATTER * width:
        raise InputError(f"{scene.root}: the depth inside the object's masks does not place it in 3D: its points "
                         f"scatter over {radius / width:.1f} times the object's width")
    return pts


def object_radius(points: np.ndarray) -> float:
    """The object's size: the 90th percentile distance of its surface points from their median."""
    return float(np.percentile(np.linalg.norm(points - np.median(points, axis=0), axis=1), 90))


def ring_points(scene: Scene, masks: MaskSource, depth: DepthSource, obj: np.ndarray, radius: float,
                frames=None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The surfaces next to the object: each frame's depth in a band around its mask (from
    ``RING_GAP_PX`` pixels off it to ``RING_WIDTH`` times its square-root area) lifted to 3D and
    kept within ``RING_RADII`` object radii of the object's surface points ``obj``: (N, 3)
    normalized points and the frame index of each."""
    get_mask, get_depth = mask_getter(scene, masks), depth_getter(scene, depth)
    rng = np.random.default_rng((seed, 2))
    tree = cKDTree(obj)
    out, idx = [], []
    for i in _frames(scene, get_mask, frames):
        d = get_depth(i)
        if d is None:
            continue
        m = get_mask(i).astype(np.uint8)
        width = max(RING_GAP_PX + 4, int(round(RING_WIDTH * np.sqrt(m.sum()))))
        outer = cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * width + 1, 2 * width + 1))) > 0
        inner = cv2.dilate(m, np.ones((2 * RING_GAP_PX + 1, 2 * RING_GAP_PX + 1), np.uint8)) > 0
        # every pixel of the band first, then those next to the object, then at most PER_FRAME of them:
        # most of a band may be far background (a hedge behind, the ground below a bench)
        pts = _lift(scene, i, np.asarray(d, np.float64), outer & ~inner, rng, at_most=None)
        if len(pts):
            near, _ = tree.query(pts, distance_upper_bound=RING_RADII * radius)
            pts = pts[np.isfinite(near)]
            if len(pts) > PER_FRAME:
                pts = pts[rng.choice(len(pts), PER_FRAME, replace=False)]
            out.append(pts)
            idx.append(np.full(len(pts), i))
    if not out:
        return np.zeros((0, 3)), np.zeros(0, int)
    return np.concatenate(out), np.concatenate(idx)


def _ransac(x: np.ndarray, tol: float, rng: np.random.Generator, iterations: int = 400) -> np.ndarray:
    """The inliers (within ``tol``) of the plane through three of ``x`` that has most of them."""
    best = np.zeros(len(x), bool)
    for _ in range(iterations):
        a, b, c = x[rng.choice(len(x), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        inl = np.abs((x - a) @ (n / norm)) <= tol
        if inl.sum() > best.sum():
            best = inl
    return best


def contact(plane: PlaneFit, obj: np.ndarray, radius: float) -> Contact:
    """How ``plane`` (its normal toward the object's side) meets the object's surface points."""
    sd = plane.signed_distance(obj) / radius
    behind_mask = sd < -BEHIND_RADII
    behind = float(np.mean(behind_mask))
    # the lowest of the points not behind the plane: a few outliers behind it (noisy depth at the
    # contact) are the behind share's to judge, not the contact's
    front = sd[~behind_mask]
    lowest = float(np.quantile(front, CONTACT_QUANTILE)) if front.size else float(np.quantile(sd, CONTACT_QUANTILE))
    return Contact(lowest, behind, -BEHIND_RADII <= lowest <= GAP_RADII and behind <= BEHIND_SHARE)


#: Two candidates are one surface split by the inlier distance (noisy depth is thicker than it)
#: when their normals are within MERGE_DEG and their offsets within MERGE_RADII object radii.
MERGE_DEG, MERGE_RADII = 3.0, 0.2


def candidate_planes(ring: np.ndarray, obj: np.ndarray, radius: float, toward: np.ndarray,
                     seed: int = 0) -> list[Candidate]:
    """Planes of the ring by sequential RANSAC (``MAX_PLANES`` at most, each holding at least
    ``MIN_PLANE_SHARE`` of the ring), candidates of one surface merged (``MERGE_DEG``,
    ``MERGE_RADII``), each refitted robustly to its inliers and turned toward ``toward`` (the
    cameras), with its :func:`contact` with the object."""
    rng = np.random.default_rng((seed, 3))
    tol = INLIER_RADII * radius
    left = np.asarray(ring, np.float64)
    found: list[tuple[PlaneFit, np.ndarray]] = []
    while len(found) < MAX_PLANES and len(left) >= max(10, MIN_PLANE_SHARE * len(ring)):
        inl = _ransac(left, tol, rng)
        if inl.sum() < max(10, MIN_PLANE_SHARE * len(ring)):
            break
        try:
            plane = fit_plane(left[inl], threshold=tol).oriented_toward(toward)
        except InputError:  # a thick or degenerate set: not a plane; drop it and go on
            left = left[~inl]
            continue
        pts = left[inl]
        for k, (other, other_pts) in enumerate(found):
            angle = np.degrees(np.arccos(np.clip(abs(float(other.normal @ plane.normal)), 0.0, 1.0)))
            gap = abs(float(np.median(other.signed_distance(pts))))
            if angle <= MERGE_DEG and gap <= MERGE_RADII * radius:
                both = np.concatenate([other_pts, pts])
                try:
                    found[k] = (fit_plane(both).oriented_toward(toward), both)
                except InputError:
                    pass
                break
        else:
            found.append((plane, pts))
        left = left[~inl]
    return [Candidate(plane, len(pts), contact(plane, obj, radius)) for plane, pts in found]


def search_support_plane(scene: Scene, masks: MaskSource, depth: DepthSource, toward: np.ndarray,
                         seed: int = 0, obj: np.ndarray | None = None) -> SupportSearch:
    """The support plane found in 3D around the object (see the module's docstring): the
    touching candidate nearest the object's lowest points; ``plane`` is None when no candidate
    touches the object (the caller says why, from ``candidates``). ``obj``: the object's surface
    points where the caller has them (:func:`object_points` of its own silhouettes, where ``masks``
    were grown by a margin; the ring lies outside ``masks``), else read from ``masks``."""
    obj = object_points(scene, masks, depth, seed=seed) if obj is None else obj
    radius = object_radius(obj)
    ring, ring_frame = ring_points(scene, masks, depth, obj, radius, seed=seed)
    cands = candidate_planes(ring, obj, radius, toward, seed=seed) if len(ring) >= 10 else []
    touching = [c for c in cands if c.contact.touches]
    # the nearest to the object's lowest points, a plane with part of the object behind it last
    plane = min(touching, key=lambda c: abs(c.contact.lowest) + c.contact.behind).plane if touching else None
    for c in cands:
        log.info("support candidate: normal %s, %d ring points, lowest object point %.3f radii, %.0f %% behind%s",
                 np.round(c.plane.normal, 3).tolist(), c.points, c.contact.lowest, 100 * c.contact.behind,
                 " (touches)" if c.contact.touches else "")
    return SupportSearch(plane, cands, obj, radius, ring, ring_frame)


def describe(search: SupportSearch) -> str:
    """Why no candidate was taken, for an error message."""
    if not search.candidates:
        return f"no plane among the {len(search.ring)} depth points next to the object"
    parts = [f"normal {np.round(c.plane.normal, 2).tolist()} ({c.points} points): lowest object point "
             f"{c.contact.lowest:+.2f} object radii off it, {c.contact.behind:.0%} of the object behind it"
             for c in search.candidates]
    return "no plane next to the object touches it: " + "; ".join(parts)
