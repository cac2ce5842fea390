"""One object isolated in 3D from the masks of a few views (seed 001, section 3.2), refined by the
seed's optimisation, boxed on its support plane.

1. **Carve.** The grid vertices of the occupancy vote (:func:`nerase.geometry.occupancy.vote_occupancy`)
   over the chosen views only, every view required (``tau`` 1): a vertex survives when it projects
   inside the mask in every view that sees it and is not in front of the surface that view's depth
   shows (depth carving, with the field's rendered depth). Of those, the ones where the field has a
   surface (density at or above the level one march step reaches ``opacity``) are the first
   isolation ``z``: the seed's "imperfect isolation".
2. **Refine** (the seed's optimisation, in perspective rather than along the grid's axes): a soft
   occupancy ``x`` over the field's surface vertices (all of them in the grid, not only the
   carve), initialised at ``z``. Each view's soft silhouette at a pixel is ``1 - prod(1 - x)`` over
   the vertices that project into it; the loss is the binary cross-entropy of the silhouettes
   against the masks plus ``beta`` times the mean squared distance to ``z`` (the seed's prior
   that keeps the result from stretching into the masks' cones). Adam, ``steps`` steps. Vertices
   with ``x >= 0.5`` are the isolation.
3. **Box.** The oriented box standing on the support plane around the isolated vertices
   (:func:`nerase.geometry.box.fit_box`, half a voxel of margin, as the removal geometry's).

A view whose mask is empty or missing is an error naming the frame (the object must be seen in every
chosen view), as is a carve that keeps nothing.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import torch

from nerase.camera import NEAR, project_points
from nerase.edit.mesh import density_at, density_level
from nerase.geometry.box import Box, fit_box
from nerase.geometry.occupancy import OccupancyGrid, vote_occupancy
from nerase.geometry.plane import PlaneFit
from nerase.io import InputError
from nerase.scene import Scene

log = logging.getLogger("nerase.edit")


@dataclass(frozen=True)
class IsolateConfig:
    """Isolation's constants (config ``isolate``)."""

    views: int = 3  # masked views the object is isolated from (the seed: a few clear views)
    beta: float = 0.5  # weight of the prior towards the carve
    steps: int = 200  # optimisation steps
    lr: float = 0.1  # Adam's rate on the occupancy logits
    opacity: float = 0.5  # the field's surface level (one march step's opacity; measured at 0.5, module docstring)

    def __post_init__(self) -> None:
        if self.views < 1 or self.steps < 0:
            raise ValueError(f"isolate views must be >= 1 and steps >= 0, got {self.views}, {self.steps}")
        if not (self.beta >= 0 and self.lr > 0 and 0 < self.opacity < 1):
            raise ValueError(f"isolate beta must be >= 0, lr > 0 and opacity in (0, 1), got {self.beta}, {self.lr}, "
                             f"{self.opacity}")


def pick_views(scene: Scene, masks: dict[int, np.ndarray], n: int) -> list[int]:
    """``n`` training frames with a non-empty mask, spread evenly over those frames."""
    have = [i for i in scene.indices("train") if i in masks and np.asarray(masks[i]).any()]
    if not have:
        raise InputError(f"{scene.root}: no training frame has a non-empty mask of the object")
    n = min(n, len(have))
    return [have[int(k * len(have) / n)] for k in range(n)]


@dataclass
class Isolation:
    points: np.ndarray  # (N, 3) isolated vertices, normalized scene
    carved: np.ndarray  # (M, 3) the carve's (z) vertices
    box: Box  # normalized scene
    grid: OccupancyGrid
    info: dict


def isolate(fld, scene: Scene, masks: dict[int, np.ndarray], views: list[int], plane: PlaneFit, depth_fn,
            cfg: IsolateConfig = IsolateConfig()) -> Isolation:
    """Isolate the object ``masks`` show in ``views`` (module docstring). ``depth_fn(i)``: view i's
    normalized z-depth (the field's render; 0 = none)."""
    t0 = time.perf_counter()
    for i in views:
        m = masks.get(i)
        if m is None or not np.asarray(m).any():
            raise InputError(f"frame {scene.frames[i].name}: the object's mask is empty or missing; isolation needs "
                             "the object seen in every chosen view")
    sel = [masks.get(i) if i in views else None for i in range(len(scene))]
    grid = vote_occupancy(scene, sel, frames=views, tau=1.0, min_views=min(2, len(views)), min_view_fraction=0.0,
                          depth=depth_fn)
    level = density_level(fld, cfg.opacity)
    surface = density_at(fld, grid.points) >= level
    z = grid.occupied & surface
    if not z.any():
        raise InputError(f"{scene.root}: the carve of views {[scene.frames[i].name for i in views]} keeps no surface "
                         "of the field (masks that miss the object, or a field with no surface there)")
    cand = np.flatnonzero(surface)
    x = refine(grid.points[cand], z[cand].astype(np.float64), scene, masks, views, cfg)
    keep = cand[x >= 0.5]
    if not len(keep):
        raise InputError(f"{scene.root}: the refinement kept no vertex (beta {cfg.beta} too small?)")
    pts = grid.points[keep]
    box = fit_box(pts, plane, margin=0.5 * grid.voxel, oriented=True)
    info = {"views": [scene.frames[i].name for i in views], "voxel": grid.voxel, "grid": list(grid.resolution),
            "carved": int(z.sum()), "candidates": int(len(cand)), "isolated": int(len(keep)),
            "added": int((~z[keep]).sum()), "removed": int(z.sum() - z[keep].sum()),
            "seconds": time.perf_counter() - t0}
    log.info("isolation from %d views: carve %d vertices, refined %d (%d added, %d removed) in %.1f s", len(views),
             info["carved"], info["isolated"], info["added"], info["removed"], info["seconds"])
    return Isolation(pts, grid.points[z], box, grid, info)


def refine(points: np.ndarray, z: np.ndarray, scene: Scene, masks: dict[int, np.ndarray], views: list[int],
           cfg: IsolateConfig) -> np.ndarray:
    """The seed's optimisation over soft occupancies of ``points`` (module docstring); returns x."""
    if cfg.steps == 0 or not len(points):
        return z.copy()
    projections = []
    for i in views:
        fr = scene.frames[i]
        uv, zc = project_points(points, fr.K, fr.c2w)
        u, v = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
        ok = (zc > NEAR) & (u >= 0) & (u < fr.width) & (v >= 0) & (v < fr.height)
        pix = v[ok] * fr.width + u[ok]
        uniq, inverse = np.unique(pix, return_inverse=True)
        target = np.asarray(masks[i]).reshape(-1)[uniq] > 0
        projections.append((torch.from_numpy(np.flatnonzero(ok)), torch.from_numpy(inverse),
                            torch.from_numpy(target.astype(np.float32)), len(uniq)))
    zt = torch.from_numpy(z.astype(np.float32))
    logits = torch.logit(zt.clamp(0.05, 0.95)).clone().requires_grad_(True)
    opt = torch.optim.Adam([logits], lr=cfg.lr)
    eps = 1e-6
    for _ in range(cfg.steps):
        opt.zero_grad()
        x = torch.sigmoid(logits)
        loss = cfg.beta * torch.mean((x - zt) ** 2)
        for idx, inv, target, n in projections:
            log_empty = torch.zeros(n).index_add(0, inv, torch.log1p(-x[idx] + eps))
            sil = (1.0 - torch.exp(log_empty)).clamp(eps, 1 - eps)
            loss = loss + torch.nn.functional.binary_cross_entropy(sil, target) / len(projections)
        loss.backward()
        opt.step()
    out = torch.sigmoid(logits).detach().numpy().astype(np.float64)
    if not np.isfinite(out).all():
        raise FloatingPointError("the isolation's optimisation gave NaN occupancies")
    return out


def box_in_normalized(box: dict, normalized_from_world: np.ndarray) -> Box:
    """A world box record (``center``, ``axes`` rows, ``half_extents``; the simulator's truth) in the
    normalized scene (the normalization scales uniformly and does not rotate)."""
    m = np.asarray(normalized_from_world, np.float64)
    s = float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
    c = m[:3, :3] @ np.asarray(box["center"], np.float64) + m[:3, 3]
    return Box(c, np.asarray(box["axes"], np.float64), s * np.asarray(box["half_extents"], np.float64))

