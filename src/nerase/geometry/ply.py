"""Point clouds as binary little-endian PLY files: written (optionally coloured) and read back."""

from __future__ import annotations

import os

import numpy as np

from nerase.io import atomic_file


def _vertex_records(points: np.ndarray, colors: np.ndarray | None, what: str) -> tuple[np.ndarray, list[str]]:
    """The vertex element of a PLY: its records (double x y z, optional uchar red green blue) and
    header lines. ``colors``: (N, 3) uint8, or floats in [0, 1]."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what}: points must be finite")
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    header = [f"element vertex {len(p)}", "property double x", "property double y", "property double z"]
    c = None
    if colors is not None:
        c = np.asarray(colors)
        if c.shape != p.shape:
            raise ValueError(f"{what}: colors must be (N, 3) like the points, got {c.shape}")
        if np.issubdtype(c.dtype, np.floating):
            c = np.round(np.clip(c, 0.0, 1.0) * 255.0)
        c = c.astype(np.uint8)
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    rec = np.empty(len(p), dtype=fields)
    for k, name in enumerate("xyz"):
        rec[name] = p[:, k]
    if c is not None:
        for k, name in enumerate(("red", "green", "blue")):
            rec[name] = c[:, k]
    return rec, header


def write_ply(path: str | os.PathLike, points: np.ndarray, colors: np.ndarray | None = None) -> None:
    """Write a binary little-endian PLY point cloud (double x y z, optional uchar red green blue).

    ``colors`` are (N, 3) uint8, or floats in [0, 1]. Written atomically; Open3D reads it.
    """
    rec, header = _vertex_records(points, colors, "write_ply")
    with atomic_file(path, "wb") as fh:
        fh.write(("\n".join(["ply", "format binary_little_endian 1.0", *header, "end_header"]) + "\n").encode("ascii"))
        fh.write(rec.tobytes())


def write_mesh_ply(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray,
                   colors: np.ndarray | None = None) -> None:
    """Write a binary little-endian PLY triangle mesh: the vertices as :func:`write_ply` writes
    them (per-vertex colours optional) and ``faces`` (M, 3) vertex indices. MeshLab, Blender and
    Open3D read it. Written atomically."""
    rec, header = _vertex_records(vertices, colors, "write_mesh_ply")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= len(rec))):
        raise ValueError(f"write_mesh_ply: faces must be (M, 3) indices of the {len(rec)} vertices, got {f.shape}")
    frec = np.empty(len(f), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    frec["n"] = 3
    frec["v"] = f.astype(np.int32)
    header += [f"element face {len(f)}", "property list uchar int vertex_indices"]
    with atomic_file(path, "wb") as fh:
        fh.write(("\n".join(["ply", "format binary_little_endian 1.0", *header, "end_header"]) + "\n").encode("ascii"))
        fh.write(rec.tobytes())
        fh.write(frec.tobytes())


def read_ply_points(path: str | os.PathLike) -> np.ndarray:
    """The (N, 3) float64 points of a PLY written by :func:`write_ply` (binary little-endian doubles)."""
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise ValueError(f"{path}: only binary little-endian PLY is read here")
    n = int(next(h.split()[2] for h in header if h.startswith("element vertex")))
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if "property uchar red" in header:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    rec = np.frombuffer(data[end + len(b"end_header\n") :], dtype=fields, count=n)
    return np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float64)
