"""The optional capture effects that act outside the ray tracer.

Each function takes the effect's parameters from ``spec['effects']`` and a generator made for that
purpose alone (see :func:`purpose_rng`), so turning one effect on never changes what another one draws.
Lens distortion lives in :mod:`nerase.sim.camera`, specular highlights and shadows in
:mod:`nerase.sim.shading`, motion blur's sampling in :func:`shutter_offsets` and the frame renderer.
"""

from __future__ import annotations

import cv2
import numpy as np

from nerase.sim.camera import SmoothNoise

#: One id per random purpose, so that each purpose has its own stream.
PURPOSE = {"depth_noise": 1, "pose_noise": 2, "exposure": 3, "shadows": 4,
           # the free sweep's object-free views (nerase.sim.render)
           "depth_noise_free": 5, "pose_noise_free": 6, "exposure_free": 7, "shadows_free": 8}


def purpose_rng(seed: int, purpose: str, *index: int) -> np.random.Generator:
    """The generator for ``purpose`` (and e.g. a frame index) of a scene's ``seed``."""
    return np.random.default_rng((seed, PURPOSE[purpose], *index))


def shutter_offsets(effects: dict) -> np.ndarray:
    """Times (in frames, relative to the frame's own time) at which a frame's colour is sampled."""
    mb = effects.get("motion_blur")
    if mb is None:
        return np.zeros(1)
    s = mb["samples"]
    return mb["shutter"] * (np.arange(s) / (s - 1) - 0.5)


def noisy_depth(depth: np.ndarray, params: dict, gen: np.random.Generator) -> np.ndarray:
    """Phone-LiDAR-like depth: distance-growing Gaussian noise, holes at discontinuities, dropouts.

    ``depth`` is a clean (H, W) z-depth map with 0 = no depth; returns a new map, 0 = no depth.
    """
    z = depth.astype(float)
    valid = z > 0
    sigma = params["sigma_at_1m"] * np.power(z, params["growth"])
    out = np.where(valid, z + sigma * gen.standard_normal(z.shape), 0.0)
    holes = ~valid
    width = params["edge_holes"]
    if width > 0:
        zz = np.where(valid, z, 0.0)
        edge = np.zeros_like(valid)
        thr = params["edge_threshold"]
        for axis in (0, 1):
            a = np.take(zz, range(zz.shape[axis] - 1), axis=axis)
            b = np.take(zz, range(1, zz.shape[axis]), axis=axis)
            jump = np.abs(a - b) > thr * np.minimum(a, b)
            pad = [(0, 0), (0, 0)]
            pad[axis] = (0, 1)
            e0 = np.pad(jump, pad)
            pad[axis] = (1, 0)
            e1 = np.pad(jump, pad)
            edge |= e0 | e1
        k = 2 * width - 1
        edge = cv2.dilate(edge.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
        holes |= edge
    if params["hole_rate"] > 0:
        holes |= gen.random(z.shape) < params["hole_rate"]
    if params["max_range"] is not None:
        holes |= out > params["max_range"]
    out[holes] = 0.0
    return np.maximum(out, 0.0)


def perturb_pose(c2w: np.ndarray, params: dict, gen: np.random.Generator) -> np.ndarray:
    """A rigid perturbation of a camera-to-world pose: random-axis rotation and translation noise."""
    axis = gen.standard_normal(3)
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(params["rot_deg"]) * gen.standard_normal()
    dr, _ = cv2.Rodrigues(axis * angle)
    out = c2w.copy()
    out[:3, :3] = c2w[:3, :3] @ dr
    out[:3, 3] = c2w[:3, 3] + params["trans_m"] * gen.standard_normal(3)
    return out


def colour_offset(params: dict) -> np.ndarray:
    """The colour camera in the depth camera's axes (4x4, OpenCV axes): rotation vector
    ``rotation_deg`` (degrees), then translation ``translation_m``: ``c2w_colour = c2w_depth @ T``."""
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(np.deg2rad(np.asarray(params["rotation_deg"], float)))
    T[:3, 3] = params["translation_m"]
    return T


def depth_camera_pose(c2w_colour: np.ndarray, params: dict) -> np.ndarray:
    """The pose an RGB-D capture writes for a colour photo taken at ``c2w_colour``: its depth
    camera's, ``c2w_colour @ T^-1`` (:func:`colour_offset`)."""
    return c2w_colour @ np.linalg.inv(colour_offset(params))


def exposure_factors(frames: int, params: dict | None, gen: np.random.Generator) -> np.ndarray:
    """Per-frame linear RGB multipliers (frames, 3): smooth log-normal gain times white-balance drift."""
    if params is None:
        return np.ones((frames, 3))
    gain = SmoothNoise(gen, frames)
    wb = [SmoothNoise(gen, frames) for _ in range(3)]
    t = np.arange(frames, dtype=float)
    # SmoothNoise is bounded by 1 with an RMS near 0.5: scale it so the sigmas are RMS values
    log_gain = 2.0 * params["gain_sigma"] * np.array([gain(x) for x in t])
    log_wb = 2.0 * params["wb_sigma"] * np.array([[w(x) for w in wb] for x in t])
    log_wb -= log_wb[:, 1:2]  # white balance leaves green alone
    return np.exp(log_gain[:, None] + log_wb)
