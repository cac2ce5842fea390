"""Step ``mesh``: the stage-one field's coloured surface (:mod:`nerase.edit.mesh`), in the capture's
world units, as files MeshLab, Blender or Open3D open.

Writes into one folder (whole or not at all):

* ``mesh.ply``: the cleaned triangle mesh with per-vertex colours (the field's diffuse colour);
* ``points.ply``: the coloured point cloud of the grid samples at or above the surface level;
* ``mesh.png``: the mesh's coloured vertices seen from the top, the front and the side;
* ``mesh_report.json``: the box, grid, level, face and vertex counts, whether the surface was cut
  by the box, and the seconds it took.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from nerase.edit.mesh import MeshConfig, box_grid, density_at, density_level, diffuse_color, extract_mesh, mesh_box
from nerase.field.grid import load_checkpoint
from nerase.geometry.ply import write_mesh_ply, write_ply
from nerase.io import InputError, atomic_dir, write_json
from nerase.scene import Scene

log = logging.getLogger("nerase.edit")

#: the point cloud is sampled at most this many points along the box's longest edge
POINTS_RESOLUTION = 160


def mesh_scene(scene_dir: str | Path, checkpoint: str | Path, out_dir: str | Path, options: dict | None,
               threads: int | None = None) -> dict:
    """Mesh ``checkpoint``'s field with the config's ``mesh`` ``options``; write ``out_dir``."""
    try:
        cfg = MeshConfig(**(options or {}))
    except (TypeError, ValueError) as exc:
        raise InputError(f"config mesh: {exc}") from None
    scene = Scene(scene_dir)
    fld, _ = load_checkpoint(checkpoint, threads=threads)
    t0 = time.perf_counter()
    try:
        mesh = extract_mesh(fld, cfg)
    except ValueError as exc:
        raise InputError(f"{checkpoint}: {exc}") from None
    pts, cols = occupied_points(fld, cfg, min(cfg.resolution, POINTS_RESOLUTION))
    scale = 1.0 / scene.scale
    verts_w = scene.to_world(mesh.vertices)
    report = {**mesh.info, "points": int(len(pts)), "units": "the capture's world units",
              "world_per_normalized": scale, "spacing_world": mesh.info["spacing"] * scale,
              "seconds_total": time.perf_counter() - t0, "checkpoint": str(checkpoint), "config": asdict(cfg)}
    with atomic_dir(out_dir) as tmp:
        write_mesh_ply(tmp / "mesh.ply", verts_w, mesh.faces, mesh.colors)
        write_ply(tmp / "points.ply", scene.to_world(pts), cols)
        mesh_picture(verts_w, mesh.colors, tmp / "mesh.png")
        write_json(tmp / "mesh_report.json", report)
    log.info("mesh: %d faces, %d vertices, %d points in %.1f s (surface cut by the box: %s)", report["faces"],
             report["vertices"], report["points"], report["seconds_total"], report["touches_border"])
    return report


def occupied_points(fld, cfg: MeshConfig, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """The grid samples of the mesh box whose density reaches the mesh level, with their colours."""
    pts, _, _ = box_grid(*mesh_box(fld, cfg.box), resolution)
    keep = density_at(fld, pts) >= density_level(fld, cfg.opacity)
    pts = pts[keep]
    return pts, diffuse_color(fld, pts)


def mesh_picture(vertices: np.ndarray, colors: np.ndarray, path: Path, max_points: int = 60000) -> None:
    """Top (x-y), front (x-z) and side (y-z) views of the coloured vertices, nearest drawn last."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(0)
    idx = rng.choice(len(vertices), size=min(max_points, len(vertices)), replace=False)
    v, c = vertices[idx], np.clip(colors[idx], 0, 1)
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    for ax, (a, b, depth, name) in zip(axes, ((0, 1, 2, "top (x-y)"), (0, 2, 1, "front (x-z)"), (1, 2, 0, "side (y-z)")),
                                       strict=True):
        order = np.argsort(v[:, depth] if name.startswith("top") else -v[:, depth])
        ax.scatter(v[order, a], v[order, b], c=c[order], s=1.0, linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel("xyz"[a])
        ax.set_ylabel("xyz"[b])
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
