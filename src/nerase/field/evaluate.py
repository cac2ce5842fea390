"""The held-out views scored while a field trains: PSNR and SSIM (:func:`evaluate`), when
(:class:`EvalClock`: at ``eval_at_s`` or every ``eval_every_s`` training seconds) and the
accuracy-versus-time log (:func:`write_curve`)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from nerase.field.config import TrainConfig
from nerase.field.grid import VoxelField
from nerase.field.render import render_view
from nerase.io import atomic_file
from nerase.metrics import psnr, ssim
from nerase.scene import Scene


def evaluate(fld: VoxelField, scene: Scene, indices: list[int], cfg: TrainConfig, boxes=None,
             rig: dict | None = None) -> dict[str, float]:
    """Mean PSNR and SSIM of ``fld``'s renders of the views ``indices`` (their own poses: a
    held-out view has no learned correction of its own; ``boxes`` skipped; ``rig``: the colour
    camera's offset, every frame's, :mod:`nerase.field.rig`) against the photos."""
    ps, ss = [], []
    for i in indices:
        out = render_view(fld, scene, i, cfg.near, cfg.far, boxes, rig=rig)  # held out: no correction learned
        gt = scene.image(i).astype(np.float32) / 255.0
        ps.append(psnr(out["rgb"], gt))
        ss.append(ssim(out["rgb"], gt))
    return {"psnr": float(np.mean(ps)), "ssim": float(np.mean(ss))}


class EvalClock:
    """When the held-out views are next evaluated (training seconds): at the sorted ``eval_at_s``
    times when given (then never again), else every ``eval_every_s``."""

    def __init__(self, cfg: TrainConfig):
        self.every = cfg.eval_every_s
        self.times = sorted(cfg.eval_at_s) if cfg.eval_at_s else None
        self.next = self.times.pop(0) if self.times else cfg.eval_every_s

    def advance(self) -> None:
        if self.times is not None:
            self.next = self.times.pop(0) if self.times else math.inf
        else:
            self.next += self.every


def write_curve(path: str | Path, curve: list[dict]) -> None:
    with atomic_file(path) as fh:
        w = csv.DictWriter(fh, fieldnames=["step", "train_time_s", "psnr", "ssim", "loss"])
        w.writeheader()
        w.writerows(curve)
