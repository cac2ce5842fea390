"""Pinhole cameras with optional OpenCV lens distortion, and the hand-held orbit path.

Conventions (the importer relies on them): poses are camera-to-world 4x4 matrices with OpenCV camera
axes (x right, y down, z forward); pixel (u, v) has its CENTRE at (u, v), the top-left pixel's centre
being (0, 0), so an undistorted pixel's ray is ((u - cx) / fx, (v - cy) / fy, 1) in camera axes.
With distortion, a pixel's ray comes from undistorting its coordinates (OpenCV's k1 k2 p1 p2 k3 model).
Ray directions keep camera z = 1, so a ray's hit parameter is the z-depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nerase.camera import look_at

DIST_KEYS = ("k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, float, float, float, float] | None = None  # k1 k2 p1 p2 k3

    @classmethod
    def from_spec(cls, spec: dict) -> Intrinsics:
        """From ``spec['image']`` (horizontal fov) and ``spec['effects']['lens_distortion']``."""
        img = spec["image"]
        w, h = img["width"], img["height"]
        f = (w / 2.0) / np.tan(np.deg2rad(img["fov_deg"]) / 2.0)
        lens = spec["effects"].get("lens_distortion")
        dist = tuple(float(lens[k]) for k in DIST_KEYS) if lens is not None else None
        return cls(w, h, float(f), float(f), (w - 1) / 2.0, (h - 1) / 2.0, dist)

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_array(self) -> np.ndarray:
        """The OpenCV distortion vector (k1, k2, p1, p2, k3); zeros without distortion."""
        return np.asarray(self.dist if self.dist is not None else (0.0,) * 5, float)

    def to_json(self) -> dict:
        out = {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}
        if self.dist is not None:
            out.update(dict(zip(DIST_KEYS, self.dist, strict=True)))
        return out

    def pixel_rays(self) -> np.ndarray:
        """Camera-frame ray directions (H*W, 3), row-major, each with z = 1."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        x = (u.ravel() - self.cx) / self.fx
        y = (v.ravel() - self.cy) / self.fy
        if self.dist is not None:
            x, y = undistort_normalized(x, y, self.dist)
        return np.stack([x, y, np.ones_like(x)], axis=1)

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel coordinates (u, v) of camera-frame points and whether each lands inside the image.

        A point counts as inside when it is in front (z > 0) and its pixel's area, [-0.5, W - 0.5] x
        [-0.5, H - 0.5], holds it; with distortion the pixel must also undistort back to the point
        (so points far outside, which the polynomial folds back in, are rejected).
        """
        z = points_cam[:, 2]
        front = z > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            x = points_cam[:, 0] / z
            y = points_cam[:, 1] / z
        if self.dist is not None:
            xd, yd = distort_normalized(x, y, self.dist)
        else:
            xd, yd = x, y
        u = self.fx * xd + self.cx
        v = self.fy * yd + self.cy
        inside = front & (u >= -0.5) & (u <= self.width - 0.5) & (v >= -0.5) & (v <= self.height - 0.5)
        if self.dist is not None and inside.any():
            xu, yu = undistort_normalized(xd[inside], yd[inside], self.dist)
            ok = np.hypot(xu - x[inside], yu - y[inside]) < 1e-6 * (1.0 + np.hypot(x[inside], y[inside]))
            idx = np.flatnonzero(inside)
            inside[idx[~ok]] = False
        return u, v, inside


def distort_normalized(x, y, dist):
    """OpenCV's radial-tangential distortion of normalised coordinates."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def undistort_normalized(xd, yd, dist, iterations: int = 30):
    """Invert :func:`distort_normalized` by Newton's method (to ~1e-15 for moderate distortion)."""
    k1, k2, p1, p2, k3 = dist
    x = np.array(xd, float, copy=True)
    y = np.array(yd, float, copy=True)
    for _ in range(iterations):
        fx, fy = distort_normalized(x, y, dist)
        ex, ey = fx - xd, fy - yd
        if x.size == 0 or max(np.max(np.abs(ex)), np.max(np.abs(ey))) < 1e-15:
            break
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
        j11 = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x
        j12 = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y
        j21 = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y
        j22 = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x
        det = j11 * j22 - j12 * j21
        x = x - (j22 * ex - j12 * ey) / det
        y = y - (-j21 * ex + j11 * ey) / det
    return x, y


class SmoothNoise:
    """A smooth, bounded (|s| <= 1) random signal of time: a few sinusoids with random rates and phases."""

    def __init__(self, rng: np.random.Generator, length: float, terms: int = 3, cycles=(0.7, 4.0)):
        self.freq = rng.uniform(*cycles, size=terms) / max(length, 1.0)
        self.phase = rng.uniform(0.0, 2.0 * np.pi, size=terms)
        w = rng.uniform(0.5, 1.0, size=terms)
        self.weight = w / w.sum()

    def __call__(self, t: float) -> float:
        return float(np.sum(self.weight * np.sin(2.0 * np.pi * self.freq * t + self.phase)))


class OrbitPath:
    """Hand-held orbit around ``center`` (support frame): ``pose(t)`` for frame time t in [0, frames).

    The camera circles at ``radius`` (horizontal) and ``height`` above the plane over ``arc_deg`` from
    ``start_deg``, with slow height changes, position shake, aiming shake and roll, all smooth in t so
    that fractional times (motion blur) interpolate the motion.
    """

    def __init__(self, path: dict, frames: int, center: np.ndarray, seed: int):
        self.p = path
        self.frames = frames
        self.center = np.asarray(center, float)
        rng = np.random.default_rng((seed, 201))
        n = float(frames)
        self.h_noise = SmoothNoise(rng, n)
        self.pos_noise = [SmoothNoise(rng, n, cycles=(1.5, 8.0)) for _ in range(3)]
        self.look_noise = [SmoothNoise(rng, n, cycles=(1.0, 6.0)) for _ in range(2)]
        self.roll_noise = SmoothNoise(rng, n)
        self.full = path["arc_deg"] >= 360.0 - 1e-9

    def angle(self, t: float) -> float:
        span = self.frames if self.full else max(self.frames - 1, 1)
        return np.deg2rad(self.p["start_deg"] + self.p["arc_deg"] * t / span)

    def pose(self, t: float) -> np.ndarray:
        p = self.p
        a = self.angle(t)
        eye = self.center[:2] + p["radius"] * np.array([np.cos(a), np.sin(a)])
        eye = np.array([eye[0], eye[1], p["height"] + p["height_jitter"] * self.h_noise(t)])
        eye = eye + p["jitter"] * np.array([n(t) for n in self.pos_noise])
        target = self.center.copy()
        dist = np.linalg.norm(target - eye)
        view = (target - eye) / dist
        side = np.cross(view, [0.0, 0.0, 1.0])
        side /= max(np.linalg.norm(side), 1e-12)
        upv = np.cross(side, view)
        shake = np.tan(np.deg2rad(p["look_jitter_deg"])) * dist
        target = target + shake * (self.look_noise[0](t) * side + self.look_noise[1](t) * upv)
        return look_at(eye, target, roll_rad=np.deg2rad(p["roll_deg"]) * self.roll_noise(t))
