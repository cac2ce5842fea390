"""The novel camera path (camera.smooth_path, steps.novel_path): smoothing, MP4 output, consistency."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nerase.camera import smooth_path
from nerase.rays import Box
from nerase.steps.novel_path import box_regions, depth_colormap, path_consistency


def orbit(m: int, radius: float = 1.0, arc: float = np.pi) -> np.ndarray:
    out = np.tile(np.eye(4), (m, 1, 1))
    for k, a in enumerate(np.linspace(0, arc, m)):
        eye = np.array([radius * np.cos(a), radius * np.sin(a), 0.4])
        z = -eye / np.linalg.norm(eye)
        x = np.cross(z, [0, 0, 1.0])
        x /= np.linalg.norm(x)
        out[k, :3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        out[k, :3, 3] = eye
    return out


def test_smooth_path_follows_the_capture_with_valid_rotations() -> None:
    cams = orbit(30)
    cams[:, :3, 3] += np.random.default_rng(0).normal(0, 0.01, (30, 3))  # hand-held jitter
    path = smooth_path(cams, 90, smooth=3.0)
    assert path.shape == (90, 4, 4) and np.isfinite(path).all()
    r = path[:, :3, :3]
    assert np.allclose(r @ r.transpose(0, 2, 1), np.eye(3), atol=1e-9) and np.allclose(np.linalg.det(r), 1.0)
    # the path stays near the capture but is smoother: smaller second differences than the jittered input
    # (smoothing an arc pulls it slightly inwards: a few per cent of the radius here)
    assert np.abs(np.linalg.norm(path[:, :3, 3] - [0, 0, 0.4], axis=1) - 1.0).max() < 0.08
    acc_in = np.linalg.norm(np.diff(cams[:, :3, 3], 2, axis=0), axis=1).mean()
    acc_out = np.linalg.norm(np.diff(path[::3, :3, 3], 2, axis=0), axis=1).mean()
    assert acc_out < 0.5 * acc_in
    # the cameras keep looking at the centre
    look = path[:, :3, 2]
    to_c = -path[:, :3, 3] / np.linalg.norm(path[:, :3, 3], axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", look, to_c) > 0.99).all()


def test_smooth_path_hard_cases() -> None:
    one = orbit(1)
    assert np.allclose(smooth_path(one, 5), one[0])
    two = smooth_path(orbit(2, arc=0.5), 11)
    assert np.isfinite(two).all() and np.allclose(two[0], orbit(2, arc=0.5)[0], atol=1e-9)
    # quaternion signs flipping between neighbours (q and -q are the same rotation) do not spin the path
    cams = orbit(20)
    q = Rotation.from_matrix(cams[:, :3, :3]).as_quat()
    q[::2] *= -1
    cams[:, :3, :3] = Rotation.from_quat(q).as_matrix()
    path = smooth_path(cams, 60)
    angles = [np.degrees(Rotation.from_matrix(a.T @ b).magnitude()) for a, b in zip(path[:-1, :3, :3], path[1:, :3, :3], strict=True)]
    assert max(angles) < 5.0
    with pytest.raises(ValueError, match="needs cameras"):
        smooth_path(np.zeros((0, 4, 4)), 10)


def test_depth_pictures() -> None:
    d = np.array([[0.0, 1.0], [2.0, 3.0]])
    pic = depth_colormap(d, 1.0, 3.0)
    assert pic.dtype == np.uint8 and (pic[0, 0] == 0).all() and not np.array_equal(pic[0, 1], pic[1, 1])


def test_path_consistency_is_zero_for_a_static_scene_and_grows_with_flicker() -> None:
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    poses = np.tile(np.eye(4), (4, 1, 1))
    for k in range(4):
        poses[k, 0, 3] = 0.01 * k  # sideways steps in front of a wall at z = 2
    h, w = 48, 64
    vv, uu = np.mgrid[0:h, 0:w]
    depth = np.full((h, w), 2.0)
    rgbs = []
    for k in range(4):  # a texture fixed to the wall: shifts by f * dx / z = 0.3 px per step
        x_wall = (uu - K[0, 2]) / K[0, 0] * 2.0 + poses[k, 0, 3]
        rgbs.append(np.round(np.stack([127 + 100 * np.sin(8 * x_wall)] * 3, axis=2)).astype(np.uint8))
    region = [np.zeros((h, w), bool) for _ in range(4)]
    for r in region:
        r[10:30, 20:40] = True
    steady = path_consistency(rgbs, [depth] * 4, poses, K, region)
    assert steady["mean_abs_diff"] < 0.01 and steady["region_mean_abs_diff"] < 0.01
    noisy = [im.copy() for im in rgbs]
    for k, im in enumerate(noisy):
        im[10:30, 20:40] = 60 * (k % 2)  # the filled area flickers
    flick = path_consistency(noisy, [depth] * 4, poses, K, region)
    assert flick["region_mean_abs_diff"] > 0.15 and flick["mean_abs_diff"] < flick["region_mean_abs_diff"]


def test_box_regions_mark_the_pixels_whose_rays_cross_the_box() -> None:
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    box = Box(np.array([0.0, 0.0, 2.0]), np.eye(3), np.array([0.2, 0.2, 0.2]))
    (reg,) = box_regions([box], np.eye(4)[None], K, 64, 48)
    assert reg[23, 31] and not reg[0, 0]
    assert abs(reg[23].sum() - 2 * 0.2 / 1.8 * 60) <= 2  # the near face spans 0.4 at z = 1.8
