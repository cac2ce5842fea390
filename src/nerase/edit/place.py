"""Edits applied to the field itself: the object's voxels resampled into their new places.

The edited field starts from the removal chain's stage-two field (the object erased: skip box, NSA
inpainting, retraining). Stage two never learned the inside of its skip boxes (every training ray
started past them), so that space is emptied first (:func:`carve_boxes`), down to the support;
then the field renders the object-free scene without skipping anything. Each placement of the
object (:meth:`nerase.placement.Edit.matrices`, in normalized scene coordinates) then pastes the
stage-one field's object there (:func:`paste_object`): every vertex of the base grid inside the
placed box is mapped back into the stage-one field, and where that field holds the object
(one voxel of its density reaching ``opacity``, grown by ``dilate`` vertices) the vertex takes the
stage-one values, the density rescaled to the base grid's unit and the view-dependent colour turned
with the object (its spherical-harmonic coefficients under the placement's rotation or mirror).
A move is so a removal plus an insertion, a removal the stage-two field with its box emptied, a
duplicate the object pasted back in place and once more elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from nerase.edit.mesh import field_channels
from nerase.field.grid import VoxelField, grid_index, grid_point
from nerase.field.kernels import FLOOR_RAW
from nerase.field.torch_field import sh_basis
from nerase.geometry.box import box_corners, points_in_box
from nerase.geometry.plane import PlaneFit
from nerase.io import InputError
from nerase.rays import Box


@dataclass
class EditConfig:
    """Config ``edit``: how the object's voxels are chosen and pasted."""

    opacity: float = 0.02  # a vertex is the object's where one base voxel of its density reaches this
    dilate: int = 1  # vertices the object's set is grown by (its soft edge)
    pad: float = 1.0  # the object's box grown on every side by this many stage-one voxels
    floor: float = 0.5  # stage-one voxels above the plane left out of the object (the support stays)

    def __post_init__(self) -> None:
        if not 0.0 < self.opacity < 1.0:
            raise ValueError(f"edit opacity must be in (0, 1), got {self.opacity!r}")
        if self.dilate < 0 or self.pad < 0 or self.floor < 0:
            raise ValueError(f"edit dilate, pad and floor must be >= 0, got {self.dilate!r}, {self.pad!r}, "
                             f"{self.floor!r}")


def copy_field(fld: VoxelField) -> VoxelField:
    """A field with its own copy of ``fld``'s parameters and occupancy."""
    out = VoxelField(spec=fld.spec, params=fld.params.copy(), threads=fld.threads)
    out.occ = fld.occ.copy()
    out.pruned = np.zeros(out.occ.shape, bool)
    out.reset_optimizer()
    return out


def box_vertices(fld: VoxelField, box: Box, margin: int, what: str, clip: bool = False) -> tuple[tuple[slice, ...], np.ndarray]:
    """The block of ``fld``'s vertices around ``box`` (normalized) grown by ``margin`` vertices,
    within the field's content cube (where the grid is uniform): its index slices and the
    vertices' normalized positions (nx, ny, nz, 3). A box reaching out of the cube is an error
    naming ``what``, or with ``clip`` cut to the cube."""
    spec, n = fld.spec, fld.n
    g = (box_corners(box) - spec.origin) / spec.half
    if np.abs(g).max() > 1.0 and not clip:
        raise InputError(f"{what} leaves the field's content cube (the uniform part of its grid): its "
                         f"corners reach {np.abs(g).max():.2f} of the cube's half width; an edit must keep the "
                         "object inside the scene's content")
    idx = grid_index(np.clip(g, -1.0, 1.0), n)
    first, last = int(np.ceil((n - 1) / 4)), int(np.floor(3 * (n - 1) / 4))  # the content cube's vertices
    lo = np.clip(np.floor(idx.min(0)).astype(int) - margin, first, last)
    hi = np.clip(np.ceil(idx.max(0)).astype(int) + margin, first, last)
    axes = [np.arange(lo[a], hi[a] + 1) for a in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).astype(np.float64)
    pos = spec.origin + spec.half * grid_point(grid, n)
    return tuple(slice(lo[a], hi[a] + 1) for a in range(3)), pos


def carve_boxes(fld: VoxelField, boxes: list[Box], plane: PlaneFit) -> int:
    """Empty ``fld`` inside ``boxes`` (normalized) above ``plane`` + half a voxel: the space a
    stage-two field never learned (its rays skipped it). Returns the number of vertices emptied."""
    n, c = fld.n, fld.spec.channels
    grid = fld.params.reshape(n, n, n, c)
    count = 0
    for k, box in enumerate(boxes):
        sl, pos = box_vertices(fld, box, 1, f"skip box {k}", clip=True)  # outside the cube: what the grid holds
        flat = pos.reshape(-1, 3)
        inside = (points_in_box(flat, box, 0.5 * fld.spec.voxel)
                  & (plane.signed_distance(flat) > 0.5 * fld.spec.voxel)).reshape(pos.shape[:3])
        block = grid[sl]
        block[inside, 0] = FLOOR_RAW
        count += int(inside.sum())
    return count


def sh_transform(linear: np.ndarray, nb_basis: int, samples: int = 256) -> np.ndarray:
    """The matrix X (nb x nb) taking one colour channel's SH coefficients of an object to those of
    the object moved by the orthogonal ``linear`` (a rotation or a mirror): the moved object seen
    along d looks as the original along ``linear.T @ d``. Fitted on ``samples`` directions (each
    band is closed under orthogonal maps, so the fit is exact)."""
    if nb_basis == 1:
        return np.ones((1, 1))
    rng = np.random.default_rng(0)
    d = rng.normal(size=(samples, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    b = sh_basis(torch.from_numpy(d), nb_basis).numpy()
    bs = sh_basis(torch.from_numpy(d @ np.asarray(linear, np.float64)), nb_basis).numpy()
    x, *_ = np.linalg.lstsq(b, bs, rcond=None)
    return x


def _softplus_inv(s: np.ndarray) -> np.ndarray:
    s = np.maximum(s, 1e-30)
    return s + np.log(-np.expm1(-s))


def paste_object(fld: VoxelField, source: VoxelField, box: Box, plane: PlaneFit, placement: np.ndarray,
                 cfg: EditConfig, what: str = "the placed object") -> dict:
    """Paste ``source``'s object (inside ``box``, above ``plane``; normalized) into ``fld`` at
    ``placement`` (4x4, normalized, ``target = M @ source``), in place. Returns counts."""
    m = np.asarray(placement, np.float64)
    lin = m[:3, :3]
    if np.abs(lin @ lin.T - np.eye(3)).max() > 1e-6:
        raise ValueError("paste_object: the placement must be rigid (a rotation or a mirror and a shift)")
    pad = cfg.pad * source.spec.voxel
    grown = Box(np.asarray(box.center), np.asarray(box.axes), np.asarray(box.half_extents) + pad)
    target = Box(lin @ grown.center + m[:3, 3], grown.axes @ lin.T, grown.half_extents)
    sl, pos = box_vertices(fld, target, cfg.dilate + 1, what)
    shape = pos.shape[:3]
    q = (pos.reshape(-1, 3) - m[:3, 3]) @ lin  # back into the source: lin^-1 = lin^T
    keep = points_in_box(q, grown) & (plane.signed_distance(q) > cfg.floor * source.spec.voxel)
    if not keep.any():
        raise InputError(f"{what}: the isolated box holds no vertex above the support plane: nothing to paste")
    vals = np.zeros((len(q), source.spec.channels), np.float64)
    vals[keep] = field_channels(source, q[keep], list(range(source.spec.channels)))
    # density: per source grid unit -> per normalized unit -> per base grid unit
    sigma_n = np.logaddexp(0.0, vals[:, 0] + source.spec.density_shift) / source.spec.half
    alpha = 1.0 - np.exp(-sigma_n * fld.spec.voxel)
    obj = (keep & (alpha >= cfg.opacity)).reshape(shape)
    if cfg.dilate:
        from scipy.ndimage import binary_dilation

        obj = binary_dilation(obj, iterations=cfg.dilate) & keep.reshape(shape)
    if fld.spec.half == source.spec.half and fld.spec.density_shift == source.spec.density_shift:
        raw = vals[:, 0]
    else:
        raw = _softplus_inv(sigma_n * fld.spec.half) - fld.spec.density_shift
    nb_s, nb_t = source.nb_basis, fld.nb_basis
    x = sh_transform(lin, nb_s)
    out = np.zeros((len(q), fld.spec.channels), np.float64)
    out[:, 0] = raw
    for ch in range(3):
        coef = vals[:, 1 + ch * nb_s: 1 + (ch + 1) * nb_s] @ x.T
        k = min(nb_s, nb_t)
        out[:, 1 + ch * nb_t: 1 + ch * nb_t + k] = coef[:, :k]
    if not obj.any():
        raise InputError(f"{what}: no voxel of the stage-one field inside the isolated box reaches the object's "
                         f"opacity {cfg.opacity} (edit.opacity): nothing to paste")
    n, c = fld.n, fld.spec.channels
    block = fld.params.reshape(n, n, n, c)[sl]
    block[obj] = out.reshape(*shape, c)[obj].astype(np.float32)
    return {"vertices": int(keep.sum()), "object_vertices": int(obj.sum())}


def apply_edit(base: VoxelField, source: VoxelField, box: Box, plane: PlaneFit, placements: list[np.ndarray],
               skip_boxes: list[Box], cfg: EditConfig, name: str = "edit") -> tuple[VoxelField, dict]:
    """The edited field: ``base`` (stage two, object erased) with its ``skip_boxes`` emptied and
    ``source``'s (stage one) object pasted at every placement (normalized 4x4 maps). The occupancy
    is recomputed from the new densities."""
    fld = copy_field(base)
    info = {"carved_vertices": carve_boxes(fld, skip_boxes, plane), "pasted": []}
    for j, m in enumerate(placements):
        info["pasted"].append(paste_object(fld, source, box, plane, m, cfg, f"edit {name}: placement {j}"))
    info["occupied"] = fld.update_occupancy()
    return fld, info
