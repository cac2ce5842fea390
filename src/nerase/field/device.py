"""Where a field trains: the device and kernels a config resolves to on this machine (``auto``:
CUDA and the torch field when torch sees a GPU, else the CPU and the numba kernels) and the field
made, or moved, for them."""

from __future__ import annotations

import torch

from nerase.field.config import TrainConfig
from nerase.field.grid import FieldSpec, VoxelField
from nerase.field.torch_field import TorchVoxelField
from nerase.io import InputError


def device_backend(cfg: TrainConfig) -> tuple[str, str]:
    """``(device, backend)`` the config resolves to on this machine (``auto``: CUDA and torch when
    torch sees a GPU, else the CPU and the numba kernels); a clear error for impossible choices."""
    cuda = torch.cuda.is_available()
    if cfg.device == "cuda" and not cuda:
        raise InputError("field device cuda requested but torch sees no CUDA device")
    device = "cuda" if (cfg.device == "cuda" or (cfg.device == "auto" and cuda)) else "cpu"
    backend = cfg.backend if cfg.backend != "auto" else ("torch" if device == "cuda" else "numba")
    if backend not in ("numba", "torch"):
        raise ValueError(f"backend must be auto, numba or torch, got {cfg.backend!r}")
    if backend == "numba" and device != "cpu":
        raise InputError("the numba backend runs on the CPU only; use backend torch for CUDA")
    return device, backend


def make_field(spec: FieldSpec, cfg: TrainConfig):
    """The field implementation for the configured device: numba kernels on CPU, torch on CUDA."""
    device, backend = device_backend(cfg)
    if backend == "numba":
        return VoxelField.create(spec, threads=cfg.threads)
    return TorchVoxelField(spec, device=device)


def field_on_device(fld, cfg: TrainConfig):
    """``fld`` (either backend, e.g. as a checkpoint loads it) as the implementation ``cfg`` trains
    with: the same parameters and occupancy, moved where they need to be."""
    device, backend = device_backend(cfg)
    if backend == "numba":
        return fld if isinstance(fld, VoxelField) else VoxelField.from_state(fld.state(), threads=cfg.threads)
    if isinstance(fld, TorchVoxelField) and fld.device.type == device:
        return fld
    return TorchVoxelField.from_state(fld.state(), device=device)
