"""The voxel radiance field: parameters, rendering, lazy Adam, occupancy, upsampling, checkpoints."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba as nb
import numpy as np
import torch

from nerase.camera import FAR_T, NEAR_T
from nerase.field import kernels
from nerase.io import atomic_file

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

    @property
    def channels(self) -> int:
        return 1 + 3 * SH_BASIS[self.sh_degree]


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
        f.reset_optimizer()
        return f

    # ------------------------------------------------------------------ geometry of the grid
    @property
    def n(self) -> int:
        return self.spec.resolution

    @property
    def cells(self) -> int:
        return max(1, (self.n - 1) // self.spec.occupancy_div)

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
    def render(self, origins, dirs, near, far, chunk: int = 1 << 16) -> dict[str, np.ndarray]:
        """Render rays (normalized world, unit directions). Returns rgb, depth (ray distance:
        expected termination distance, sum of weights times t), acc, samples."""
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(dirs, np.float32)
        nr = len(o)
        near = np.broadcast_to(np.asarray(near, np.float32), (nr,)).copy()
        far = np.broadcast_to(np.asarray(far, np.float32), (nr,)).copy()
        outs = {"rgb": [], "depth": [], "acc": [], "samples": []}
        for s in range(0, nr, chunk):
            e = min(nr, s + chunk)
            rgb, dep, acc, cnt = kernels.render_forward(
                o[s:e], d[s:e], near[s:e], far[s:e], *self._args(), self.threads
            )
            for k, v in zip(outs, (rgb, dep, acc, cnt), strict=True):
                outs[k].append(v)
        return {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in outs.items()}

    def render_for_training(self, origins, dirs, near, far) -> dict[str, np.ndarray]:
        return self.render(origins, dirs, near, far, chunk=len(origins))

    def backward(self, origins, dirs, near, far, fwd: dict, grad_rgb, grad_depth, grad_acc) -> None:
        kernels.render_backward(
            origins, dirs, near, far, *self._args(), fwd["rgb"], fwd["depth"], fwd["acc"],
            np.ascontiguousarray(grad_rgb, np.float32), np.ascontiguousarray(grad_depth, np.float32),
            np.ascontiguousarray(grad_acc, np.float32), self.gbufs, self.touched,
        )

    # ------------------------------------------------------------------ optimisation
    def reset_optimizer(self) -> None:
        size = self.params.size
        self.m1 = np.zeros(size, np.float32)
        self.m2 = np.zeros(size, np.float32)
        self.gbufs = np.zeros((self.threads, size), np.float32)
        self.touched = np.zeros((self.threads, self.n**3), np.uint8)
        self.opt_step = 0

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
        return float(self.occ.mean())

    def upsample(self, resolution: int) -> None:
        """Trilinearly resample the parameters to ``resolution`` vertices per axis (optimiser reset)."""
        c = self.spec.channels
        g = torch.from_numpy(self.params.reshape(self.n, self.n, self.n, c)).permute(3, 0, 1, 2)[None]
        up = torch.nn.functional.interpolate(g, size=(resolution,) * 3, mode="trilinear", align_corners=True)
        self.params = np.ascontiguousarray(up[0].permute(1, 2, 3, 0).numpy().reshape(-1), dtype=np.float32)
        self.spec.resolution = resolution
        self.occ = np.ones((self.cells,) * 3, np.uint8)
        self.reset_optimizer()

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        return {"spec": asdict(self.spec), "params": torch.from_numpy(self.params.copy()), "occ": torch.from_numpy(self.occ)}

    @classmethod
    def from_state(cls, state: dict, threads: int | None = None) -> VoxelField:
        spec = FieldSpec(**state["spec"])
        f = cls(spec=spec, params=state["params"].numpy().astype(np.float32).copy(), threads=threads or default_threads())
        f.occ = state["occ"].numpy().astype(np.uint8).copy()
        f.reset_optimizer()
        return f


def save_checkpoint(path: str | Path, field_: VoxelField, extra: dict) -> None:
    """One file: the field's spec and parameters plus ``extra`` (config, normalization, appearance)."""
    with atomic_file(path, "wb") as fh:
        torch.save({"field": field_.state(), **extra}, fh)


def load_checkpoint(path: str | Path, threads: int | None = None) -> tuple[VoxelField, dict]:
    """The field saved at ``path`` and the rest of the checkpoint (``train_config``, ...)."""
    state = torch.load(path, map_location="cpu", weights_only=False)
    return VoxelField.from_state(state.pop("field"), threads=threads), state


def checkpoint_bounds(extra: dict) -> tuple[float, float]:
    """The ray bounds ``(near, far)`` a checkpoint's field was trained with (``extra`` from
    :func:`load_checkpoint`: its ``train_config``), ``NEAR_T``/``FAR_T`` where it holds none."""
    cfg = extra.get("train_config") or {}
    return cfg.get("near", NEAR_T), cfg.get("far", FAR_T)
