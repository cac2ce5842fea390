"""The support plane seen from above: a square of it in cells, and its picture from every photo.

:class:`PlaneSquare` is a square of the plane in cells about one pixel's footprint across
(:func:`ground_cell`); :func:`plane_mosaic` gives each cell the median colour over the frames that
see it there (their depth agrees with the plane's, off the objects' masks): one image of the
support, noise and exposure drift averaged out, free of perspective; :func:`open_air` says which
cells are past the support's end (many photos see through them). The shadows step finds cast
shadows in it (:mod:`nerase.inpaint.shadow`); the never-seen area under an object can be painted in
it (:mod:`nerase.inpaint.carry`), where the support's texture is the same size everywhere and every
photo's view of it is context; :func:`frame_cells` says which cell each pixel of a frame sees.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from nerase.camera import camera_rays, in_image, project_points, sample_bilinear
from nerase.geometry.nsa import ON_PLANE_REL
from nerase.morphology import dilate

#: The mosaic is taken this many cells at a time (memory: frames x tile x 3 floats).
MOSAIC_TILE = 16384
#: A cell needs at least this many frames' samples to count.
MIN_VIEWS = 3
#: A frame sees past a cell where its depth there is farther than the cell by this share of the
#: cell's depth: twice the on-plane tolerance (estimated depth errs by a few percent; a support's
#: end drops by far more: a bench's 0.45 m to the paving).
PAST_REL = 2 * ON_PLANE_REL
#: A cell is past the support's end where this share of its frames see through it (:func:`open_air`).
AIR_SHARE = 1 / 3
#: At most this many cells on a side (memory: frames x cells^2 x 3 floats).
MAX_CELLS = 480


@dataclass
class PlaneSquare:
    """A square of the plane in cells: ``origin`` (3,) the world point of cell (0, 0), ``u``, ``v``
    (3,) the in-plane unit axes (columns, rows), ``normal`` pointing up (to the object), ``cell``
    its side (normalized units) and ``size`` the cells on a side."""

    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    normal: np.ndarray
    cell: float
    size: int

    def points(self) -> np.ndarray:
        """(size, size, 3) the cells' centres."""
        j, i = np.meshgrid(np.arange(self.size), np.arange(self.size))
        return self.origin + (j[..., None] * self.u + i[..., None] * self.v) * self.cell

    def cells_of(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) fractional (column, row) cell coordinates of world points on the plane."""
        d = np.asarray(points, np.float64) - self.origin
        return np.stack([d @ self.u, d @ self.v], axis=-1) / self.cell


def plane_mosaic(square: PlaneSquare, images: Sequence[np.ndarray], Ks, c2ws, depth: Callable[[int], np.ndarray | None],
                 masks: Sequence[np.ndarray], mask_grow: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The square's median colour over the frames that see each cell (float HxWx3 in the images'
    units, NaN where fewer than :data:`MIN_VIEWS` did), the count of those frames per cell and the
    count of frames that see past it. A frame sees a cell when it projects in the image, off the
    frame's mask grown by ``mask_grow`` pixels, and the frame's depth there (``depth(i)``,
    normalized, 0 unknown) agrees with the cell's within :data:`ON_PLANE_REL`; it sees past the cell
    where that depth lies farther than the cell by more than :data:`PAST_REL` of it (no plane
    there: the ray went through); a frame without depth there does not count."""
    pts = square.points().reshape(-1, 3)
    frames = []  # per frame that can see the square: (index, image, depth, grown mask)
    for i, img in enumerate(images):
        if (np.asarray(c2ws[i])[:3, 3] - square.origin) @ square.normal <= 0:
            continue  # the camera below the plane
        d = depth(i)
        if d is not None:
            frames.append((i, np.asarray(img, np.float32), d, dilate(masks[i], mask_grow)))
    med = np.full((len(pts), 3), np.nan, np.float32)
    count = np.zeros(len(pts), np.int64)
    past = np.zeros(len(pts), np.int64)
    for lo in range(0, len(pts), MOSAIC_TILE):  # in tiles of cells: frames x cells x 3 floats at once
        tile = pts[lo:lo + MOSAIC_TILE]
        samples = np.full((len(frames), len(tile), 3), np.nan, np.float32)
        for k, (i, im, d, grown) in enumerate(frames):
            h, w = im.shape[:2]
            uv, z = project_points(tile, Ks[i], c2ws[i])
            ok = in_image(uv, w, h) & (z > 0)
            px = np.clip(np.round(uv).astype(np.int64), 0, [w - 1, h - 1])
            dz = d[px[:, 1], px[:, 0]]
            ok &= (dz > 0) & ~grown[px[:, 1], px[:, 0]]
            zs = np.maximum(z, 1e-9)
            past[lo:lo + len(tile)] += ok & (dz - z > PAST_REL * zs)
            ok &= np.abs(dz - z) <= ON_PLANE_REL * zs
            if ok.any():
                samples[k, ok] = np.stack([sample_bilinear(im[..., c], uv[ok]) for c in range(3)], axis=1)
        count[lo:lo + len(tile)] = np.isfinite(samples[..., 0]).sum(axis=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN cells: unseen
            med[lo:lo + len(tile)] = np.nanmedian(samples, axis=0)
    med[count < MIN_VIEWS] = np.nan
    s = square.size
    return med.reshape(s, s, 3), count.reshape(s, s), past.reshape(s, s)


def open_air(count: np.ndarray, past: np.ndarray) -> np.ndarray:
    """The cells past the support's end (:func:`plane_mosaic`'s counts): those that at least
    :data:`AIR_SHARE` of the frames judging them (on the plane or past it), and two at least, see
    through, as far as they join the square's border (the support ends across the square and the
    air runs on to its side; a few cells that a noisy depth sees through inside the support stay
    the support: 6 % depth noise on a table top left 3.6 % of its cells seen through, 0.5 % joined
    to the border). What some frames' depth puts on the plane past the end (a depth estimated from
    photos smoothed over a bench's edge: the wall or floor behind) is not the support."""
    through = (past >= 2) & (past >= AIR_SHARE * (past + count))
    labels, _ = ndimage.label(through, structure=np.ones((3, 3), bool))
    rim = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return np.isin(labels, rim[rim > 0])


def ground_cell(Ks, c2ws, point: np.ndarray) -> float:
    """The median over the frames of one pixel's footprint at ``point``'s distance (normalized
    units): the mosaic's cell."""
    sizes = [np.linalg.norm(np.asarray(c)[:3, 3] - point) / float(K[0, 0]) for K, c in zip(Ks, c2ws, strict=True)]
    return float(np.median(sizes))


def plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two in-plane unit axes ``u``, ``v`` of the plane with unit ``normal`` (``u x v = normal``)."""
    n = np.asarray(normal, np.float64)
    e = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = e - (e @ n) * n
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def square_around(points: np.ndarray, normal, offset: float, cell: float, margin: float) -> PlaneSquare:
    """The square of the plane ``normal . X + offset = 0`` around ``points`` (M, 3; dropped on the
    plane) grown by ``margin`` on each side, in cells of ``cell`` (coarsened to :data:`MAX_CELLS`
    (+1) a side at most); its normal is ``normal`` as given (pointing to the cameras' side)."""
    n = np.asarray(normal, np.float64)
    length = float(np.linalg.norm(n))
    n, offset = n / length, float(offset) / length
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    foot = pts - np.outer(pts @ n + offset, n)
    centre = foot.mean(axis=0)
    u, v = plane_axes(n)
    d = foot - centre
    half = float(max(np.abs(d @ u).max(), np.abs(d @ v).max())) + float(margin)
    cell = max(float(cell), 2 * half / MAX_CELLS, 1e-12)
    size = int(np.ceil(2 * half / cell)) + 1
    return PlaneSquare(centre - half * (u + v), u, v, n, cell, size)


def frame_cells(square: PlaneSquare, K, c2w, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pixel of a ``width`` x ``height`` frame, the (column, row) cell of ``square`` its ray meets
    the plane in (float32 HxWx2, for ``cv2.remap``), that plane point's z-depth (0 where the ray
    misses) and whether it meets the plane in front of the camera."""
    o, dirs, _ = camera_rays(K, c2w, width, height, dtype=np.float64)
    dirs = dirs.reshape(height, width, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -((o[0] - square.origin) @ square.normal) / (dirs @ square.normal)
    hit = np.isfinite(t) & (t > 0)
    t = np.where(hit, t, 0.0)
    pts = o[0] + dirs * t[..., None]
    z = t * (dirs @ np.asarray(c2w)[:3, 2])
    return square.cells_of(pts.reshape(-1, 3)).reshape(height, width, 2).astype(np.float32), z, hit


def look_up(image: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``image`` (cells x cells [x C]) sampled at ``cells`` (:func:`frame_cells`), bilinear; NaN
    outside the square."""
    return cv2.remap(np.asarray(image, np.float32), cells[..., 0], cells[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
