"""A coloured triangle mesh of a trained field: marching cubes over its density (seed 001, section
3.1), vertex colours from the field, clean-up with pymeshlab.

* **Where.** A box in the normalized scene (by default the field's content cube, the part of the
  grid that is not contracted, clipped to the normalization's [-1, 1]^3), sampled at
  ``resolution`` points along its longest edge (the others in proportion).
* **The level.** The density is read as the kernels read it (the raw channel trilinear, then
  ``softplus(raw + shift)``); the surface is where one march step of the field would reach
  ``opacity`` (0.1: ``sigma = -ln 0.9 / step``), so the threshold does not depend on the grid's
  resolution or the scene's scale. Marching cubes (scikit-image, Lewiner) runs on ``log(sigma)``,
  whose level set is the same surface but whose interpolation is better behaved across the steep
  density edges a trained field has.
* **Colour.** Each vertex gets the view-independent part of the field's colour there (the
  spherical harmonics' constant term through the sigmoid): the diffuse colour, what MeshLab or
  Blender show.
* **Clean-up** (pymeshlab): duplicate vertices merged, null and duplicate faces removed,
  connected components with fewer than ``min_component`` of the faces dropped (floaters), and,
  with ``target_faces``, quadric edge-collapse decimation.
* **Units.** The mesh is returned in the normalized scene (the mesh step writes it in the
  capture's world units, metres for the simulator).

An empty field (no density above the level in the box) is a clear error, never an empty file; a
surface that touches the box's border is closed there by padding the box with empty space and
reported (``touches_border``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import map_coordinates

from nerase.field.grid import VoxelField, contract_points, grid_index
from nerase.field.kernels import SH_C0

log = logging.getLogger("nerase.edit")


@dataclass(frozen=True)
class MeshConfig:
    """Mesh extraction's constants (config ``mesh``)."""

    resolution: int = 192  # samples along the box's longest edge
    #: the surface: where one march step of the field reaches this opacity. A trained field's surfaces
    #: are soft (several steps thick): measured on the demo and the multi-object scene (Chamfer mean
    #: of accuracy and completeness against the truth, cm): 0.5 7.1 / 19.3 (holes), 0.2 4.1 / 13.9,
    #: 0.1 5.6 / 8.8, 0.05 6.4 / 10.5 (benchmarks/edit_tables.py)
    opacity: float = 0.1
    min_component: float = 0.01  # components with fewer than this share of the faces are dropped
    target_faces: int = 0  # decimate to about this many faces (0: no decimation)
    box: str = "content"  # content: the field's content cube within [-1, 1]^3; scene: [-1, 1]^3

    def __post_init__(self) -> None:
        if self.resolution < 8:
            raise ValueError(f"mesh resolution must be >= 8, got {self.resolution}")
        if not 0.0 < self.opacity < 1.0:
            raise ValueError(f"mesh opacity must be in (0, 1), got {self.opacity!r}")
        if not 0.0 <= self.min_component < 1.0 or self.target_faces < 0:
            raise ValueError(f"mesh min_component must be in [0, 1) and target_faces >= 0, got "
                             f"{self.min_component!r}, {self.target_faces!r}")
        if self.box not in ("content", "scene"):
            raise ValueError(f"mesh box must be content or scene, got {self.box!r}")


def _grid_coords(fld: VoxelField, points: np.ndarray) -> np.ndarray:
    """Vertex-grid coordinates (3, N) of normalized points (contracted as the kernels do)."""
    spec = fld.spec
    g = (np.asarray(points, np.float64) - spec.origin) / spec.half
    return grid_index(contract_points(g), fld.n).T


def field_channels(fld: VoxelField, points: np.ndarray, channels: list[int]) -> np.ndarray:
    """The field's raw ``channels`` at normalized ``points`` (N, 3), trilinear: (N, len(channels))."""
    n, c = fld.n, fld.spec.channels
    grid = fld.params.reshape(n, n, n, c)
    coords = _grid_coords(fld, points)
    return np.stack([map_coordinates(grid[..., k], coords, order=1, mode="nearest") for k in channels], axis=1)


def density_at(fld: VoxelField, points: np.ndarray) -> np.ndarray:
    """sigma (per grid unit, as the kernels march) at normalized ``points`` (N, 3)."""
    raw = field_channels(fld, points, [0])[:, 0] + fld.spec.density_shift
    return np.logaddexp(0.0, raw)  # softplus, stable for large |raw|


def diffuse_color(fld: VoxelField, points: np.ndarray) -> np.ndarray:
    """The view-independent colour (N, 3) in [0, 1]: the SH constant term through the sigmoid."""
    b = fld.nb_basis
    dc = field_channels(fld, points, [1 + k * b for k in range(3)])
    return 1.0 / (1.0 + np.exp(-SH_C0 * dc))


def density_level(fld: VoxelField, opacity: float) -> float:
    """The density at which one march step reaches ``opacity``."""
    return -math.log1p(-opacity) / fld.step


def mesh_box(fld: VoxelField, choice: str) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners of the meshed box in the normalized scene."""
    if choice == "scene":
        return np.full(3, -1.0), np.full(3, 1.0)
    o, h = fld.spec.origin, fld.spec.half
    lo, hi = np.maximum(o - h, -1.0), np.minimum(o + h, 1.0)
    if np.any(hi <= lo):
        raise ValueError(f"the field's content cube (centre {o.tolist()}, half edge {h}) lies outside [-1, 1]^3")
    return lo, hi


@dataclass
class Mesh:
    vertices: np.ndarray  # (V, 3) float64, normalized scene
    faces: np.ndarray  # (F, 3) int
    colors: np.ndarray  # (V, 3) float in [0, 1]
    info: dict


def box_grid(lo: np.ndarray, hi: np.ndarray, resolution: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The regular sample grid of the box ``lo`` .. ``hi``: ``resolution`` samples along its longest
    edge, the same spacing on the others. Returns (points [N, 3] in x-major order, shape, spacing)."""
    spacing = float((hi - lo).max()) / (resolution - 1)
    shape = np.maximum(np.round((hi - lo) / spacing).astype(int) + 1, 2)
    axes = [lo[k] + spacing * np.arange(shape[k]) for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1), shape, spacing


def extract_mesh(fld: VoxelField, cfg: MeshConfig = MeshConfig(), box: tuple | None = None) -> Mesh:
    """The cleaned, coloured mesh of ``fld``'s surface (module docstring); ``box`` (lo, hi) overrides
    ``cfg.box``."""
    from skimage.measure import marching_cubes

    t0 = time.perf_counter()
    lo, hi = (np.asarray(b, np.float64) for b in box) if box is not None else mesh_box(fld, cfg.box)
    if np.any(hi <= lo):
        raise ValueError(f"mesh box must have lo < hi, got {lo.tolist()} and {hi.tolist()}")
    pts, shape, spacing = box_grid(lo, hi, cfg.resolution)
    sigma = density_at(fld, pts).reshape(tuple(shape))
    level = density_level(fld, cfg.opacity)
    if not np.isfinite(sigma).all():
        raise ValueError("the field's density has NaN or inf values in the mesh box")
    inside = sigma >= level
    if not inside.any():
        raise ValueError(f"no surface: the field's density stays below the mesh level {level:.4g} (opacity "
                         f"{cfg.opacity} per march step; max {float(sigma.max()):.4g}) everywhere in the box "
                         f"{lo.round(3).tolist()} .. {hi.round(3).tolist()}")
    touches = bool(inside[0].any() or inside[-1].any() or inside[:, 0].any() or inside[:, -1].any()
                   or inside[:, :, 0].any() or inside[:, :, -1].any())
    # log density, padded with empty space so a surface cut by the box is closed on its border
    logd = np.pad(np.log(np.maximum(sigma, 1e-12)), 1, constant_values=math.log(1e-12))
    verts, faces, _, _ = marching_cubes(logd, level=math.log(level), spacing=(spacing,) * 3)
    # the padding's offset; a cap closing the surface at the border lands a hair past it: onto it
    verts = np.clip(verts + lo - spacing, lo, lo + (shape - 1) * spacing)
    raw_faces = len(faces)
    verts, faces = _clean(verts, faces, cfg)
    if not len(faces):
        raise ValueError("no surface left after the clean-up (every component was below min_component)")
    colors = diffuse_color(fld, verts)
    info = {"box": [lo.tolist(), hi.tolist()], "grid": shape.tolist(), "spacing": spacing, "level": level,
            "opacity": cfg.opacity, "touches_border": touches, "faces_marching_cubes": raw_faces,
            "faces": int(len(faces)), "vertices": int(len(verts)), "seconds": time.perf_counter() - t0}
    if touches:
        log.warning("the surface touches the mesh box's border (closed there): %s .. %s", lo.round(3), hi.round(3))
    return Mesh(verts, faces, colors, info)


def _clean(verts: np.ndarray, faces: np.ndarray, cfg: MeshConfig) -> tuple[np.ndarray, np.ndarray]:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(verts, np.float64),
                               face_matrix=np.ascontiguousarray(faces, np.int32)))
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_null_faces()
    ms.meshing_remove_duplicate_faces()
    if cfg.min_component > 0:
        ms.meshing_remove_connected_component_by_face_number(
            mincomponentsize=max(1, int(cfg.min_component * ms.current_mesh().face_number())))
    ms.meshing_remove_unreferenced_vertices()
    if cfg.target_faces and ms.current_mesh().face_number() > cfg.target_faces:
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=cfg.target_faces, preservenormal=True)
        ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` points spread uniformly by area over a triangle mesh."""
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not len(tri) or area.sum() <= 0:
        raise ValueError("surface_samples: the mesh has no area")
    pick = rng.choice(len(tri), size=count, p=area / area.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[pick]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])


def chamfer(a: np.ndarray, b: np.ndarray) -> dict:
    """Nearest-neighbour distances both ways between point sets ``a`` (say, the mesh's samples)
    and ``b`` (the truth): mean and 95th percentile of each direction and their mean."""
    from scipy.spatial import cKDTree

    ab = cKDTree(b).query(a)[0]
    ba = cKDTree(a).query(b)[0]
    return {"accuracy_mean": float(ab.mean()), "accuracy_p95": float(np.percentile(ab, 95)),
            "completeness_mean": float(ba.mean()), "completeness_p95": float(np.percentile(ba, 95)),
            "chamfer_mean": float(0.5 * (ab.mean() + ba.mean())),
            "chamfer_p95": float(0.5 * (np.percentile(ab, 95) + np.percentile(ba, 95)))}
