"""Pose refinement: the kernels' ray gradients, the corrections' update, and training with them."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_field import random_field, rays
from tiny_scene import floor, orbit, simulate_and_import, tiny_spec

from nerase.field.config import make_config, refines_poses
from nerase.field.grid import FieldSpec, VoxelField
from nerase.field.poses import PoseCorrections, corrected_c2w
from nerase.field.render import render_camera, render_view
from nerase.field.torch_field import TorchVoxelField
from nerase.field.train import train
from nerase.scene import Scene


def _targets(n):
    rng = np.random.default_rng(3)
    return rng.random((n, 3)), rng.random(n) * 3, rng.random(n)


def _loss_grads(out, tr, td, ta):
    return 2 * (out["rgb"] - tr), 2 * (out["depth"] - td), 2 * (out["acc"] - ta)


@pytest.mark.parametrize("sh_degree", [1, 2])
@pytest.mark.parametrize("frame", [None, ([0.05, 0.1, -0.1], 0.7)], ids=["default_frame", "fitted_frame"])
def test_ray_gradients_of_the_kernels_match_torch_autograd(sh_degree: int, frame) -> None:
    """dL/d(origin) and dL/d(direction) through density, colour (its SH direction term included),
    depth and opacity, in the unit cube and the contracted shell (the rays start at z = -1.5)."""
    spec = FieldSpec(resolution=9, sh_degree=sh_degree, density_shift=-2.0, t_stop=0.0, background=[0.3, 0.6, 0.9],
                     max_samples=100000)
    f = VoxelField.create(spec, threads=2)
    f.params[:] = np.random.default_rng(1).normal(0, 1, f.params.size).astype(np.float32)
    if frame is not None:
        f.spec.center, f.spec.half = frame
    o, d, near, far = rays()
    tr, td, ta = _targets(len(o))
    fwd = f.render(o, d, near, far)
    got = f.backward(o, d, near, far, fwd, *_loss_grads(fwd, tr, td, ta), ray_grad=True)
    ref = TorchVoxelField(f.spec, device="cpu")
    ref.tparams.data[:] = torch.from_numpy(f.params)
    tf = ref.render_for_training(o, d, near, far, ray_grad=True)
    want = ref.backward(o, d, near, far, tf, *_loss_grads(tf, tr, td, ta), ray_grad=True)
    assert got.shape == (len(o), 6) and np.isfinite(got).all()
    assert np.abs(want).max() > 10.0  # the rays do pass through the field
    np.testing.assert_allclose(got, want, atol=1e-5 * np.abs(want).max())
    assert f.backward(o, d, near, far, fwd, *_loss_grads(fwd, tr, td, ta)) is None


def test_origin_gradient_matches_finite_differences_inside_the_unit_cube() -> None:
    """Inside the unit cube the march step is constant, so moving the origin moves every sample by
    the same amount: the kernels' origin gradient is the loss's derivative there."""
    f = random_field(resolution=9)
    rng = np.random.default_rng(4)
    n = 32
    o = (rng.uniform(-0.3, 0.3, (n, 3)) + [0.0, 0.0, -0.8]).astype(np.float32)
    d = rng.normal(0, 0.2, (n, 3)) + [0, 0, 1]
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    near, far = np.full(n, 0.01, np.float32), np.full(n, 1.2, np.float32)  # ends before leaving the cube
    tr, td, ta = _targets(n)

    def loss(oo):
        out = f.render(oo, d, near, far)
        return float(((out["rgb"].astype(np.float64) - tr) ** 2).sum() + ((out["depth"] - td) ** 2).sum()
                     + ((out["acc"] - ta) ** 2).sum())

    fwd = f.render(o, d, near, far)
    g = f.backward(o, d, near, far, fwd, *_loss_grads(fwd, tr, td, ta), ray_grad=True).astype(np.float64)
    eps = 1e-3
    for axis in range(3):
        step = np.zeros(3, np.float32)
        step[axis] = eps
        fd = (loss(o + step) - loss(o - step)) / (2 * eps)
        assert abs(fd - g[:, axis].sum()) <= 0.02 * max(1.0, abs(fd)), (axis, fd, g[:, axis].sum())


def test_pose_corrections_apply_and_learn_the_loss_gradient() -> None:
    """Zero corrections change no ray; one step moves each image's correction against the
    gradient of a linear loss, and the common motion of all images is taken out."""
    rng = np.random.default_rng(0)
    o = rng.normal(0, 1, (300, 3)).astype(np.float32)
    d = rng.normal(0, 1, (300, 3))
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    images = rng.integers(0, 3, 300)
    pc = PoseCorrections(4, [0, 1, 2], lr=1e-3)
    o2, d2 = pc.apply(o, d, images)
    assert np.array_equal(o2, o) and np.allclose(d2, d, atol=1e-7)
    # L = sum a . d' + b . o'  with a, b differing per image
    a, b = rng.normal(0, 1, (3, 3)), rng.normal(0, 1, (3, 3))
    grad = np.concatenate([b[images], a[images]], 1).astype(np.float32)
    pc.step(grad, d, images)
    assert np.abs(pc.params[3]).max() == 0.0  # not a training image, not corrected
    np.testing.assert_allclose(pc.params[:3].mean(0), 0.0, atol=1e-15)
    # the direction of a step before the common motion is removed: -sign of the summed gradient
    g_rot = np.zeros((3, 3))
    np.add.at(g_rot, images, np.cross(d.astype(np.float64), a[images]))
    g_t = np.zeros((3, 3))
    np.add.at(g_t, images, b[images])
    raw = -1e-3 * np.sign(np.concatenate([g_rot, g_t], 1))
    np.testing.assert_allclose(pc.params[:3], raw - raw.mean(0), atol=1e-9)
    # the rotation gradient is the loss's derivative: rotate image 0 by a small w, compare
    w = np.array([1e-4, -2e-4, 3e-4])
    pc2 = PoseCorrections(1, [0])
    pc2.params[0, :3] = w
    sel = images == 0
    _, dr = pc2.apply(o[sel], d[sel], np.zeros(sel.sum(), int))
    dl = float(((dr.astype(np.float64) - d[sel]) @ a[0]).sum())
    assert dl == pytest.approx(float(w @ g_rot[0]), rel=1e-2)
    # corrected_c2w turns the camera as the rays turn
    c2w = np.eye(4)
    pc2.params[0, 3:] = [0.1, 0.0, 0.0]
    out = pc2.corrected_c2w(c2w, 0)
    np.testing.assert_allclose(out[:3, 3], [0.1, 0.0, 0.0])
    np.testing.assert_allclose(out[:3, :3] @ np.array([0.0, 0.0, 1.0]), pc2.apply(o[:1], np.array([[0, 0, 1.0]], np.float32),
                                                                                  np.zeros(1, int))[1][0], atol=1e-6)


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory) -> Scene:
    spec = tiny_spec(path=orbit(height=0.45), support=floor(texture="checker"))
    return simulate_and_import(tmp_path_factory.mktemp("tiny"), spec, "tiny", {"holdout": {"every": 5}})


FAST = {"resolution_schedule": [[0, 32], [40, 48]], "batch_rays": 2048, "max_steps": 110, "max_time_s": 600,
        "eval_every_s": 1000.0, "threads": 2, "depth_weight": 0.0, "pose_start": 40}


def test_render_view_uses_a_frames_correction(tiny_scene: Scene) -> None:
    """A checkpoint's corrections move the training views they name, and no other view."""
    f = VoxelField.create(FieldSpec(resolution=17, sh_degree=0), threads=2)
    f.params[:] = np.random.default_rng(0).normal(0, 2, f.params.size).astype(np.float32)
    fr = tiny_scene.frames[0]
    corr = {fr.name: [0.0, 0.01, 0.0, 0.02, 0.0, -0.01]}
    got = render_view(f, tiny_scene, 0, corrections=corr)["rgb"]
    want = render_camera(f, fr.K, corrected_c2w(fr.c2w, corr[fr.name]), fr.width, fr.height)["rgb"]
    plain = render_view(f, tiny_scene, 0)["rgb"]
    assert np.array_equal(got, want) and not np.allclose(got, plain)
    assert np.array_equal(render_view(f, tiny_scene, 1, corrections=corr)["rgb"], render_view(f, tiny_scene, 1)["rgb"])


def test_pose_corrections_stay_small_and_finite_with_exact_poses(tiny_scene: Scene) -> None:
    """The simulator's poses are exact: the learned corrections stay within half a pixel's angle
    and half a voxel (measured 0.05 degrees of a 0.94-degree pixel and 0.0008 of a 0.085 voxel after
    70 steps of refinement), and held-out accuracy is not lost."""
    fmt = tiny_scene.meta.get("format")
    assert not refines_poses("auto", fmt) and refines_poses("on", fmt)
    with pytest.raises(ValueError, match="pose_refinement must be"):
        refines_poses("yes", fmt)
    _, off = train(tiny_scene, make_config("fast", **FAST, pose_refinement="off"), progress=False)
    assert off["pose_refinement"] is None
    fld, on = train(tiny_scene, make_config("fast", **FAST, pose_refinement="on"), progress=False)
    pr = on["pose_refinement"]
    json.dumps(pr)  # a JSON report
    assert len(pr["frames"]) == len(tiny_scene.indices("train"))
    rot = [v["rotation_deg"] for v in pr["frames"].values()]
    trans = [v["translation"] for v in pr["frames"].values()]
    assert np.isfinite(rot).all() and np.isfinite(trans).all() and max(rot) > 0
    fr = tiny_scene.frames[0]
    pixel_deg = np.degrees(2 * np.arctan(fr.width / (2 * fr.K[0, 0]))) / fr.width
    assert pr["rotation_deg"]["max"] < 0.5 * pixel_deg and pr["translation"]["max"] < 0.5 * fld.spec.voxel, pr
    assert on["curve"][-1]["psnr"] > off["curve"][-1]["psnr"] - 0.3, (on["curve"], off["curve"])
