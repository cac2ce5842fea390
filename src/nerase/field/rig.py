"""The colour camera's offset from the camera whose poses are given (:class:`RigOffset`): one rigid
transform and one focal scale shared by every frame, learned with the field.

An RGB-D sensor's poses are usually the depth camera's (tracked from depth), its colour camera a few
centimetres and up to a degree away, its depth registered to the colour image. Each photo then sees
the scene from ``c2w @ T``, ``T = [R(w) | t]`` in the given camera's axes, through the focal length
``f * exp(u)``. A ray of the given camera, world direction ``d`` through pixel direction
``p = R_i^T d`` (``R_i`` the given pose's rotation, ``c_i`` its centre), becomes

    q = (p_x e^-u, p_y e^-u, p_z),   v = R_i R(w) q,   d' = v / |v|,   o' = c_i + R_i t.

The field's backward gives each ray's dL/do' and dL/dd'; by the chain rule (left perturbation
``R(w) -> exp([dw]) R(w)`` in the given camera's axes, exact at the current ``w``):

    dL/dt = sum R_i^T dL/do',   g_v = (I - d' d'^T) dL/dd' / |v|,
    dL/dw = sum r x (R_i^T g_v)  with r = R(w) q,   dL/du = -sum (q_x, q_y, 0) . (R(w)^T R_i^T g_v).

Unlike per-image corrections (:mod:`nerase.field.poses`) the offset is the same for every frame, so
a held-out view gets it too: it is part of the camera, not a fit to one photo. Its translation is
nearly a shift of the whole scene where the cameras all face one way (the field follows it): the
held-out views move with it, so that costs nothing. The depth's ray distance is kept as measured
along the given pixel's ray (a focal scale of 1 % changes it by under 0.01 % at the corners).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from nerase.camera import camera_rays, project_points


def rig_camera(K: np.ndarray, c2w: np.ndarray, offset: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """The colour camera ``(K', c2w')`` of a given camera under ``offset`` (:meth:`RigOffset.as_dict`
    form: ``rotvec``, ``translation`` in normalized units, ``log_focal``); None: unchanged."""
    if not offset:
        return K, c2w
    out = np.array(c2w, np.float64)
    R = out[:3, :3].copy()
    out[:3, :3] = R @ Rotation.from_rotvec(offset["rotvec"]).as_matrix()
    out[:3, 3] = out[:3, 3] + R @ np.asarray(offset["translation"], np.float64)
    k = np.array(K, np.float64)
    k[:, :2] *= np.exp(offset["log_focal"])  # K diag(e^u, e^u, 1): the focal lengths (and any skew)
    return k, out


class RigOffset:
    """The shared offset ``params = (w, t, u)``: rotation vector, translation (normalized units, the
    given camera's axes) and log focal scale; Adam on all seven."""

    def __init__(self, rotations: np.ndarray, lr: float = 1e-4, beta1: float = 0.9, beta2: float = 0.99,
                 eps: float = 1e-12):
        self.rotations = np.asarray(rotations, np.float64)  # every frame's given rotation [N, 3, 3]
        self.params = np.zeros(7, np.float64)
        self.m1 = np.zeros(7)
        self.m2 = np.zeros(7)
        self.lr, self.beta1, self.beta2, self.eps = lr, beta1, beta2, eps
        self.count = 0

    def apply(self, origins: np.ndarray, dirs: np.ndarray, images: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """The colour camera's rays (float32) of given rays from ``images``, and what :meth:`step` needs."""
        Ri = self.rotations[images]
        p = np.einsum("nji,nj->ni", Ri, dirs.astype(np.float64))  # R_i^T d
        s = np.exp(-self.params[6])
        q = p * np.array([s, s, 1.0])
        Rw = Rotation.from_rotvec(self.params[:3]).as_matrix()
        r = q @ Rw.T
        v = np.einsum("nij,nj->ni", Ri, r)
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        d = v / norm
        o = origins.astype(np.float64) + np.einsum("nij,j->ni", Ri, self.params[3:6])
        return o.astype(np.float32), d.astype(np.float32), {"Ri": Ri, "q": q, "r": r, "d": d, "norm": norm, "Rw": Rw}

    def gradient(self, grad_o: np.ndarray, grad_d: np.ndarray, cache: dict) -> np.ndarray:
        """dL/d(params) from the colour rays' dL/do' and dL/dd' (module docstring)."""
        d, Ri = cache["d"], cache["Ri"]
        gd = grad_d.astype(np.float64)
        gv = (gd - d * np.sum(d * gd, 1, keepdims=True)) / cache["norm"]
        gr = np.einsum("nji,nj->ni", Ri, gv)  # R_i^T g_v
        g = np.zeros(7)
        g[:3] = np.cross(cache["r"], gr).sum(0)
        g[3:6] = np.einsum("nji,nj->i", Ri, grad_o.astype(np.float64))
        gq = gr @ cache["Rw"]  # R(w)^T R_i^T g_v, row-wise
        q = cache["q"]
        g[6] = -np.sum(gq[:, 0] * q[:, 0] + gq[:, 1] * q[:, 1])
        return g

    def step(self, grad_o: np.ndarray, grad_d: np.ndarray, cache: dict, lr_scale: float = 1.0) -> None:
        """One Adam step; the rotation composes on the left (``R(w) <- exp([dw]) R(w)``)."""
        g = self.gradient(grad_o, grad_d, cache)
        self.count += 1
        self.m1 = self.beta1 * self.m1 + (1 - self.beta1) * g
        self.m2 = self.beta2 * self.m2 + (1 - self.beta2) * g**2
        mh = self.m1 / (1 - self.beta1**self.count)
        vh = self.m2 / (1 - self.beta2**self.count)
        delta = -self.lr * lr_scale * mh / (np.sqrt(vh) + self.eps)
        rot = Rotation.from_rotvec(delta[:3]) * Rotation.from_rotvec(self.params[:3])
        self.params[:3] = rot.as_rotvec()
        self.params[3:] += delta[3:]

    def as_dict(self) -> dict:
        """The offset as a checkpoint keeps it (:func:`rig_camera` reads it)."""
        return {"rotvec": self.params[:3].tolist(), "translation": self.params[3:6].tolist(),
                "log_focal": float(self.params[6])}

    def summary(self, scale: float) -> dict:
        """The offset for a report: rotation (degrees), translation (normalized and the capture's own
        units, dividing by the normalization ``scale``), focal scale."""
        t = self.params[3:6]
        return {**self.as_dict(), "rotation_deg": float(np.degrees(np.linalg.norm(self.params[:3]))),
                "translation_norm": float(np.linalg.norm(t)),
                "translation_source_units": (t / scale).tolist(),
                "focal_scale": float(np.exp(self.params[6]))}


def reprojection_error(scene, true_offset: np.ndarray, offset: dict | None, indices: list[int] | None = None,
                       points_per_frame: int = 400) -> float:
    """How far (mean pixels) the cameras that ``offset`` gives put the scene's surface points from
    where the true colour cameras see them, once the set of cameras is moved as one (a rigid motion
    ``G``, fitted to these pixels) to fit best: a motion of every camera is a motion of the scene,
    which the field follows (on an orbit a rotation about its axis is both such a motion and a
    camera-frame offset, so the learned offset may hold some of it at no cost). The true colour
    camera is each given pose times ``true_offset`` (4x4, translation in the capture's units;
    :func:`nerase.sim.effects.colour_offset`: a simulated rig whose given poses are exact, without
    ``pose_noise``; per-image corrections are not counted); the points are the frames' depth (``indices``:
    default the training frames), ``points_per_frame`` of them (a fixed draw), seen through it."""
    T = np.array(true_offset, np.float64)
    T[:3, 3] *= scene.scale  # normalized units
    rng = np.random.default_rng(0)
    data = []
    for i in scene.indices("train") if indices is None else indices:
        f = scene.frames[i]
        true_c2w = f.c2w @ T
        o, d, zs = camera_rays(f.K, true_c2w, f.width, f.height, dtype=np.float64)
        z = scene.depth(i, normalized=True).reshape(-1)
        good = np.flatnonzero(z > 0)
        pick = rng.choice(good, min(points_per_frame, len(good)), replace=False)
        pts = o[pick] + d[pick] * (z[pick] / zs[pick])[:, None]
        K2, c2 = rig_camera(f.K, f.c2w, offset)
        data.append((pts, project_points(pts, f.K, true_c2w)[0], K2, c2))

    def residuals(g: np.ndarray) -> np.ndarray:
        G = np.eye(4)
        G[:3, :3] = Rotation.from_rotvec(g[:3]).as_matrix()
        G[:3, 3] = g[3:]
        return np.concatenate([(project_points(p, K2, G @ c2)[0] - uv).ravel() for p, uv, K2, c2 in data])

    fit = least_squares(residuals, np.zeros(6), method="lm")
    return float(np.mean(np.linalg.norm(residuals(fit.x).reshape(-1, 2), axis=1)))
