"""Object occupancy by multi-view mask voting (NeRaser section 3.3): the grid, the vote, its components.

Every vertex of a regular grid is projected into every frame that has a mask. A frame OBSERVES a
vertex when the vertex is in front of the camera and projects inside the image; it VOTES for the
vertex when, in addition, the vertex projects inside the mask. A vertex is occupied when at least
``min_views`` frames observe it and the fraction of observing frames that vote for it is at least
``tau``. With ``tau = 1`` this is the classic visual hull; ``tau < 1`` tolerates a few bad masks.
Vertices observed by only a handful of frames are barely constrained (the hull of three views is a
wide cone: a pole cut by the top of every image flares out above the highest point most frames
see), so an occupied vertex must also be observed by ``min_view_fraction`` of the frames that see
the object (those with a non-empty mask).

Two refinements, both on by choice:

* masks are sampled bilinearly and thresholded at 0.5, so the silhouette boundary is located between
  pixel centres instead of snapping to them (sub-pixel, unbiased);
* with ``depth`` (sensor depth or a rendered depth function), a frame also withholds its vote when
  the vertex lies clearly IN FRONT of the surface that frame observed there: the vertex is then in
  free space (depth carving). This removes the "roof" a visual hull grows above objects seen only
  from above, and the wedges beside them. The observed depth at a vertex's projection is the
  bilinear depth where the 2 x 2 pixels around it show one surface, else the nearest of them (at
  depth edges and holes), so that carving stays conservative.

Grid bounds default to the intersection of the frusta through the masks' 2D bounding boxes
(:mod:`nerase.geometry.grid_bounds`), tightened by a coarse vote, and the resolution to about half a
pixel's footprint at the object, so nothing is hard-coded to a scene size. Everything runs in
float64 in the scene's normalized coordinates; the vote is one fused, parallel numba pass per frame
over the implicit grid (no per-vertex temporaries).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numba as nb
import numpy as np
from scipy import ndimage

from nerase.camera import NEAR
from nerase.geometry.grid_bounds import SCENE_LIMIT, grid_shape, hull_bounds, pixel_footprint
from nerase.geometry.sources import DepthSource, MaskSource, depth_getter, mask_getter
from nerase.io import InputError
from nerase.scene import Scene

log = logging.getLogger("nerase.geometry")

#: Automatic bounds: the hull box grows by BOUNDS_MARGIN of its size (plus two voxels) on every side.
BOUNDS_MARGIN = 0.08
#: Coarse bounds pass: vertices along the longest side, and the padding in coarse voxels.
COARSE_ALONG, COARSE_PAD = 40, 1.5
#: Depth carving: a vertex is in free space in a frame when it is nearer than the observed depth by
#: more than DEPTH_TOL_VOXELS voxels (or ``depth_tol``) + DEPTH_TOL_REL (or ``depth_tol_rel``) x its
#: depth. The defaults suit clean depth (simulated, or a converged NeRF's); with sensor noise of
#: standard deviation s, use a tolerance of about 2 s. Depth within 2x2 pixels that varies by more than
#: DEPTH_JUMP_REL x depth is a depth edge.
DEPTH_TOL_VOXELS, DEPTH_TOL_REL, DEPTH_JUMP_REL = 0.25, 0.0005, 0.02


@dataclass
class OccupancyGrid:
    """Voting result on a regular grid (normalized coordinates).

    ``points`` are the vertices in C order over ``resolution = (nx, ny, nz)`` (x slowest), so any
    per-vertex array reshapes to the grid with :meth:`volume`. ``votes`` counts the frames that see a
    vertex inside the mask (and not in free space), ``observed`` those whose frustum contains it.
    """

    points: np.ndarray
    occupied: np.ndarray
    votes: np.ndarray
    observed: np.ndarray
    bounds: np.ndarray  # (2, 3): lo, hi of the vertices
    resolution: tuple[int, int, int]
    voxel: float
    tau: float
    min_views: int  # the observing frames an occupied vertex needed (min_views, or the fraction's count)
    frames: list[int] = field(default_factory=list)
    dropped_frames: list[int] = field(default_factory=list)

    @property
    def occupied_points(self) -> np.ndarray:
        return self.points[self.occupied]

    def volume(self, values: np.ndarray | None = None) -> np.ndarray:
        """``values`` (default: ``occupied``) as an (nx, ny, nz) array."""
        return (self.occupied if values is None else values).reshape(self.resolution)

    def touches_border(self) -> np.ndarray:
        """(2, 3) bool: whether occupied vertices lie on the low / high face of each axis."""
        vol = self.volume()
        out = np.zeros((2, 3), bool)
        for ax in range(3):
            out[0, ax] = bool(np.take(vol, 0, axis=ax).any())
            out[1, ax] = bool(np.take(vol, -1, axis=ax).any())
        return out

    def components(self, min_fraction: float = 0.1) -> list[OccupancyGrid]:
        """One copy per 26-connected occupied component of at least ``min_fraction`` of the largest
        one's vertices, largest first: the objects of masks that cover several (removed together)."""
        labels, n = ndimage.label(self.volume(), structure=np.ones((3, 3, 3), bool))
        if n <= 1:
            return [self]
        sizes = np.bincount(labels.ravel())[1:]
        order = [int(k) for k in np.argsort(-sizes, kind="stable") if sizes[k] >= min_fraction * sizes.max()]
        return [replace(self, occupied=(labels == 1 + k).ravel()) for k in order]

    def largest_component(self) -> OccupancyGrid:
        """A copy keeping only the largest 26-connected occupied component (drops stray vertices)."""
        labels, n = ndimage.label(self.volume(), structure=np.ones((3, 3, 3), bool))
        if n <= 1:
            return self
        sizes = np.bincount(labels.ravel())[1:]
        keep = (labels == 1 + int(np.argmax(sizes))).ravel()
        return replace(self, occupied=keep)


def _grid_points(lo: np.ndarray, voxel: float, shape: tuple[int, int, int]) -> np.ndarray:
    axes = [lo[k] + voxel * np.arange(shape[k], dtype=np.float64) for k in range(3)]
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([x.ravel() for x in g], axis=1)


def vote_occupancy(
    scene: Scene,
    masks: MaskSource,
    bounds: np.ndarray | None = None,
    resolution: int | None = None,
    tau: float = 0.9,
    min_views: int = 3,
    min_view_fraction: float = 0.5,
    depth: DepthSource | None = None,
    depth_tol: float | None = None,
    depth_tol_rel: float = DEPTH_TOL_REL,
    frames: Sequence[int] | None = None,
    voxel: float | None = None,
) -> OccupancyGrid:
    """Vote grid vertices into / out of the object from the masks of ``frames`` (default: all).

    Args:
        scene: the normalized scene (poses, intrinsics; sensor depth with ``depth="sensor"``).
        masks: one bool mask per frame (None: frame not used) or ``i -> mask``.
        bounds: (2, 3) ``[lo, hi]`` in normalized coordinates; default :func:`hull_bounds`, widened
            by BOUNDS_MARGIN, tightened by a coarse vote and grown again where the occupied set
            reaches a face.
        resolution: vertices along the longest side; default from the pixel footprint.
        tau: least fraction of observing frames that must vote for an occupied vertex.
        min_views: least number of observing frames for an occupied vertex.
        min_view_fraction: and least fraction of the frames with a non-empty mask.
        depth: None (masks only), ``"sensor"`` or ``depth_fn(i)`` (normalized z-depth, 0 = none).
        depth_tol, depth_tol_rel: free-space tolerance, ``depth_tol + depth_tol_rel x depth``
            (normalized units); ``depth_tol`` defaults to DEPTH_TOL_VOXELS voxels.
        voxel: voxel edge (normalized units) instead of ``resolution``.

    Raises:
        ValueError: for ``tau`` outside (0, 1], ``min_views < 1`` or bad ``bounds``.
    """
    if not 0.0 < tau <= 1.0:
        raise ValueError(f"tau must be in (0, 1], got {tau}")
    if min_views < 1:
        raise ValueError(f"min_views must be >= 1, got {min_views}")
    if not 0.0 <= min_view_fraction <= 1.0:
        raise ValueError(f"min_view_fraction must be in [0, 1], got {min_view_fraction}")
    get_mask = mask_getter(scene, masks)
    get_depth = depth_getter(scene, depth)
    frames = list(range(len(scene))) if frames is None else list(frames)
    auto = bounds is None
    vote = lambda lo, edge, shape: _vote(  # noqa: E731
        scene, get_mask, get_depth, frames, lo, edge, shape, tau, min_views, min_view_fraction, depth_tol, depth_tol_rel
    )
    dropped: list[int] = []
    if auto:
        lo, hi, dropped = _auto_bounds(scene, masks, frames, min_views, vote)
    else:
        bb = np.asarray(bounds, dtype=np.float64)
        if bb.shape != (2, 3) or not np.all(np.isfinite(bb)) or np.any(bb[1] < bb[0]):
            raise ValueError(f"bounds must be a finite (2, 3) array [lo, hi] with lo <= hi, got {bb.tolist()}")
        lo, hi = bb[0], bb[1]
    footprint = pixel_footprint(scene, frames, (lo + hi) / 2.0)
    for _ in range(4):
        edge, shape = grid_shape(lo, hi, voxel, resolution, footprint)
        if auto:  # two voxels of room on every side
            lo, hi = lo - 2 * edge, hi + 2 * edge
            shape = _shape(lo, hi, edge)
        grid = vote(lo, edge, shape)
        grid.dropped_frames = dropped
        touch = grid.touches_border()
        if not auto or not touch.any():
            return grid
        new_lo, new_hi = _grown_bounds(lo, hi, touch)
        if np.array_equal(new_lo, lo) and np.array_equal(new_hi, hi):
            log.warning("occupancy reaches the grid border at the scene limit (+-%g normalized units): the masks' "
                        "region extends past the normalized scene; the grid stays at %s .. %s", SCENE_LIMIT, lo, hi)
            return grid
        lo, hi = new_lo, new_hi
        log.info("occupancy reaches the grid border: growing the bounds to %s .. %s", lo, hi)
    return grid


def _grown_bounds(lo: np.ndarray, hi: np.ndarray, touch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bounds grown by a quarter of their longest side on the sides the occupancy touches
    (``touch``: (2, 3) bool, lo and hi sides), up to the scene limit; never shrunk (bounds already
    past the limit stay where they are), so ``lo <= hi`` always holds."""
    grow = 0.25 * float((hi - lo).max())
    lo2 = np.where(touch[0], np.minimum(lo, np.maximum(lo - grow, -SCENE_LIMIT)), lo)
    hi2 = np.where(touch[1], np.maximum(hi, np.minimum(hi + grow, SCENE_LIMIT)), hi)
    return lo2, hi2


def _shape(lo: np.ndarray, hi: np.ndarray, edge: float) -> tuple[int, int, int]:
    n = np.ceil((hi - lo) / edge - 1e-9).astype(int) + 1
    return int(n[0]), int(n[1]), int(n[2])


def _auto_bounds(scene, masks, frames, min_views, vote) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Bounds from the mask-box frusta (:func:`hull_bounds`), tightened by a coarse vote.

    The frusta intersection is open where masks touch the image border (a tall object cut by every
    frame's top edge leaves it unbounded upwards). A coarse grid (COARSE_ALONG vertices along the
    longest side) over it keeps the box of the occupied vertices, or else of the vertices at least
    ``min_views`` frames observe (nothing else can be occupied), grown by COARSE_PAD coarse voxels.
    """
    hb = hull_bounds(scene, masks, frames)
    if hb is None:  # no mask has any pixel: nothing can be occupied
        return np.full(3, -1.0), np.full(3, 1.0), []
    lo, hi = hb.lo, hb.hi
    pad = BOUNDS_MARGIN * (hi - lo).max()
    lo, hi = lo - pad, hi + pad
    edge = float((hi - lo).max()) / (COARSE_ALONG - 1)
    coarse = vote(lo, edge, _shape(lo, hi, edge))
    keep = coarse.occupied if coarse.occupied.any() else coarse.observed >= min_views
    if keep.any():
        pts = coarse.points[keep]
        lo = np.maximum(lo, pts.min(axis=0) - COARSE_PAD * edge)
        hi = np.minimum(hi, pts.max(axis=0) + COARSE_PAD * edge)
    return lo, hi, hb.dropped


@nb.njit(parallel=True, cache=True)
def _vote_frame(lo, edge, nx, ny, nz, rot, cam, k, width, height, mask, depth, tol_abs, tol_rel, jump_rel, votes,
                observed):
    """Add one frame's observations and votes for every vertex of the grid (in place).

    Same rules as :func:`~nerase.camera.project_points`, :func:`~nerase.camera.in_image` and
    :func:`~nerase.camera.sample_bilinear` (mask >= 0.5), fused into one pass. The observed depth is
    the bilinear depth where the 2x2 pixels around are one surface (all valid, spread <= ``jump_rel``
    x depth), else the nearest of the valid ones; without a valid one, or with ``depth`` of size 0,
    nothing is carved.
    """
    fx, s, cx, fy, cy = k[0, 0], k[0, 1], k[0, 2], k[1, 1], k[1, 2]
    has_depth = depth.size > 0
    for ix in nb.prange(nx):
        dx = lo[0] + ix * edge - cam[0]
        for iy in range(ny):
            dy = lo[1] + iy * edge - cam[1]
            base = (ix * ny + iy) * nz
            for iz in range(nz):
                dz = lo[2] + iz * edge - cam[2]
                pz = rot[0, 2] * dx + rot[1, 2] * dy + rot[2, 2] * dz
                if pz <= NEAR:
                    continue
                px = rot[0, 0] * dx + rot[1, 0] * dy + rot[2, 0] * dz
                py = rot[0, 1] * dx + rot[1, 1] * dy + rot[2, 1] * dz
                u = (fx * px + s * py) / pz + cx
                v = fy * py / pz + cy
                if u < -0.5 or u > width - 0.5 or v < -0.5 or v > height - 0.5:
                    continue
                observed[base + iz] += 1
                uc = min(max(u, 0.0), width - 1.0)
                vc = min(max(v, 0.0), height - 1.0)
                u0 = min(int(math.floor(uc)), max(width - 2, 0))
                v0 = min(int(math.floor(vc)), max(height - 2, 0))
                u1 = min(u0 + 1, width - 1)
                v1 = min(v0 + 1, height - 1)
                fu = uc - u0
                fv = vc - v0
                val = (mask[v0, u0] * (1.0 - fu) + mask[v0, u1] * fu) * (1.0 - fv) + (
                    mask[v1, u0] * (1.0 - fu) + mask[v1, u1] * fu
                ) * fv
                if val < 0.5:
                    continue
                if has_depth:
                    d00, d01, d10, d11 = depth[v0, u0], depth[v0, u1], depth[v1, u0], depth[v1, u1]
                    dmin, dmax = math.inf, 0.0
                    for d in (d00, d01, d10, d11):
                        if d > 0.0:
                            dmin = min(dmin, d)
                            dmax = max(dmax, d)
                    if dmin < math.inf:
                        dref = dmin  # the nearest surface around, across depth edges and holes
                        if d00 > 0.0 and d01 > 0.0 and d10 > 0.0 and d11 > 0.0 and dmax - dmin <= jump_rel * dmin:
                            dref = (d00 * (1.0 - fu) + d01 * fu) * (1.0 - fv) + (d10 * (1.0 - fu) + d11 * fu) * fv
                        if pz < dref - tol_abs - tol_rel * pz:
                            continue
                votes[base + iz] += 1


def _vote(scene, get_mask, get_depth, frames, lo, edge, shape, tau, min_views, view_fraction, depth_tol,
          tol_rel) -> OccupancyGrid:
    n = int(np.prod(shape))
    votes = np.zeros(n, np.int32)
    observed = np.zeros(n, np.int32)
    tol_abs = DEPTH_TOL_VOXELS * edge if depth_tol is None else float(depth_tol)
    no_depth = np.zeros((0, 0), np.float32)
    used, seeing = [], 0
    for i in frames:
        m = get_mask(i)
        if m is None:
            continue
        used.append(i)
        seeing += bool(m.any())
        fr = scene.frames[i]
        dmap = get_depth(i) if get_depth is not None else None
        if dmap is None:
            dmap = no_depth
        else:
            dmap = np.asarray(dmap, dtype=np.float32)
            if dmap.shape != m.shape:
                raise InputError(f"frame {fr.name}: depth is {dmap.shape[::-1]}, the mask {m.shape[::-1]}")
            dmap = np.ascontiguousarray(np.where(np.isfinite(dmap), dmap, 0.0), dtype=np.float32)
        _vote_frame(np.asarray(lo, np.float64), float(edge), shape[0], shape[1], shape[2],
                    np.ascontiguousarray(fr.c2w[:3, :3]), np.ascontiguousarray(fr.c2w[:3, 3]), fr.K,
                    fr.width, fr.height, np.ascontiguousarray(m, dtype=np.float32), dmap, tol_abs, tol_rel, DEPTH_JUMP_REL,
                    votes, observed)
    need = max(min_views, int(np.ceil(view_fraction * seeing - 1e-9)))
    occupied = (observed >= need) & (votes >= tau * observed - 1e-9)
    points = _grid_points(lo, edge, shape)
    return OccupancyGrid(points, occupied, votes, observed, np.stack([points[0], points[-1]]), shape, float(edge),
                         tau, need, used)
