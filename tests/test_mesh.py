"""Meshes from the field: marching cubes at the field's own opacity level, vertex colours, the
clean-up, PLY files MeshLab / Open3D read, and the hard cases (an empty field, a surface cut by
the box's border)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nerase.edit.mesh import (
    MeshConfig,
    chamfer,
    density_at,
    density_level,
    extract_mesh,
    surface_samples,
)
from nerase.field.grid import FieldSpec, VoxelField
from nerase.field.kernels import SH_C0
from nerase.geometry.ply import write_mesh_ply

N = 65


def ball_field(radius: float = 0.5, centre=(0.0, 0.0, 0.0), colour=(0.8, 0.3, 0.1), floater: bool = False) -> VoxelField:
    """Solid ball of the given radius (normalized units) in a 65^3 grid, SH degree 0."""
    f = VoxelField.create(FieldSpec(resolution=N, sh_degree=0, density_shift=0.0), threads=2)
    g = f.params.reshape(N, N, N, f.spec.channels)
    xs = np.linspace(-2, 2, N)  # vertex coordinates (contracted; the unit cube is uncontracted)
    X, Y, Z = np.meshgrid(xs, xs, xs, indexing="ij")
    inside = (X - centre[0]) ** 2 + (Y - centre[1]) ** 2 + (Z - centre[2]) ** 2 < radius**2
    if floater:
        inside |= (np.abs(X - 0.8) < 0.04) & (np.abs(Y - 0.8) < 0.04) & (np.abs(Z - 0.8) < 0.04)
    g[..., 0] = np.where(inside, 40.0, -40.0)
    logit = np.log(np.asarray(colour) / (1 - np.asarray(colour))) / SH_C0
    g[..., 1:] = logit
    return f


def test_a_ball_gives_a_closed_coloured_sphere() -> None:
    f = ball_field()
    m = extract_mesh(f, MeshConfig(resolution=64, box="scene"))
    r = np.linalg.norm(m.vertices, axis=1)
    # the grid's vertices are 1/16 apart: the surface within a voxel of the true radius
    assert abs(np.median(r) - 0.5) < 0.03 and r.min() > 0.5 - 0.07 and r.max() < 0.5 + 0.07, (r.min(), r.max())
    np.testing.assert_allclose(m.colors, np.tile([0.8, 0.3, 0.1], (len(m.colors), 1)), atol=1e-6)
    assert not m.info["touches_border"] and m.info["faces"] > 1000
    # closed: every edge shared by exactly two faces
    e = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all()
    # its area close to the sphere's (4 pi r^2), and its surface samples on the sphere
    tri = m.vertices[m.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert abs(area / (4 * np.pi * 0.25) - 1) < 0.1, area
    pts = surface_samples(m.vertices, m.faces, 2000, np.random.default_rng(0))
    assert abs(np.linalg.norm(pts, axis=1).mean() - 0.5) < 0.03


def test_the_level_is_one_march_step_at_the_opacity() -> None:
    f = ball_field()
    level = density_level(f, 0.5)
    assert math.isclose(1 - math.exp(-level * f.step), 0.5, rel_tol=1e-12)
    assert density_at(f, np.zeros((1, 3)))[0] > 39 and density_at(f, np.full((1, 3), 0.9))[0] < 1e-12
    # far points are contracted as the kernels do: finite, the empty outer shell
    assert np.isfinite(density_at(f, np.array([[1e6, -3e5, 2.0]]))).all()


def test_floaters_are_dropped_and_decimation_keeps_the_shape() -> None:
    f = ball_field(floater=True)
    kept = extract_mesh(f, MeshConfig(resolution=64, box="scene", min_component=0.0))
    clean = extract_mesh(f, MeshConfig(resolution=64, box="scene", min_component=0.05))
    assert np.linalg.norm(kept.vertices, axis=1).max() > 1.0  # the floater near (0.8, 0.8, 0.8)
    assert np.linalg.norm(clean.vertices, axis=1).max() < 0.6
    small = extract_mesh(f, MeshConfig(resolution=64, box="scene", min_component=0.05, target_faces=500))
    assert small.info["faces"] <= 520
    assert abs(np.median(np.linalg.norm(small.vertices, axis=1)) - 0.5) < 0.03


def test_an_empty_field_is_a_clear_error_and_a_cut_surface_is_closed() -> None:
    empty = VoxelField.create(FieldSpec(resolution=33, sh_degree=0, density_shift=-10.0), threads=2)
    with pytest.raises(ValueError, match="no surface"):
        extract_mesh(empty, MeshConfig(resolution=32, box="scene"))
    f = ball_field(radius=0.6, centre=(0.9, 0.0, 0.0))  # sticks out of [-1, 1]^3 at x = 1
    m = extract_mesh(f, MeshConfig(resolution=64, box="scene"))
    assert m.info["touches_border"]
    assert m.vertices[:, 0].max() <= 1.0 + 1e-9  # cut at the box, and closed there:
    e = np.sort(np.concatenate([m.faces[:, [0, 1]], m.faces[:, [1, 2]], m.faces[:, [2, 0]]]), axis=1)
    assert (np.unique(e, axis=0, return_counts=True)[1] == 2).all()
    with pytest.raises(ValueError, match="opacity"):
        MeshConfig(opacity=1.0)


def test_mesh_ply_opens_in_open3d_with_colours(tmp_path: Path) -> None:
    import open3d as o3d

    m = extract_mesh(ball_field(), MeshConfig(resolution=32, box="scene"))
    v = 2.0 * m.vertices + [1.0, 2.0, 3.0]
    write_mesh_ply(tmp_path / "mesh.ply", v, m.faces, m.colors)
    back = o3d.io.read_triangle_mesh(str(tmp_path / "mesh.ply"))
    np.testing.assert_allclose(np.asarray(back.vertices), v)
    np.testing.assert_array_equal(np.asarray(back.triangles), m.faces)
    np.testing.assert_allclose(np.asarray(back.vertex_colors), np.round(m.colors * 255) / 255, atol=1e-6)
    with pytest.raises(ValueError, match="faces"):
        write_mesh_ply(tmp_path / "bad.ply", v, m.faces + len(v), m.colors)


def test_chamfer_of_a_shifted_cloud() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(2000, 3))
    same = chamfer(a, a)
    assert same["chamfer_mean"] == 0.0 and same["accuracy_p95"] == 0.0
    moved = chamfer(a + [0.01, 0, 0], a)
    assert 0.0 < moved["accuracy_mean"] <= 0.01 + 1e-12 and moved["completeness_p95"] <= 0.01 + 1e-12


def test_mesh_config_and_its_schema_agree() -> None:
    from dataclasses import asdict

    import yaml

    schema = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "schemas" / "config.schema.yaml").read_text())
    props = schema["properties"]["mesh"]["properties"]
    assert {k: v["default"] for k, v in props.items()} == asdict(MeshConfig())
