"""Point clouds as binary little-endian PLY files: written (optionally coloured) and read back."""

from __future__ import annotations

import os

import numpy as np

from nerase.io import atomic_file


def write_ply(path: str | os.PathLike, points: np.ndarray, colors: np.ndarray | None = None) -> None:
    """Write a binary little-endian PLY point cloud (double x y z, optional uchar red green blue).

    ``colors`` are (N, 3) uint8, or floats in [0, 1]. Written atomically; Open3D reads it.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(p)):
        raise ValueError("write_ply: points must be finite")
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(p)}",
              "property double x", "property double y", "property double z"]
    if colors is not None:
        c = np.asarray(colors)
        if c.shape != p.shape:
            raise ValueError(f"write_ply: colors must be (N, 3) like the points, got {c.shape}")
        if np.issubdtype(c.dtype, np.floating):
            c = np.round(np.clip(c, 0.0, 1.0) * 255.0)
        c = c.astype(np.uint8)
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    header.append("end_header")
    rec = np.empty(len(p), dtype=fields)
    for k, name in enumerate("xyz"):
        rec[name] = p[:, k]
    if colors is not None:
        for k, name in enumerate(("red", "green", "blue")):
            rec[name] = c[:, k]
    with atomic_file(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(rec.tobytes())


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
