"""Camera pose refinement: a small SE(3) correction per training image, learned with the field.

Image i's rays are corrected before they are rendered: the direction turns by the rotation
vector ``w_i`` about the camera centre and the origin moves by ``v_i`` (normalized scene units):

    d' = exp([w_i]) d,        o' = o + v_i.

The field's backward gives each ray's dL/do' and dL/dd' (:meth:`VoxelField.backward` with
``ray_grad``); summed over image i's rays in the batch they give dL/dv_i and, by the left
perturbation ``d' -> d' + dw x d'``, dL/dw_i = sum d' x dL/dd' (exact at w = 0; the corrections
stay below a degree, where the exponential map's left Jacobian differs from the identity by about
|w| / 2, 4e-3 at 0.4 degrees: a slightly scaled step, harmless to Adam). Adam updates them, then
their mean over the images is taken away: moving every camera the same way is the same as moving
the scene the other way, a freedom that would otherwise drift and leave the held-out cameras
(which get no correction) behind. (This removes a common translation and a common turn of every
camera about its own centre; a common rotation of the whole scene, v_i = w x c_i, is not removed.)
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


class PoseCorrections:
    """Per-image corrections ``params[i] = (w_i, v_i)`` for the images in ``train_images``."""

    def __init__(self, n_images: int, train_images: list[int], lr: float = 1e-3, beta1: float = 0.9,
                 beta2: float = 0.99, eps: float = 1e-12):
        self.params = np.zeros((n_images, 6), np.float64)
        self.train = np.asarray(sorted(train_images), np.int64)
        self.m1 = np.zeros_like(self.params)
        self.m2 = np.zeros_like(self.params)
        self.lr, self.beta1, self.beta2, self.eps = lr, beta1, beta2, eps
        self.steps = np.zeros(n_images, np.int64)

    def rotations(self, images: np.ndarray) -> np.ndarray:
        """The correction rotations of ``images`` ([N, 3, 3])."""
        return Rotation.from_rotvec(self.params[images, :3]).as_matrix()

    def apply(self, origins: np.ndarray, dirs: np.ndarray, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The corrected rays (float32) of rays from ``images`` (one image index per ray)."""
        uniq, inv = np.unique(images, return_inverse=True)
        R = self.rotations(uniq)
        d = np.einsum("nij,nj->ni", R[inv], dirs.astype(np.float64))
        o = origins.astype(np.float64) + self.params[uniq, 3:][inv]
        return o.astype(np.float32), d.astype(np.float32)

    def step(self, ray_grad: np.ndarray, dirs: np.ndarray, images: np.ndarray, lr_scale: float = 1.0) -> None:
        """One Adam step from the rays' [dL/do', dL/dd'] (``dirs``: the corrected directions)."""
        g = np.zeros_like(self.params)
        rot = np.cross(dirs.astype(np.float64), ray_grad[:, 3:].astype(np.float64))
        np.add.at(g, images, np.concatenate([rot, ray_grad[:, :3].astype(np.float64)], 1))
        rows = np.unique(images)
        self.steps[rows] += 1
        t = self.steps[rows][:, None]
        self.m1[rows] = self.beta1 * self.m1[rows] + (1 - self.beta1) * g[rows]
        self.m2[rows] = self.beta2 * self.m2[rows] + (1 - self.beta2) * g[rows] ** 2
        mh = self.m1[rows] / (1 - self.beta1**t)
        vh = self.m2[rows] / (1 - self.beta2**t)
        self.params[rows] -= self.lr * lr_scale * mh / (np.sqrt(vh) + self.eps)
        self.params[self.train] -= self.params[self.train].mean(0)  # no common motion (module docstring)

    def corrected_c2w(self, c2w: np.ndarray, image: int) -> np.ndarray:
        """Image ``image``'s camera-to-world matrix with its correction (normalized units)."""
        return corrected_c2w(c2w, self.params[image])

    def summary(self, names: list[str], scale: float) -> dict:
        """Per training image the correction's rotation (degrees) and translation (normalized units
        and the capture's own, dividing by the normalization ``scale``), with the median and max."""
        rot = np.degrees(np.linalg.norm(self.params[:, :3], axis=1))
        trans = np.linalg.norm(self.params[:, 3:], axis=1)
        frames = {names[i]: {"rotation_deg": float(rot[i]), "translation": float(trans[i]),
                             "translation_source_units": float(trans[i] / scale),
                             "correction": self.params[i].tolist()} for i in self.train}
        r, t = rot[self.train], trans[self.train]
        return {"frames": frames,
                "rotation_deg": {"median": float(np.median(r)), "max": float(r.max())},
                "translation": {"median": float(np.median(t)), "max": float(t.max())},
                "translation_source_units": {"median": float(np.median(t) / scale), "max": float(t.max() / scale)}}


def corrected_c2w(c2w: np.ndarray, correction) -> np.ndarray:
    """A camera-to-world matrix (normalized units) with a correction ``(w, v)`` applied: its axes
    turned by ``exp([w])``, its centre moved by ``v`` (the rays :meth:`PoseCorrections.apply` gives)."""
    corr = np.asarray(correction, np.float64)
    out = np.array(c2w, np.float64)
    out[:3, :3] = Rotation.from_rotvec(corr[:3]).as_matrix() @ out[:3, :3]
    out[:3, 3] += corr[3:]
    return out
