"""The voxel radiance field: parameters, rendering, lazy Adam, occupancy, pruning, resampling, checkpoints.

The grid's frame: the field's grid covers the contracted cube [-2, 2]^3 whose identity part, the
unit cube, holds the scene's content (mip-NeRF 360's contraction beyond it). The spec's ``center``
and ``half`` place that unit cube in the normalized scene: a scene point x sits at grid point
(x - center) / half. The default (centre 0, half 1) is the normalization's own cube; a fitted
frame (:func:`content_cube`) spends the grid's voxels on where the content is. Rays come in and
depths go out in scene units; the kernels march in grid units (``half`` scales the distances).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numba as nb
import numpy as np
import torch

from nerase.camera import FAR_T, NEAR_T
from nerase.field import kernels
from nerase.io import InputError, atomic_file

SH_BASIS = {0: 1, 1: 4, 2: 9}


@dataclass
class FieldSpec:
    """Shape and rendering constants of a field (saved in its checkpoint)."""

    resolution: int = 128
    sh_degree: int = 1
    density_shift: float = -4.0
    step_ratio: float = 0.5  # march step in voxels (contracted space)
    occupancy_div: int = 2  # occupancy cells are this many voxels wide
    r_max: float = 64.0  # rays stop where max|x| exceeds this (contracted 2 - 1/r_max)
    t_stop: float = 1e-3  # early termination when transmittance drops below
    tau_min: float = 1e-4  # occupancy: a cell whose optical depth per step can exceed this is kept
    max_samples: int = 2048
    background: list[float] | None = None  # constant colour behind everything (None: black)
    center: list[float] | None = None  # the grid's unit cube in the normalized scene (module docstring)
    half: float = 1.0

    @property
    def channels(self) -> int:
        return 1 + 3 * SH_BASIS[self.sh_degree]

    @property
    def cells(self) -> int:
        """Occupancy cells per axis: ``occupancy_div`` voxels wide."""
        return max(1, (self.resolution - 1) // self.occupancy_div)

    @property
    def origin(self) -> np.ndarray:
        return np.zeros(3) if self.center is None else np.asarray(self.center, np.float64)

    @property
    def voxel(self) -> float:
        """A voxel's edge inside the content cube, in normalized scene units."""
        return 4.0 / (self.resolution - 1) * self.half

    @property
    def step_length(self) -> float:
        """The march step inside the content cube, in normalized scene units."""
        return march_step(self, self.resolution) * self.half

    def reframed(self, resolution: int, center, half: float) -> FieldSpec:
        """The same spec at ``resolution`` vertices per axis in the frame (``center``, ``half``)."""
        return replace(self, resolution=resolution, center=None if center is None else [float(x) for x in center],
                       half=float(half))

    def grid_rays(self, origins, near, far) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ray origins and bounds (scalars or one per ray) in grid units: contiguous float32, the
        bounds one per ray; directions stay as they are (unit vectors)."""
        o = np.asarray(origins, np.float64)
        if self.center is not None or self.half != 1.0:
            o = (o - self.origin) / self.half
        inv = np.float32(1.0 / self.half)
        shape = (len(o),)
        return (np.ascontiguousarray(o, np.float32),
                np.ascontiguousarray(np.broadcast_to(np.asarray(near, np.float32), shape) * inv),
                np.ascontiguousarray(np.broadcast_to(np.asarray(far, np.float32), shape) * inv))


@dataclass
class AdamConfig:
    lr_density: float = 0.2
    lr_color: float = 0.05
    beta1: float = 0.9
    beta2: float = 0.99
    eps: float = 1e-8
    tv_density: float = 0.0
    tv_color: float = 0.0


def default_threads() -> int:
    return max(1, min(nb.config.NUMBA_NUM_THREADS, len(os.sched_getaffinity(0))))


def march_step(spec: FieldSpec, n: int) -> float:
    """The march step in contracted space (the [-2, 2] cube) for ``n`` vertices per axis."""
    return 4.0 / (n - 1) * spec.step_ratio


@dataclass
class VoxelField:
    spec: FieldSpec
    params: np.ndarray = field(repr=False)  # float32 [n^3 * C]
    threads: int = 1

    @classmethod
    def create(cls, spec: FieldSpec, threads: int | None = None) -> VoxelField:
        n, c = spec.resolution, spec.channels
        f = cls(spec=spec, params=np.zeros(n**3 * c, np.float32), threads=threads or default_threads())
        f.occ = np.ones((f.cells,) * 3, np.uint8)
        f.pruned = np.zeros((f.cells,) * 3, bool)
        f.kept = np.zeros((f.cells,) * 3, bool)
        f.reset_optimizer()
        return f

    # ------------------------------------------------------------------ geometry of the grid
    @property
    def n(self) -> int:
        return self.spec.resolution

    @property
    def cells(self) -> int:
        return self.spec.cells

    @property
    def step(self) -> float:
        return march_step(self.spec, self.n)

    @property
    def nb_basis(self) -> int:
        return SH_BASIS[self.spec.sh_degree]

    def _bg(self) -> np.ndarray:
        return np.asarray(self.spec.background or [0.0, 0.0, 0.0], np.float64)

    def _args(self):
        s = self.spec
        return (
            self.params, self.n, s.channels, self.occ, float(s.density_shift), float(self.step), float(s.r_max),
            float(s.t_stop), int(s.max_samples), self.nb_basis, self._bg(),
        )

    # ------------------------------------------------------------------ rendering
    def render(self, origins, dirs, near, far, chunk: int = 1 << 16, distortion: bool = False) -> dict[str, np.ndarray]:
        """Render rays (normalized world, unit directions). Returns rgb, depth (ray distance:
        expected termination distance, sum of weights times t), acc, samples; with ``distortion``
        also each ray's distortion (:func:`~nerase.field.kernels._march_ray`: in the march's own
        distance, grid units) and the sum of w s its gradient needs (``ssum``)."""
        d = np.ascontiguousarray(dirs, np.float32)
        nr = len(d)
        o, near, far = self.spec.grid_rays(origins, near, far)
        outs = {"rgb": [], "depth": [], "acc": [], "samples": [], "distortion": [], "ssum": []}
        for s in range(0, nr, chunk):
            e = min(nr, s + chunk)
            res = kernels.render_forward(o[s:e], d[s:e], near[s:e], far[s:e], *self._args(), self.threads, distortion)
            for k, v in zip(outs, res, strict=True):
                outs[k].append(v)
        if not distortion:
            del outs["distortion"], outs["ssum"]
        out = {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in outs.items()}
        if self.spec.half != 1.0:
            out["depth"] = out["depth"] * np.float32(self.spec.half)
        return out

    def render_for_training(self, origins, dirs, near, far, ray_grad: bool = False,
                            distortion: bool = False) -> dict[str, np.ndarray]:
        """One chunk; ``ray_grad`` (the backward's ray gradients wanted) changes nothing here;
        ``distortion``: the rays' distortion too (for the loss)."""
        return self.render(origins, dirs, near, far, chunk=len(origins), distortion=distortion)

    def backward(self, origins, dirs, near, far, fwd: dict, grad_rgb, grad_depth, grad_acc,
                 ray_grad: bool = False, grad_dist=None) -> np.ndarray | None:
        """Scatter the gradients of the rays' losses; also gathers each occupancy cell's largest
        sample weight for :meth:`prune` (training rays only pass here). With ``ray_grad``, returns
        each ray's [dL/d(origin), dL/d(direction)] ([R, 6], normalized scene units; the sample
        distances held fixed), for learning camera corrections. ``grad_dist`` [R]: dL/d(each ray's
        distortion), from a forward with ``distortion``."""
        h = np.float32(self.spec.half)
        o, near, far = self.spec.grid_rays(origins, near, far)
        rg = np.zeros((len(o) if ray_grad else 0, 6), np.float32)
        if grad_dist is None:
            gd = dist = ssum = np.zeros(0, np.float32)
        elif "distortion" not in fwd:
            raise ValueError("a distortion gradient needs the training render with distortion=True")
        else:
            gd = np.ascontiguousarray(grad_dist, np.float32)
            dist, ssum = fwd["distortion"], fwd["ssum"]
        kernels.render_backward(
            o, np.ascontiguousarray(dirs, np.float32), near, far,
            *self._args(), fwd["rgb"], np.ascontiguousarray(fwd["depth"] / h, np.float32), fwd["acc"],
            np.ascontiguousarray(grad_rgb, np.float32), np.ascontiguousarray(np.asarray(grad_depth) * h, np.float32),
            np.ascontiguousarray(grad_acc, np.float32), self.gbufs, self.touched, self.wmax, rg, dist, ssum, gd,
        )
        if not ray_grad:
            return None
        rg[:, :3] /= h  # the origin's gradient in grid units -> normalized units; the direction's is the same
        return rg

    # ------------------------------------------------------------------ optimisation
    def reset_optimizer(self) -> None:
        size = self.params.size
        self.m1 = np.zeros(size, np.float32)
        self.m2 = np.zeros(size, np.float32)
        self.gbufs = np.zeros((self.threads, size), np.float32)
        self.touched = np.zeros((self.threads, self.n**3), np.uint8)
        self.reset_weights()
        self.opt_step = 0

    def reset_weights(self) -> None:
        """Forget the sample weights gathered for pruning (-1: no training ray sampled the cell)."""
        self.wmax = np.full((self.threads, self.cells**3), -1.0, np.float32)

    def adam(self, cfg: AdamConfig, lr_scale: float = 1.0) -> int:
        self.opt_step += 1
        return kernels.adam_step(
            self.params, self.m1, self.m2, self.gbufs, self.touched, self.n**3, self.spec.channels, self.n,
            cfg.lr_density * lr_scale, cfg.lr_color * lr_scale, cfg.beta1, cfg.beta2, cfg.eps, self.opt_step,
            cfg.tv_density, cfg.tv_color,
        )

    def update_occupancy(self) -> float:
        """Recompute the occupancy bitfield from the densities; return the occupied fraction."""
        s = self.spec
        self.occ = kernels.occupancy_from_grid(
            self.params, self.n, s.channels, float(s.density_shift), self.cells, float(self.step), float(s.r_max),
            float(s.tau_min),
        )
        if self.pruned.any():
            self.occ[self.pruned] = 0
        return float(self.occ.mean())

    def prune(self, min_weight: float) -> int:
        """Empty the cells that training rays sampled since :meth:`reset_weights` but never
        weighted above ``min_weight`` (free space, and what hides behind surfaces from every ray
        that reached it): they stay out of the occupancy until the grid is resampled, and their
        vertices that only empty cells use get a floor density (``kernels.FLOOR_RAW``), so they
        stay empty past it. A cell no training ray sampled is left as it is. Resets the weights
        (each call judges the rays since the last); returns the number of cells newly pruned."""
        w = self.wmax.max(axis=0).reshape((self.cells,) * 3)
        empty = (w >= 0) & (w < min_weight) & ~self.pruned & ~self.kept
        self.reset_weights()
        if not empty.any():
            return 0
        self.pruned |= empty
        self.occ[empty] = 0
        kernels.floor_empty_density(self.params, self.n, self.spec.channels,
                                    np.ascontiguousarray(self.pruned.astype(np.uint8)), float(self.spec.density_shift))
        return int(empty.sum())

    def revive(self, origins, dirs, near: float, far: float, reopen: bool = True, keep: bool = True) -> int:
        """Open the space these rays cross to training (a synthetic view's rays that should gain
        density where the field has none; :func:`ray_cells`). ``keep``: their cells are kept out
        of later prunings (a cell the rays sample with little weight would be pruned, and the view
        could never fill it). ``reopen``: the cells are no longer pruned and are occupied, and the
        raw densities of their vertices below the starting field's (0) are raised to it, so that
        the space an earlier training found empty has a gradient again (without ``keep``, the next
        pruning judges them as any other cell: what the rays have not made dense by then is
        emptied again). Returns the number of cells crossed."""
        cells = ray_cells(self.spec, origins, dirs, near, far)
        if not cells.any():
            return 0
        if keep:
            self.kept |= cells
        if reopen:
            self.pruned &= ~cells
            self.occ[cells] = 1
            raw = self.params.reshape(self.n**3, self.spec.channels)
            verts = cell_vertices(cells, self.n).reshape(-1)
            raw[verts, 0] = np.maximum(raw[verts, 0], 0.0)
        return int(cells.sum())

    def upsample(self, resolution: int) -> None:
        """Trilinearly resample the parameters to ``resolution`` vertices per axis (optimiser reset)."""
        self.refit(resolution, self.spec.center, self.spec.half)

    def refit(self, resolution: int, center, half: float) -> None:
        """Resample the field into another grid frame (``center``, ``half``) at ``resolution``
        vertices per axis (:func:`resample_grid`; optimiser, occupancy and weights reset)."""
        c = self.spec.channels
        g = torch.from_numpy(self.params.reshape(self.n, self.n, self.n, c)).permute(3, 0, 1, 2)[None]
        new = self.spec.reframed(resolution, center, half)
        up = resample_grid(g, self.spec, new)
        self.params = np.ascontiguousarray(up[0].permute(1, 2, 3, 0).numpy().reshape(-1), dtype=np.float32)
        self.spec = new
        self.occ = np.ones((self.cells,) * 3, np.uint8)
        self.pruned = np.zeros((self.cells,) * 3, bool)
        self.kept = np.zeros((self.cells,) * 3, bool)
        self.reset_optimizer()

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        return {"spec": asdict(self.spec), "params": torch.from_numpy(self.params.copy()), "occ": torch.from_numpy(self.occ)}

    @classmethod
    def from_state(cls, state: dict, threads: int | None = None) -> VoxelField:
        spec = FieldSpec(**state["spec"])
        f = cls(spec=spec, params=state["params"].numpy().astype(np.float32).copy(), threads=threads or default_threads())
        f.occ = state["occ"].numpy().astype(np.uint8).copy()
        f.pruned = np.zeros(f.occ.shape, bool)
        f.kept = np.zeros(f.occ.shape, bool)
        f.reset_optimizer()
        return f


def uncontract(xc: torch.Tensor, r_max: float) -> torch.Tensor:
    """The inverse of the L-inf contraction (points of [-2, 2]^3 back to space, radius capped at
    ``r_max``)."""
    rc = xc.abs().amax(-1, keepdim=True).clamp(max=2.0 - 1.0 / r_max)
    r = 1.0 / (2.0 - rc.clamp_min(1.0))
    return torch.where(rc <= 1.0, xc, xc * r / rc.clamp_min(1e-12))


def contract_points(g: np.ndarray) -> np.ndarray:
    """The L-inf contraction of the kernels (``kernels._contract``) on grid-frame points [..., 3]
    (numpy): inside the unit cube unchanged, outside it radius r mapped to 2 - 1 / r."""
    g = np.asarray(g, np.float64)
    r = np.abs(g).max(axis=-1, keepdims=True)
    return np.where(r > 1.0, (2.0 - 1.0 / np.maximum(r, 1.0)) * g / np.maximum(r, 1e-12), g)


def grid_index(gc: np.ndarray, n: int) -> np.ndarray:
    """Contracted grid-frame coordinates (in [-2, 2]) to fractional vertex indices of an n^3 grid."""
    return (np.asarray(gc, np.float64) + 2.0) * (n - 1) / 4.0


def grid_point(idx: np.ndarray, n: int) -> np.ndarray:
    """Vertex indices of an n^3 grid to contracted grid-frame coordinates (the inverse of :func:`grid_index`)."""
    return np.asarray(idx, np.float64) * 4.0 / (n - 1) - 2.0


def ray_cells(spec: FieldSpec, origins, dirs, near: float, far: float, samples: int = 1024,
              chunk: int = 4096) -> np.ndarray:
    """The occupancy cells ([m, m, m] bool, ``m`` = ``spec.cells``) that rays (normalized
    scene, unit directions) cross between ``near`` and ``far``: ``samples`` points per ray spaced
    geometrically (the contraction squeezes far distances, so a fixed share of the distance
    apart), mapped through the grid frame and the contraction as the kernels map them."""
    n = spec.resolution
    m = spec.cells
    out = np.zeros((m, m, m), bool)
    o_all, d_all = np.asarray(origins, np.float64).reshape(-1, 3), np.asarray(dirs, np.float64).reshape(-1, 3)
    if len(o_all) == 0:
        return out
    if not (0 < near < far and np.isfinite(far)):
        raise ValueError(f"ray_cells needs 0 < near < far < inf, got {near!r}, {far!r}")
    t = near * (far / near) ** np.linspace(0.0, 1.0, samples)
    nv = n - 1
    for a in range(0, len(o_all), chunk):
        p = o_all[a:a + chunk, None, :] + d_all[a:a + chunk, None, :] * t[None, :, None]
        g = (p - spec.origin) / spec.half
        g = g[np.abs(g).max(axis=-1) <= spec.r_max]  # the kernels' rays stop past r_max
        vox = np.clip(np.floor(grid_index(contract_points(g), n)).astype(np.int64), 0, nv - 1)
        cell = np.minimum((vox * m) // nv, m - 1)
        out[cell[:, 0], cell[:, 1], cell[:, 2]] = True
    return out


def cell_vertices(cells: np.ndarray, n: int) -> np.ndarray:
    """The vertices ([n, n, n] bool) of the voxels that overlap the marked occupancy ``cells``
    (cells as :func:`nerase.field.kernels.occupancy_from_grid` maps voxels)."""
    m, nv = cells.shape[0], n - 1
    idx = np.minimum((np.arange(nv) * m) // nv, m - 1)
    last = np.minimum(((np.arange(nv) + 1) * m) // nv, m - 1)
    vox = cells[np.ix_(idx, idx, idx)] | cells[np.ix_(last, last, last)]
    verts = np.zeros((n, n, n), bool)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                verts[dx:dx + nv, dy:dy + nv, dz:dz + nv] |= vox
    return verts


def contract(x: torch.Tensor) -> torch.Tensor:
    """The L-inf contraction of the kernels (``kernels._contract``) on a torch tensor [..., 3]."""
    r = x.abs().amax(-1, keepdim=True)
    return torch.where(r <= 1.0, x, (2.0 - 1.0 / r.clamp_min(1.0)) * x / r.clamp_min(1.0))


def resample_grid(vol: torch.Tensor, old: FieldSpec, new: FieldSpec) -> torch.Tensor:
    """A field's vertex grid ``vol`` [1, C, n, n, n] (frame and resolution of ``old``) resampled
    trilinearly into the frame and resolution of ``new``. Densities are rescaled to the new grid
    unit (a length of one new unit is ``new.half / old.half`` old units inside the content cube)."""
    n = new.resolution
    if old.origin.tolist() == new.origin.tolist() and old.half == new.half:
        return torch.nn.functional.interpolate(vol, size=(n,) * 3, mode="trilinear", align_corners=True)
    dev = vol.device
    g = torch.linspace(-2.0, 2.0, n, dtype=torch.float64, device=dev)
    xc = torch.stack(torch.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x = uncontract(xc, new.r_max) * new.half + torch.from_numpy(new.origin).to(dev)  # scene units
    xo = contract((x - torch.from_numpy(old.origin).to(dev)) / old.half)  # the old grid's contracted coordinates
    coords = (xo / 2.0).flip(-1).to(vol.dtype).reshape(1, n, n, n, 3)
    out = torch.nn.functional.grid_sample(vol, coords, mode="bilinear", padding_mode="border", align_corners=True)
    ratio = new.half / old.half
    if ratio != 1.0:  # sigma per new unit = sigma per old unit * ratio, through the softplus
        sigma = (torch.nn.functional.softplus(out[:, :1].double() + old.density_shift) * ratio).clamp_min(1e-30)
        out[:, :1] = (sigma + torch.log(-torch.expm1(-sigma))).to(out.dtype) - new.density_shift  # softplus^-1
    return out


def save_checkpoint(path: str | Path, field_: VoxelField, extra: dict) -> None:
    """One file: the field's spec and parameters plus ``extra`` (config, normalization, appearance)."""
    with atomic_file(path, "wb") as fh:
        torch.save({"field": field_.state(), **extra}, fh)


def load_checkpoint(path: str | Path, threads: int | None = None) -> tuple[VoxelField, dict]:
    """The field saved at ``path`` and the rest of the checkpoint (``train_config``, ...).

    Raises:
        InputError: a missing, truncated or corrupt file, or one that holds no field, named.
    """
    if not Path(path).is_file():
        raise InputError(f"{path}: field checkpoint not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
        field_state = state.pop("field")
        fld = VoxelField.from_state(field_state, threads=threads)
    except Exception as exc:  # torch raises many kinds on a damaged file: each is the same problem here
        raise InputError(f"{path}: not a readable field checkpoint ({type(exc).__name__}: {exc}); it is truncated "
                         "or corrupt: delete it and rerun the step that wrote it") from None
    n, c = fld.n, fld.spec.channels
    if fld.params.size != n**3 * c:
        raise InputError(f"{path}: the field holds {fld.params.size} parameters, its spec {n}^3 x {c}: corrupt")
    return fld, state


def checkpoint_bounds(extra: dict) -> tuple[float, float]:
    """The ray bounds ``(near, far)`` a checkpoint's field was trained with (``extra`` from
    :func:`load_checkpoint`: its ``train_config``), ``NEAR_T``/``FAR_T`` where it holds none."""
    cfg = extra.get("train_config") or {}
    return cfg.get("near", NEAR_T), cfg.get("far", FAR_T)
