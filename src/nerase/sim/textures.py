"""Procedural textures evaluated at hit-point coordinates: checkerboards, smooth value noise,
foliage (clumps of leaves with dark gaps) and paving (bricks in a running bond with mortar).

All functions are pure numpy, element-wise per point, and deterministic (the noise lattice comes from
a seeded generator), so a point gets the same colour in every render that hits it.
"""

from __future__ import annotations

import numpy as np


def checker(coords: np.ndarray, period: float) -> np.ndarray:
    """1.0 / 0.0 checkerboard over the columns of ``coords`` (N, 2 or 3), squares of edge ``period``."""
    # the offset keeps faces that sit on a multiple of the period (e.g. a box side) off a square edge
    cells = np.floor(coords / period + 0.3711).astype(np.int64)
    return (cells.sum(axis=1) % 2).astype(float)


class ValueNoise:
    """Smooth 3D value noise (trilinear interpolation of lattice values with a smoothstep), in [0, 1]."""

    def __init__(self, seed: int | tuple | list, size: int = 256):
        rng = np.random.default_rng(seed)
        self.size = size
        perm = rng.permutation(size)
        self.perm = np.concatenate([perm, perm])
        self.values = rng.random(size)
        self.offsets = rng.uniform(0.0, 100.0, size=(8, 3))

    def _lattice(self, ix, iy, iz):
        m = self.size - 1
        p = self.perm
        return self.values[p[p[p[ix & m] + (iy & m)] + (iz & m)]]

    def noise(self, points: np.ndarray) -> np.ndarray:
        """Single-octave noise at ``points`` (N, 3), one lattice cell per unit."""
        base = np.floor(points)
        f = points - base
        i = base.astype(np.int64)
        w = f * f * (3.0 - 2.0 * f)
        out = np.zeros(points.shape[0])
        for dx in (0, 1):
            wx = w[:, 0] if dx else 1.0 - w[:, 0]
            for dy in (0, 1):
                wy = w[:, 1] if dy else 1.0 - w[:, 1]
                for dz in (0, 1):
                    wz = w[:, 2] if dz else 1.0 - w[:, 2]
                    out += wx * wy * wz * self._lattice(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz)
        return out

    def fbm(self, points: np.ndarray, scale: float, octaves: int = 4) -> np.ndarray:
        """Fractal sum of ``octaves`` octaves, finest feature about ``scale / 2**(octaves-1)``, in [0, 1]."""
        total = np.zeros(points.shape[0])
        amp_sum = 0.0
        amp, freq = 1.0, 1.0 / scale
        for k in range(octaves):
            total += amp * self.noise(points * freq + self.offsets[k % len(self.offsets)])
            amp_sum += amp
            amp *= 0.5
            freq *= 2.0
        return total / amp_sum


def pad3(coords: np.ndarray) -> np.ndarray:
    """(N, 2) -> (N, 3) with a zero third column; (N, 3) unchanged."""
    if coords.shape[1] == 3:
        return coords
    return np.concatenate([coords, np.zeros((coords.shape[0], 1))], axis=1)


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _hash01(ix: np.ndarray, iy: np.ndarray, salt: int) -> np.ndarray:
    """A deterministic value in [0, 1) per integer cell (ix, iy)."""
    h = (ix.astype(np.int64) * 73856093) ^ (iy.astype(np.int64) * 19349663) ^ (salt * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    return ((h ^ (h >> 16)) & 0xFFFFFF).astype(float) / float(0x1000000)


def foliage(color, coords: np.ndarray, scale: float, noise: ValueNoise) -> np.ndarray:
    """Leaves of about ``scale`` across: fine noise thresholded into lit leaves and dark gaps between
    them, each leaf's tone and hue varied by coarser noise (a hedge)."""
    p = pad3(coords)
    leaf = noise.fbm(p, scale, octaves=3)
    lit = _smoothstep(0.42, 0.58, leaf)[:, None]
    clump = noise.fbm(p + 53.0 * scale, 4.0 * scale, octaves=2)[:, None]
    tone = np.asarray(color, float) * (0.55 + 0.9 * clump)
    yellow = np.array([0.25, 0.1, -0.15]) * (leaf[:, None] - 0.5)
    return np.clip(tone * (0.18 + 0.82 * lit) + yellow * lit, 0.0, 1.0)


def paving(color, coords: np.ndarray, scale: float, noise: ValueNoise) -> np.ndarray:
    """Bricks ``2 * scale`` long and ``scale`` wide in a running bond (every other row shifted half a
    brick) on the first two columns of ``coords``, joints of mortar ``scale / 8`` wide, each brick's
    tone its own, with fine grain (a brick pavement)."""
    x, y = coords[:, 0] / scale, coords[:, 1] / scale
    row = np.floor(y)
    xs = x / 2.0 + 0.5 * (row % 2)
    col = np.floor(xs)
    fx, fy = (xs - col) * 2.0, y - row  # in brick units: [0, 2) x [0, 1)
    joint = 0.125
    edge = np.minimum(np.minimum(fx, 2.0 - fx), np.minimum(fy, 1.0 - fy))
    brick = _smoothstep(0.5 * joint, joint, edge)[:, None]
    tone = 0.7 + 0.6 * _hash01(col, row, 1)[:, None]
    hue = 1.0 + 0.25 * (_hash01(col, row, 2)[:, None] - 0.5) * np.array([1.0, -0.3, -0.8])
    grain = 0.85 + 0.3 * noise.fbm(pad3(coords), 0.3 * scale, octaves=2)[:, None]
    mortar = np.array([0.55, 0.53, 0.5])
    return np.clip(brick * np.asarray(color, float) * tone * hue * grain + (1.0 - brick) * mortar * grain, 0.0, 1.0)


def albedo(kind: str, color, coords: np.ndarray, scale: float, noise: ValueNoise) -> np.ndarray:
    """Linear RGB albedo (N, 3) of a texture of ``kind`` at ``coords``.

    checker: ``color`` and a darker tone in squares of edge ``scale``; noise: ``color`` modulated in
    brightness and slightly in hue by fractal noise of feature size ``scale``; foliage: leaves of
    about ``scale`` with dark gaps (:func:`foliage`); paving: bricks ``2 * scale`` by ``scale`` in a
    running bond on the first two coordinates (:func:`paving`); plain: ``color``.
    """
    color = np.asarray(color, float)
    n = coords.shape[0]
    if kind == "plain":
        return np.broadcast_to(color, (n, 3)).copy()
    if kind == "checker":
        c = checker(coords, scale)[:, None]
        return color * (0.35 + 0.65 * c)
    if kind == "noise":
        p = pad3(coords)
        lum = noise.fbm(p, scale)
        hue = noise.fbm(p + 37.0 * scale, 2.0 * scale, octaves=2)
        tint = 1.0 + 0.35 * (hue[:, None] - 0.5) * np.array([1.0, -0.4, -1.0])
        return np.clip(color * (0.3 + 1.2 * lum[:, None]) * tint, 0.0, 1.0)
    if kind == "foliage":
        return foliage(color, coords, scale, noise)
    if kind == "paving":
        return paving(color, coords, scale, noise)
    raise ValueError(f"unknown texture {kind!r}")
