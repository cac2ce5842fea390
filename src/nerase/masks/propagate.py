"""From the object's mask in one frame to its mask in every frame of the scene.

Two ways, picked by ``method`` (``"auto"``: depth when the prompt frame and at least half of the
frames have depth and at least :data:`MIN_DEPTH_COVERAGE` of the first mask has depth, else flow):

``"depth"`` (depth maps and poses)
    The first mask is lifted to 3D with its depth (normalized world) into the **object cloud**.
    Frames are visited outwards from the prompt frame (forwards to the end, then backwards to the
    start). In each frame the cloud is projected, and a projected point counts as a seed only when
    the frame's own depth agrees with it (within :data:`OCC_REL` of the depth): points hidden
    behind something else, or on the object's far side, are dropped (the occlusion test). The
    seeds select the frame's depth-continuous regions off the support plane (see
    :mod:`nerase.masks.first_frame`; the plane is fitted once around the first mask and refined
    per frame); these are cut to pixels whose 3D points lie within :data:`GROW_FRAC` of the
    object's size of the cloud (depth consistency with the object's 3D extent), and GrabCut
    refines the edges (interior sure foreground, a band probable, the rest background). The
    refined mask's depth-confirmed pixels are added to the cloud, so that sides of the object not
    seen in the first frame join it as the camera moves around. A frame without depth gets the
    cloud's splat (closed, no occlusion test) refined by GrabCut.

``"flow"`` (no depth)
    Frames are visited the same way. Optical flow (``cv2.DISOpticalFlow``) between each frame and
    its already masked neighbour moves the neighbour's mask twice: densely (follows faces turning
    into view) and by one RANSAC affine motion fitted to the flow inside the mask (keeps thin
    parts attached where the flow is poor). Where both agree is sure foreground, where one says
    so probable, plus a band around them and, where the mask meets the image border, what came
    into view. GrabCut labels the probable pixels twice, with colour models learned from the
    frame and with models frozen to the sure pixels (no creeping into a similar background), and
    the result most unlike its surroundings is kept (see :func:`_flow_step`).

An optional segmenter (:class:`~nerase.masks.onnx_segmenter.OnnxSegmenter`) replaces GrabCut as
the refinement: it gets the seed region (depth region, splat or warped mask) as its prior and its
foreground is kept near (within a band of) and connected to that region.

``dilation_px`` grows every returned mask by a disk of that radius (removal wants the object and
its soft edge); the propagation itself works on the undilated masks.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from nerase.io import InputError
from nerase.masks.first_frame import (
    BAND_PX,
    PLANE_REL,
    Plane,
    add_soft_edge,
    backproject,
    depth_components,
    fill_depth,
    fill_small_holes,
    fit_support_plane,
    grabcut,
    keep_connected,
    plane_tau,
    ring_contrast,
    trimap_from_region,
)
from nerase.morphology import close_splat, dilate, erode
from nerase.scene import Scene

log = logging.getLogger("nerase.masks")

METHODS = ("auto", "depth", "flow")

#: A projected cloud point is visible when the frame's depth is within this fraction of its depth.
OCC_REL = 0.03
#: A frame's region may extend this far (fraction of the first cloud's size) beyond the cloud.
GROW_FRAC = 0.3
#: Cloud voxel size, as a fraction of the first cloud's size.
VOXEL_FRAC = 1.0 / 200.0
#: A depth region needs this many seeds (and this fraction of all seeds) to be selected.
MIN_SEEDS = 3
SEED_FRAC = 0.02
#: Below this share of the first mask's pixels with depth, "auto" propagates by flow.
MIN_DEPTH_COVERAGE = 0.3
#: Flow path: RANSAC distance (pixels) and least inlier share of the mask's affine motion, and
#: how much worse than the flow it may match the object's grey levels.
AFFINE_PX = 2.0
AFFINE_INLIERS = 0.3
AFFINE_ERR_RATIO = 1.5
AFFINE_ERR_SLACK = 4.0
#: Flow path: a refined mask may differ in area from the warped one by at most this factor.
MAX_AREA_CHANGE = 1.25
#: Flow path: band half-width (fraction of the image's larger side, at least :data:`BAND_PX`).
FLOW_BAND_FRAC = 0.008


# --------------------------------------------------------------------------------------------
# the object's 3D cloud
# --------------------------------------------------------------------------------------------


class ObjectCloud:
    """The object's 3D points (normalized world), voxel-downsampled, with a lazily built KD-tree."""

    def __init__(self, points: np.ndarray):
        pts = points[np.isfinite(points).all(axis=1)]
        if len(pts) == 0:
            raise ValueError("the object cloud needs at least one point")
        lo, hi = np.percentile(pts, [1, 99], axis=0)
        self.size = max(float(np.linalg.norm(hi - lo)), 1e-9)
        self.voxel = self.size * VOXEL_FRAC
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
        """Pixels (int u, v) and z-depths of the cloud points in front of the camera and inside the image."""
        w2c = np.linalg.inv(np.asarray(c2w, np.float64))
        q = self.points @ w2c[:3, :3].T + w2c[:3, 3]
        z = q[:, 2]
        front = z > 1e-9
        q, z = q[front], z[front]
        u = np.round(K[0, 0] * q[:, 0] / z + K[0, 2]).astype(np.int64)
        v = np.round(K[1, 1] * q[:, 1] / z + K[1, 2]).astype(np.int64)
        inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
        return u[inside], v[inside], z[inside]


# --------------------------------------------------------------------------------------------
# support plane around a mask
# --------------------------------------------------------------------------------------------


def plane_around_mask(mask: np.ndarray, depth: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> Plane | None:
    """The support plane under a masked object, fitted to the depth around it.

    The points are those with depth in a window around the mask (its bounding box grown by its
    size on every side), outside the mask; the mask's own interior points play the clicks of
    :func:`~nerase.masks.first_frame.fit_support_plane` (the camera and the object on one side).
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


def refine_plane(plane: Plane, points: np.ndarray, camera: np.ndarray, depth_scale: float) -> Plane:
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
    return Plane(normal=n, offset=off, tau=plane_tau(res, depth_scale), inliers=len(res))


# --------------------------------------------------------------------------------------------
# refinement backends
# --------------------------------------------------------------------------------------------


def _refine(image, region, band, unsure=None, core=None, segmenter=None, frozen=False) -> np.ndarray:
    """GrabCut (or the segmenter) around ``region``; the result stays connected to the region.

    ``region``'s interior (eroded by ``band``) is sure foreground, limited to ``core`` when given
    (the rest of the region is then probable); ``unsure`` pixels outside become probable
    background; ``frozen`` fixes the colour models (:func:`~nerase.masks.first_frame.grabcut`).
    """
    if not region.any():
        return region
    if segmenter is not None:
        prob = segmenter.predict(image, region)
        mask = (prob > 0.5) & dilate(region, 3 * band)
    else:
        tri = trimap_from_region(region, band, unsure=unsure)
        if core is not None:
            tri[(tri == cv2.GC_FGD) & ~erode(core, band)] = cv2.GC_PR_FGD
        mask = grabcut(image, tri, frozen=frozen)
    anchors = erode(region if core is None else core & region, band)
    mask = keep_connected(mask, anchors if anchors.any() else region)
    return add_soft_edge(image, fill_small_holes(mask))


# --------------------------------------------------------------------------------------------
# depth propagation
# --------------------------------------------------------------------------------------------


class _DepthTracker:
    """The depth method's state: the object cloud and the support plane; :meth:`frame` masks one frame."""

    def __init__(self, scene: Scene, first_index: int, first_mask: np.ndarray, segmenter=None):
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
        log.info(
            "object cloud: %d points, size %.4g; support plane: %s",
            len(self.cloud.points),
            self.cloud.size,
            "none" if self.plane is None else f"normal {np.round(self.plane.normal, 3).tolist()}",
        )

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
            sd = np.where(valid, plane.signed_distance(np.nan_to_num(pts)), -np.inf)
            cand = valid & (sd > plane.tau)
            unsure_band = valid & (np.abs(sd) <= 3.0 * plane.tau)
        lab = depth_components(d, cand)
        counts = np.bincount(lab[seeds], minlength=lab.max() + 1)
        counts[0] = 0
        keep = np.nonzero(counts >= max(MIN_SEEDS, SEED_FRAC * n_seeds))[0]
        region = np.isin(lab, keep)
        if region.any():
            dist = self.cloud.distance(pts[region], upper=GROW_FRAC * self.cloud.size)
            near = np.zeros_like(region)
            near[region] = np.isfinite(dist)
            region = keep_connected(near, seeds & near)
        if not region.any():
            return np.zeros((f.height, f.width), bool)
        unsure = None
        if unsure_band is not None:
            unsure = unsure_band & dilate(region, 2 * BAND_PX) & ~region
        mask = _refine(image, region, BAND_PX, unsure=unsure, segmenter=self.segmenter)
        self.cloud.add(pts[erode(mask, 1) & region & (depth > 0)])
        return mask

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
        return _refine(image, closed, max(BAND_PX, r), segmenter=self.segmenter)


# --------------------------------------------------------------------------------------------
# flow propagation
# --------------------------------------------------------------------------------------------


@dataclass
class Warp:
    """A mask moved into the next frame: by dense flow, by one affine motion, and what came into view."""

    dense: np.ndarray
    rigid: np.ndarray | None
    newly_visible: np.ndarray


def warp_mask(mask: np.ndarray, image_from: np.ndarray, image_to: np.ndarray, flow_engine=None) -> Warp:
    """Move ``mask`` from ``image_from`` to ``image_to`` with DIS optical flow, two ways.

    * dense: each pixel of ``image_to`` takes the mask value where its backward flow points
      (follows faces turning into view, but frays where the flow is poor);
    * rigid: the forward flow at the mask's interior gives point matches and a RANSAC affine
      motion (:data:`AFFINE_PX`) moves the whole mask coherently (thin parts stay attached);
      None when under :data:`AFFINE_INLIERS` of the matches fit one, or when it explains the
      object's grey levels clearly worse than the flow does (median absolute difference above
      :data:`AFFINE_ERR_RATIO` x the flow's + :data:`AFFINE_ERR_SLACK`).

    ``newly_visible`` marks the pixels of ``image_to`` that the affine motion maps outside
    ``image_from`` (what came into view; empty without it).
    """
    dis = flow_engine or cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    g_to = cv2.cvtColor(image_to, cv2.COLOR_RGB2GRAY)
    g_from = cv2.cvtColor(image_from, cv2.COLOR_RGB2GRAY)
    h, w = mask.shape
    back = dis.calc(g_to, g_from, None)
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    dense = (
        cv2.remap(
            mask.astype(np.float32),
            gx + back[..., 0],
            gy + back[..., 1],
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0.0,
        )
        > 0.5
    )
    rigid, newly = None, np.zeros_like(mask)
    inner = erode(mask, 2)
    if np.count_nonzero(inner) < 20:
        inner = mask
    vs, us = np.nonzero(inner)
    if len(vs) >= 12:
        if len(vs) > 4000:
            pick = np.random.default_rng(0).choice(len(vs), 4000, replace=False)
            vs, us = vs[pick], us[pick]
        fwd = dis.calc(g_from, g_to, None)
        src = np.stack([us, vs], axis=1).astype(np.float32)
        A, inl = cv2.estimateAffine2D(src, src + fwd[vs, us], method=cv2.RANSAC, ransacReprojThreshold=AFFINE_PX)
        if A is not None and inl is not None and inl.mean() >= AFFINE_INLIERS:
            # the affine motion must explain the object's look at least about as well as the flow
            to = g_to.astype(np.float32)
            p_aff = src @ A[:, :2].T + A[:, 2]
            p_flow = src + fwd[vs, us]
            val = g_from[vs, us].astype(np.float32)
            err_aff = np.median(np.abs(_sample(to, p_aff) - val))
            err_flow = np.median(np.abs(_sample(to, p_flow) - val))
            if err_aff <= AFFINE_ERR_RATIO * err_flow + AFFINE_ERR_SLACK:
                rigid = cv2.warpAffine(mask.astype(np.uint8) * 255, A, (w, h), flags=cv2.INTER_LINEAR) > 127
                seen = cv2.warpAffine(np.full((h, w), 255, np.uint8), A, (w, h), flags=cv2.INTER_NEAREST)
                newly = seen == 0
    return Warp(dense=dense, rigid=rigid, newly_visible=newly)


def _sample(image: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of a float image at [N, 2] (u, v) points (edge values outside)."""
    m = np.ascontiguousarray(pts[:, :1].reshape(-1, 1, 1).astype(np.float32))
    n = np.ascontiguousarray(pts[:, 1:].reshape(-1, 1, 1).astype(np.float32))
    return cv2.remap(image, m, n, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1)


def _strip_width(new: np.ndarray) -> int:
    """How far (pixels) the newly visible strip reaches in from the image border."""
    vs, us = np.nonzero(new)
    if not len(vs):
        return 0
    h, w = new.shape
    inward = np.minimum(np.minimum(us, w - 1 - us), np.minimum(vs, h - 1 - vs))
    return int(inward.max()) + 1


def _entering(warped: np.ndarray, new: np.ndarray, band: int) -> np.ndarray | None:
    """Newly visible pixels next to where the mask meets the image border: maybe more of the object."""
    edge = np.zeros_like(warped)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    touching = warped & edge
    if not touching.any() or not new.any():
        return None
    reach = min(_strip_width(new), int(0.1 * max(warped.shape))) + band
    return new & dilate(touching, reach)


def _flow_band(mask: np.ndarray) -> int:
    h, w = mask.shape
    band = max(BAND_PX, int(round(FLOW_BAND_FRAC * max(h, w))))
    size = np.sqrt(max(np.count_nonzero(mask), 1))
    return int(max(1, min(band, round(0.15 * size))))


def _flow_step(image: np.ndarray, warp: Warp, segmenter=None) -> np.ndarray:
    """Refine a warped mask into the frame's mask.

    Where the dense and the rigid warps agree is sure foreground, where only one says so
    probable. GrabCut runs twice, with colour models re-learned from the frame (follows changes
    of appearance, but can creep into a similar background) and with models frozen to the sure
    pixels (cannot creep, but can give up a part whose look changed). Of the results whose area
    is within a factor :data:`MAX_AREA_CHANGE` of the warped region's, the one most unlike its
    surroundings (:func:`~nerase.masks.first_frame.ring_contrast`) is kept; with none, the
    warped region itself.
    """
    if warp.rigid is None:
        region, core = warp.dense, None
    else:
        region, core = warp.dense | warp.rigid, warp.dense & warp.rigid
    band = _flow_band(region)
    entering = _entering(region, warp.newly_visible, band)
    if segmenter is not None:
        return _refine(image, region, band, unsure=entering, core=core, segmenter=segmenter)
    results = [_refine(image, region, band, unsure=entering, core=core, frozen=f) for f in (False, True)]
    area = max(np.count_nonzero(region), 1)
    results = [m for m in results if 1.0 / MAX_AREA_CHANGE <= np.count_nonzero(m) / area <= MAX_AREA_CHANGE]
    if not results:
        return region
    return max(results, key=lambda m: ring_contrast(image, m))


def _flow_propagate(scene: Scene, first_index: int, first_mask: np.ndarray, segmenter=None) -> list[np.ndarray]:
    n = len(scene)
    masks: list[np.ndarray | None] = [None] * n
    masks[first_index] = first_mask
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    for order in (range(first_index + 1, n), range(first_index - 1, -1, -1)):
        prev_i = first_index
        prev_img = scene.image(first_index)
        for i in order:
            img = scene.image(i)
            prev = masks[prev_i]
            if prev.any() and img.shape == prev_img.shape:
                masks[i] = _flow_step(img, warp_mask(prev, prev_img, img, dis), segmenter=segmenter)
            else:
                masks[i] = np.zeros(img.shape[:2], bool)
            prev_i, prev_img = i, img
    return masks


# --------------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------------


def depth_coverage(scene: Scene, index: int, mask: np.ndarray) -> float:
    """Share of ``mask``'s pixels with depth in frame ``index`` (after filling small holes)."""
    depth = scene.depth(index)
    n = np.count_nonzero(mask)
    if depth is None or n == 0:
        return 0.0
    return float(np.count_nonzero(mask & (fill_depth(depth) > 0)) / n)


def resolve_method(scene: Scene, first_index: int, first_mask: np.ndarray, method: str = "auto") -> str:
    """The method :func:`propagate` uses: :func:`choose_method`, and ``"auto"`` falls back to flow
    when under :data:`MIN_DEPTH_COVERAGE` of the first mask has depth (dark, shiny, see-through
    objects); an explicit ``"depth"`` then raises :class:`~nerase.io.InputError`."""
    chosen = choose_method(scene, first_index, method)
    if chosen != "depth":
        return chosen
    name = scene.frames[first_index].name
    coverage = depth_coverage(scene, first_index, first_mask)
    if coverage >= MIN_DEPTH_COVERAGE:
        return chosen
    if method == "depth":
        raise InputError(
            f"frame {name}: only {100 * coverage:.0f}% of the object's mask has depth (dark, shiny or "
            "see-through objects return none); use method 'flow' or 'auto'"
        )
    log.warning("frame %s: only %.0f%% of the object's mask has depth; propagating by flow", name, 100 * coverage)
    return "flow"


def choose_method(scene: Scene, first_index: int, method: str = "auto") -> str:
    """Resolve ``"auto"``: depth when the first frame and at least half of all frames have depth."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    with_depth = [f.depth is not None for f in scene.frames]
    if method == "depth" and not with_depth[first_index]:
        raise ValueError(f"frame {scene.frames[first_index].name} has no depth: method 'depth' needs it")
    if method != "auto":
        return method
    return "depth" if with_depth[first_index] and 2 * sum(with_depth) >= len(with_depth) else "flow"


def propagate(
    scene: Scene,
    first_index: int,
    first_mask: np.ndarray,
    method: str = "auto",
    dilation_px: int = 0,
    segmenter=None,
    reanchor: bool = True,
) -> list[np.ndarray]:
    """The object's bool mask in every frame of ``scene``, from its mask in frame ``first_index``.

    Args:
        scene: the normalized scene.
        first_index: the prompt frame.
        first_mask: bool HxW mask of the object in that frame (returned, dilated, for it).
        method: ``"auto"``, ``"depth"`` or ``"flow"`` (module docstring).
        dilation_px: radius of the disk every returned mask is dilated by (>= 0).
        segmenter: optional refinement backend with ``predict(image, prior) -> probabilities``.
        reanchor: flow method: re-anchor the masks on the poses afterwards
            (:func:`nerase.masks.reanchor.reanchor`).

    Returns:
        one bool mask per frame, in scene order (empty where the object is not seen).
    """
    if dilation_px < 0:
        raise ValueError(f"dilation_px must be >= 0, got {dilation_px}")
    if not 0 <= first_index < len(scene):
        raise ValueError(f"first_index {first_index} out of range for {len(scene)} frames")
    f = scene.frames[first_index]
    first_mask = np.asarray(first_mask, bool)
    if first_mask.shape != (f.height, f.width):
        raise ValueError(f"first_mask is {first_mask.shape[::-1]} but frame {f.name} is {f.width}x{f.height}")
    method = resolve_method(scene, first_index, first_mask, method)
    log.info("propagating the mask of frame %s to %d frames by %s", f.name, len(scene), method)
    if method == "depth":
        tracker = _DepthTracker(scene, first_index, first_mask, segmenter=segmenter)
        masks: list[np.ndarray | None] = [None] * len(scene)
        masks[first_index] = first_mask
        for order in (range(first_index + 1, len(scene)), range(first_index - 1, -1, -1)):
            for i in order:
                masks[i] = tracker.frame(i)
    else:
        masks = _flow_propagate(scene, first_index, first_mask, segmenter=segmenter)
        if reanchor:
            from nerase.masks.reanchor import reanchor as reanchor_masks
            from nerase.masks.reanchor import refine_on_colour

            masks = reanchor_masks(scene, masks, refine_on_colour(segmenter), protect=(first_index,)).masks
    return [dilate(m, dilation_px) if dilation_px else m.copy() for m in masks]
