"""Propagating the object's mask by depth: its 3D cloud, projected into each frame with an occlusion test.

The first mask is lifted to 3D with its depth (normalized world) into the **object cloud**
(:class:`ObjectCloud`). Frames are visited outwards from the prompt frame (forwards to the end,
then backwards to the start). In each frame the cloud is projected, and a projected point counts
as a seed only when the frame's own depth agrees with it (within :data:`OCC_REL` of the depth):
points hidden behind something else, or on the object's far side, are dropped (the occlusion
test). The seeds select the frame's depth-continuous regions off the support plane (the plane is
fitted once around the first mask and refined per frame, :mod:`nerase.masks.support_plane`);
a pedestal split off the prompt's depth region (:mod:`nerase.masks.pedestal`) is dropped from them
by its colour; these are cut to pixels whose 3D points lie within :data:`GROW_FRAC` of the object's size of the
cloud (depth consistency with the object's 3D extent), and GrabCut refines the edges
(:func:`~nerase.masks.refine.refine_region`). The refined mask's depth-confirmed pixels are added
to the cloud, so that sides of the object not seen in the first frame join it as the camera moves
around. What each frame leaves out near the object (measured depth a few pixels outside its mask,
off the plane, within the growth radius of the cloud but not on it) is remembered too, as the
**surroundings cloud**: a later frame's pixel nearer to it than to the object cloud is not the
object. Without it a neighbour once taken stays taken: where depth is continuous between the
object and something beside it (an estimate's hole filling joins them; a sensor's depth edge
keeps them apart), the first frame that shows them touching takes the neighbour's near side, the
cloud grows onto it and every later frame takes more (a can beside the phone_box sim's box, IoU
0.67 from estimated depth). Where a frame has no depth at all under part of the object (an
estimate misses what its neighbour views did not see, the fox's head from the side) no occlusion
test can be made: there the cloud's splat (closed, joined to the depth region) stands in for it,
as probable foreground for GrabCut to confirm by colour (a far wall beyond a sensor's range is
blind too, and the splat of a cloud a noisy pose shifts can reach into it).
A frame without depth gets the cloud's splat (closed, no occlusion test) refined by GrabCut.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial import cKDTree

from nerase.camera import camera_to_pixels
from nerase.io import InputError
from nerase.masks.depth import backproject, depth_components, fill_depth
from nerase.masks.grabcut import BAND_PX, keep_connected
from nerase.masks.pedestal import pedestal_pixels
from nerase.masks.refine import refine_region
from nerase.masks.support_plane import plane_around_mask, refine_plane
from nerase.morphology import close_splat, dilate, erode
from nerase.scene import Scene

log = logging.getLogger("nerase.masks")

#: A projected cloud point is visible when the frame's depth is within this fraction of its depth.
OCC_REL = 0.03
#: A frame's region may extend this far (fraction of the first cloud's size) beyond the cloud.
GROW_FRAC = 0.3
#: Cloud voxel size, as a fraction of the first cloud's size.
VOXEL_FRAC = 1.0 / 200.0
#: A depth region needs this many seeds (and this fraction of all seeds) to be selected.
MIN_SEEDS = 3
SEED_FRAC = 0.02
#: Surroundings: pixels this far (px) outside a frame's mask, with their own depth, off the support
#: plane and within :data:`GROW_FRAC` of the object cloud, are remembered as *not the object*.
AROUND_PX = 3
#: ... but only those farther than this fraction of the cloud's size from the object cloud.
AROUND_GAP_FRAC = 0.03
#: The cloud's splat stands in for the depth only in blind areas at least 2 * BLIND_PX + 1 pixels
#: wide after :func:`~nerase.masks.depth.fill_depth` has filled the holes within FILL_PX of a depth
#: (so about 11 pixels wide in the raw depth: a sensor's holes along depth edges are thinner).
BLIND_PX = 3
#: Cloud points with a z-depth (normalized) up to this count as behind the camera in :meth:`ObjectCloud.project`.
CLOUD_NEAR = 1e-9


class ObjectCloud:
    """3D points (normalized world), voxel-downsampled (``voxel``, default :data:`VOXEL_FRAC` of
    their size), with a lazily built KD-tree: the object's, or its surroundings'."""

    def __init__(self, points: np.ndarray, voxel: float | None = None):
        pts = points[np.isfinite(points).all(axis=1)]
        if len(pts) == 0:
            raise ValueError("the object cloud needs at least one point")
        lo, hi = np.percentile(pts, [1, 99], axis=0)
        self.size = max(float(np.linalg.norm(hi - lo)), 1e-9)
        self.voxel = self.size * VOXEL_FRAC if voxel is None else float(voxel)
        self.points = self._downsample(pts)
        self._tree: cKDTree | None = None

    def _downsample(self, pts: np.ndarray) -> np.ndarray:
        keys = np.floor(pts / self.voxel).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        return pts[np.sort(first)]

    def add(self, points: np.ndarray) -> None:
        pts = points[np.isfinite(points).all(axis=1)]
        if len(pts):
            self.points = self._downsample(np.concatenate([self.points, pts]))
            self._tree = None

    def distance(self, points: np.ndarray, upper: float) -> np.ndarray:
        """Distance of each point to the cloud (``inf`` beyond ``upper``)."""
        if self._tree is None:
            self._tree = cKDTree(self.points)
        d, _ = self._tree.query(points, k=1, distance_upper_bound=upper)
        return d

    def project(self, K: np.ndarray, c2w: np.ndarray, width: int, height: int):
        """Pixels (int u, v) and z-depths of the cloud points in front of the camera and inside the image.

        Not :func:`nerase.camera.project_points`: the camera coordinates come from the inverted
        ``c2w`` (other float operations than ``camera.world_to_camera``'s ``R^T (x - C)``, so other
        pixels at rounding ties), points count as in front beyond :data:`CLOUD_NEAR` (not
        ``camera.NEAR``) and pixels are rounded to the nearest integer (``np.round``).
        """
        w2c = np.linalg.inv(np.asarray(c2w, np.float64))
        q = self.points @ w2c[:3, :3].T + w2c[:3, 3]
        z = q[:, 2]
        front = z > CLOUD_NEAR
        q, z = q[front], z[front]
        uv = np.round(camera_to_pixels(q, K)).astype(np.int64)
        u, v = uv[:, 0], uv[:, 1]
        inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
        return u[inside], v[inside], z[inside]


def _signed_distance(plane, pts: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Each pixel's signed distance to the support plane (``-inf`` where it has no depth)."""
    return np.where(valid, plane.signed_distance(np.nan_to_num(pts)), -np.inf)


def _off_plane(plane, pts: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pixels with depth above the support plane (more than its ``tau`` off it), and every
    pixel's signed distance to it."""
    sd = _signed_distance(plane, pts, valid)
    return valid & (sd > plane.tau), sd


class DepthTracker:
    """The depth method's state: the object cloud and the support plane; :meth:`frame` masks one frame."""

    def __init__(self, scene: Scene, first_index: int, first_mask: np.ndarray, segmenter=None, pedestal=None):
        self.scene = scene
        self.segmenter = segmenter
        f = scene.frames[first_index]
        depth = scene.depth(first_index, normalized=True)
        d = fill_depth(depth)
        pts = backproject(d, f.K, f.c2w)
        inner = erode(first_mask, 1) & (d > 0)
        if np.count_nonzero(inner) < 3:
            inner = first_mask & (d > 0)
        if not inner.any():
            raise InputError(f"frame {f.name}: the object's mask has no depth; use method 'flow'")
        self.cloud = ObjectCloud(pts[inner])
        self.plane = plane_around_mask(first_mask, depth, f.K, f.c2w)
        self.pedestal = pedestal
        self.around: ObjectCloud | None = None
        valid = depth > 0
        off = valid if self.plane is None else _off_plane(self.plane, pts, valid)[0]
        self._remember_around(first_mask, pts, valid, off)
        log.info(
            "object cloud: %d points, size %.4g; support plane: %s; pedestal: %s",
            len(self.cloud.points),
            self.cloud.size,
            "none" if self.plane is None else f"normal {np.round(self.plane.normal, 3).tolist()}",
            "none" if pedestal is None else "of another colour, left out in every frame",
        )

    def _remember_around(self, mask: np.ndarray, pts: np.ndarray, measured: np.ndarray, cand: np.ndarray) -> None:
        """Add the frame's surroundings of the object (measured depth, off the plane, near the
        cloud but not on it) to the cloud of what is not the object."""
        ring = measured & cand & ~dilate(mask, AROUND_PX)
        if not ring.any():
            return
        p = pts[ring]
        d = self.cloud.distance(p, upper=GROW_FRAC * self.cloud.size)
        p = p[np.isfinite(d) & (d > AROUND_GAP_FRAC * self.cloud.size)]
        if not len(p):
            return
        if self.around is None:
            self.around = ObjectCloud(p, voxel=self.cloud.voxel)
        else:
            self.around.add(p)

    def frame(self, i: int) -> np.ndarray:
        scene, f = self.scene, self.scene.frames[i]
        image = scene.image(i)
        depth = scene.depth(i, normalized=True)
        if depth is None:
            return self._splat_frame(i, image)
        d = fill_depth(depth)
        valid = d > 0
        u, v, z = self.cloud.project(f.K, f.c2w, f.width, f.height)
        dz = np.abs(d[v, u] - z)
        vis = valid[v, u] & (dz < OCC_REL * z)
        seeds = np.zeros((f.height, f.width), bool)
        seeds[v[vis], u[vis]] = True
        n_seeds = int(np.count_nonzero(seeds))
        if n_seeds < MIN_SEEDS:
            return np.zeros((f.height, f.width), bool)
        pts = backproject(d, f.K, f.c2w)
        zs = float(np.median(z[vis]))
        cand = valid
        unsure_band = None
        if self.plane is not None:
            plane = refine_plane(self.plane, self._window_points(pts, seeds, valid), f.c2w[:3, 3], zs)
            cand, sd = _off_plane(plane, pts, valid)
            unsure_band = valid & (np.abs(sd) <= 3.0 * plane.tau)
        if self.pedestal is not None:
            cand = cand & ~pedestal_pixels(image, self.pedestal)
        lab = depth_components(d, cand)
        counts = np.bincount(lab[seeds], minlength=lab.max() + 1)
        counts[0] = 0
        keep = np.nonzero(counts >= max(MIN_SEEDS, SEED_FRAC * n_seeds))[0]
        region = np.isin(lab, keep)
        if region.any():
            dist = self.cloud.distance(pts[region], upper=GROW_FRAC * self.cloud.size)
            ok = np.isfinite(dist)
            if self.around is not None:
                ok &= self.around.distance(pts[region], upper=GROW_FRAC * self.cloud.size) >= dist
            near = np.zeros_like(region)
            near[region] = ok
            region = keep_connected(near, seeds & near)
        if not region.any():
            return np.zeros((f.height, f.width), bool)
        seen = region  # what the frame's own depth confirms: sure foreground inside
        region = region | self._blind_splat(u, v, z, valid, region, f)  # probable foreground only
        unsure = None
        if unsure_band is not None:
            unsure = unsure_band & dilate(region, 2 * BAND_PX) & ~region
        mask = refine_region(image, region, BAND_PX, unsure=unsure, core=seen, segmenter=self.segmenter)
        self.cloud.add(pts[erode(mask, 1) & seen & (depth > 0)])
        self._remember_around(mask, pts, depth > 0, cand)
        return mask

    def _blind_splat(self, u, v, z, valid, region, f) -> np.ndarray:
        """The cloud's splat where the frame has no depth, joined to ``region`` (bool HxW)."""
        wide = dilate(erode(~valid, BLIND_PX), BLIND_PX)  # blind areas, not the thin holes at depth edges
        blind = wide[v, u]
        if not blind.any() or not region.any():
            return np.zeros_like(region)
        closed, _ = close_splat((f.height, f.width), u[blind], v[blind], z[blind], self.cloud.voxel, f.K[0, 0])
        return keep_connected(closed & wide | region, region) & wide

    @staticmethod
    def _window_points(pts: np.ndarray, seeds: np.ndarray, valid: np.ndarray) -> np.ndarray:
        vs, us = np.nonzero(seeds)
        sv, su = vs.max() - vs.min() + 1, us.max() - us.min() + 1
        win = np.zeros_like(valid)
        win[max(0, vs.min() - sv) : vs.max() + sv + 1, max(0, us.min() - su) : us.max() + su + 1] = True
        return pts[win & valid & ~dilate(seeds, 2)]

    def _splat_frame(self, i: int, image: np.ndarray) -> np.ndarray:
        f = self.scene.frames[i]
        u, v, z = self.cloud.project(f.K, f.c2w, f.width, f.height)
        closed, r = close_splat((f.height, f.width), u, v, z, self.cloud.voxel, f.K[0, 0])
        if not closed.any():
            return closed
        return refine_region(image, closed, max(BAND_PX, r), segmenter=self.segmenter)


def propagate_by_depth(scene: Scene, first_index: int, first_mask: np.ndarray, segmenter=None,
                       pedestal=None) -> list[np.ndarray]:
    """Every frame's mask, from ``first_mask`` in frame ``first_index`` (returned as is for it), by
    depth; ``pedestal``: the (object, pedestal) colours of the prompt frame's pedestal split, whose
    pedestal-coloured pixels no frame's region may take."""
    tracker = DepthTracker(scene, first_index, first_mask, segmenter=segmenter, pedestal=pedestal)
    masks: list[np.ndarray | None] = [None] * len(scene)
    masks[first_index] = first_mask
    for order in (range(first_index + 1, len(scene)), range(first_index - 1, -1, -1)):
        for i in order:
            masks[i] = tracker.frame(i)
    return masks
