"""The colour camera's offset (nerase.field.rig): its rays, its gradient, the simulator's RGB-D rig
effect, and training that recovers a simulated offset."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_field import random_field
from tiny_scene import floor, orbit, simulate_and_import, tiny_spec

from nerase.camera import camera_rays
from nerase.field.config import fits_rig, make_config
from nerase.field.grid import save_checkpoint
from nerase.field.poses import PoseCorrections, corrected_c2w
from nerase.field.render import render_camera, render_view
from nerase.field.rig import RigOffset, reprojection_error, rig_camera
from nerase.field.train import train
from nerase.io import InputError, read_json
from nerase.scene import Scene
from nerase.sim.effects import colour_offset, depth_camera_pose
from nerase.steps.boost import start_field


def _cameras(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    K = np.array([[50.0, 0.4, 31.5], [0, 52.0, 23.5], [0, 0, 1]])  # a little skew
    c2w = np.tile(np.eye(4), (n, 1, 1))
    c2w[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 1.0, (n, 3))).as_matrix()
    c2w[:, :3, 3] = rng.normal(0, 1.0, (n, 3))
    return K, c2w


def _offset(params) -> RigOffset:
    rig = RigOffset(np.eye(3)[None])
    rig.params[:] = params
    return rig


PARAMS = [0.01, -0.02, 0.015, 0.03, -0.01, 0.02, 0.02]  # about 1.6 degrees, 3.7 cm-ish, focal +2 %


def test_rig_rays_are_the_rays_of_the_offset_camera() -> None:
    """RigOffset.apply turns a given camera's rays into those of rig_camera's colour camera (what
    every render of a view uses), and the zero offset changes nothing."""
    K, c2w = _cameras(3)
    rig = RigOffset(c2w[:, :3, :3])
    rig.params[:] = PARAMS
    for i in range(3):
        o, d, _ = camera_rays(K, c2w[i], 64, 48, dtype=np.float64)
        got_o, got_d, _ = rig.apply(o, d, np.full(len(o), i))
        K2, c2 = rig_camera(K, c2w[i], rig.as_dict())
        want_o, want_d, _ = camera_rays(K2, c2, 64, 48, dtype=np.float64)
        np.testing.assert_allclose(got_o, want_o, atol=1e-6)
        np.testing.assert_allclose(got_d, want_d, atol=1e-6)
        assert np.abs(got_d - d).max() > 0.01  # the offset does move the rays
    zero = RigOffset(c2w[:, :3, :3])
    o, d, _ = camera_rays(K, c2w[1], 64, 48)
    zo, zd, _ = zero.apply(o, d, np.ones(len(o), int))
    np.testing.assert_allclose(zo, o, atol=1e-6)
    np.testing.assert_allclose(zd, d, atol=1e-6)
    first = c2w[0]
    assert rig_camera(K, first, None)[1] is first


def test_rig_gradient_is_the_derivative_of_the_loss() -> None:
    """dL/d(params) of a loss linear in the colour rays, against central differences of the loss
    (the rotation perturbed on the left, as the update composes it), over rays of four cameras."""
    K, c2w = _cameras(4, seed=1)
    rig = RigOffset(c2w[:, :3, :3])
    rig.params[:] = PARAMS
    rays = [camera_rays(K, c2w[i], 16, 12, dtype=np.float64) for i in range(4)]
    o = np.concatenate([r[0] for r in rays])
    d = np.concatenate([r[1] for r in rays])
    img = np.repeat(np.arange(4), 16 * 12)
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=o.shape), rng.normal(size=d.shape)

    def loss(params) -> float:
        r = RigOffset(c2w[:, :3, :3])
        r.params[:] = params
        oo, dd, _ = r.apply(o, d, img)
        return float(np.sum(a * oo.astype(np.float64)) + np.sum(b * dd.astype(np.float64)))

    _, _, cache = rig.apply(o, d, img)
    g = rig.gradient(a, b, cache)
    eps = 1e-3
    base = Rotation.from_rotvec(rig.params[:3])
    for k in range(7):
        plus, minus = rig.params.copy(), rig.params.copy()
        if k < 3:
            e = np.zeros(3)
            e[k] = eps
            plus[:3] = (Rotation.from_rotvec(e) * base).as_rotvec()
            minus[:3] = (Rotation.from_rotvec(-e) * base).as_rotvec()
        else:
            plus[k] += eps
            minus[k] -= eps
        fd = (loss(plus) - loss(minus)) / (2 * eps)
        assert g[k] == pytest.approx(fd, rel=2e-2, abs=0.05), (k, g[k], fd)
    assert np.abs(g).max() > 1.0


def test_an_adam_step_turns_the_offset_on_the_left_and_poses_compose_after_it() -> None:
    """A step composes its rotation on the left of the current one (the gradient's perturbation);
    training's rays (the offset, then each image's correction) are the rays of render_view's camera
    (rig_camera, then corrected_c2w)."""
    K, c2w = _cameras(2, seed=3)
    rig = RigOffset(c2w[:, :3, :3], lr=1e-2)
    rig.params[:] = PARAMS
    o, d, _ = camera_rays(K, c2w[0], 8, 6, dtype=np.float64)
    img = np.zeros(len(o), int)
    _, _, cache = rig.apply(o, d, img)
    rng = np.random.default_rng(5)
    go, gd = rng.normal(size=o.shape), rng.normal(size=d.shape)
    g = rig.gradient(go, gd, cache)
    before = Rotation.from_rotvec(rig.params[:3])
    rig.step(go, gd, cache)
    delta = -1e-2 * g / (np.abs(g) + 1e-12)  # Adam's first step: lr times the gradient's sign
    want = (Rotation.from_rotvec(delta[:3]) * before).as_rotvec()
    np.testing.assert_allclose(rig.params[:3], want, atol=1e-12)
    np.testing.assert_allclose(rig.params[3:], np.array(PARAMS[3:]) + delta[3:], atol=1e-12)
    corr = PoseCorrections(2, [0, 1])
    corr.params[0] = [0.02, -0.01, 0.03, 0.05, 0.0, -0.02]
    ro, rd, _ = rig.apply(o, d, img)
    to, td = corr.apply(ro, rd, img)
    K2, c2 = rig_camera(K, c2w[0], rig.as_dict())
    wo, wd, _ = camera_rays(K2, corrected_c2w(c2, corr.params[0]), 8, 6, dtype=np.float64)
    np.testing.assert_allclose(to, wo, atol=1e-5)
    np.testing.assert_allclose(td, wd, atol=1e-5)


def test_rig_choice_and_report() -> None:
    assert fits_rig("auto", "sensor") and not fits_rig("auto", "estimated") and not fits_rig("auto", None)
    assert fits_rig("on", None) and not fits_rig("off", "sensor")
    with pytest.raises(ValueError, match="rig_offset must be"):
        make_config("balanced", rig_offset="sometimes")
    assert make_config("balanced", rig_offset=True).rig_offset == "on"  # YAML's bare on
    rep = _offset(PARAMS).summary(scale=0.5)
    json.dumps(rep)
    assert rep["rotation_deg"] == pytest.approx(np.degrees(np.linalg.norm(PARAMS[:3])))
    assert rep["translation_source_units"] == pytest.approx([0.06, -0.02, 0.04])
    assert rep["focal_scale"] == pytest.approx(np.exp(0.02))


TRUE_OFFSET = {"rotation_deg": [0.8, -1.0, 0.4], "translation_m": [0.03, 0.0, -0.01]}


def test_simulated_rig_writes_the_depth_cameras_poses(tmp_path) -> None:
    """With colour_offset the written pose is the colour camera's true pose times T^-1, T the
    offset: the colour camera is the written pose's camera moved by T in its own axes, on the free
    sweep too; pose_noise then perturbs that written pose."""
    from nerase.sim.render import simulate

    spec = tiny_spec(frames=3, effects={"colour_offset": TRUE_OFFSET}, free_sweep={"frames": 2})
    simulate(spec, tmp_path / "capture", tmp_path / "gt", progress=False)
    truth = read_json(tmp_path / "gt" / "cameras.json")
    T = colour_offset(TRUE_OFFSET)
    assert np.degrees(np.linalg.norm(Rotation.from_matrix(T[:3, :3]).as_rotvec())) == pytest.approx(1.34, abs=0.01)
    for fr in truth["frames"]:
        true_c2w = np.asarray(fr["c2w"], float)
        written = np.loadtxt(tmp_path / "capture" / f"{fr['name']}.pose.txt")
        np.testing.assert_allclose(written @ T, true_c2w, atol=1e-9)
        np.testing.assert_allclose(written, depth_camera_pose(true_c2w, TRUE_OFFSET), atol=1e-12)
        assert np.linalg.norm(written[:3, 3] - true_c2w[:3, 3]) == pytest.approx(np.hypot(0.03, 0.01), abs=1e-9)
    assert sum(fr["name"].startswith("a-free-") for fr in truth["frames"]) == 2  # the free sweep's too
    # pose noise perturbs the written (depth camera's) pose: the offset still holds to within it
    noisy = tiny_spec(frames=2, effects={"colour_offset": TRUE_OFFSET, "pose_noise": {"rot_deg": 0.0, "trans_m": 1e-3}})
    simulate(noisy, tmp_path / "ncap", tmp_path / "ngt", progress=False)
    for fr in read_json(tmp_path / "ngt" / "cameras.json")["frames"]:
        written = np.loadtxt(tmp_path / "ncap" / f"{fr['name']}.pose.txt")
        moved = np.linalg.norm(written[:3, 3] - depth_camera_pose(np.asarray(fr["c2w"], float), TRUE_OFFSET)[:3, 3])
        assert 0 < moved < 1e-2
        np.testing.assert_allclose(written[:3, :3], depth_camera_pose(np.asarray(fr["c2w"], float), TRUE_OFFSET)[:3, :3],
                                   atol=1e-12)


FAST = {"resolution_schedule": [[0, 32], [40, 48]], "batch_rays": 2048, "max_steps": 160, "max_time_s": 600,
        "eval_every_s": 1000.0, "threads": 2, "pose_start": 40, "rig_lr": 1e-3}


@pytest.fixture(scope="module")
def rig_scene(tmp_path_factory) -> Scene:
    spec = tiny_spec("tinyrig", frames=12, path=orbit(height=0.45), support=floor(texture="checker"),
                     effects={"colour_offset": TRUE_OFFSET})
    return simulate_and_import(tmp_path_factory.mktemp("rig"), spec, "tinyrig", {"holdout": {"every": 4}})


def _offset_of(T: np.ndarray, scale: float) -> dict:
    """The offset form of a 4x4 colour-from-depth transform in the capture's units."""
    return {"rotvec": Rotation.from_matrix(T[:3, :3]).as_rotvec().tolist(), "translation": (T[:3, 3] * scale).tolist(),
            "log_focal": 0.0}


def test_training_recovers_a_simulated_colour_camera_offset(rig_scene: Scene) -> None:
    """On a capture whose photos are 1.3 degrees and 3 cm off the given poses (the photos' surface
    points land over a pixel from where the given poses put them, after the best motion of the
    scene), 120 steps of the offset on a coarse field take most of that away (measured 1.15 -> 0.49
    px; on the demo's room at 2000 steps 3.43 -> 0.44: docs/field.md)."""
    T = colour_offset(TRUE_OFFSET)
    before = reprojection_error(rig_scene, T, None)
    assert before > 1.0 and reprojection_error(rig_scene, T, _offset_of(T, rig_scene.scale)) < 1e-3
    fld, on = train(rig_scene, make_config("fast", **FAST, rig_offset="auto"), progress=False)  # sensor depth
    rep = on["rig_offset"]
    json.dumps(rep)
    after = reprojection_error(rig_scene, T, rep)
    assert after < 0.6 * before, (before, after, rep)


def test_views_render_through_the_offset_and_boosting_refuses_it(rig_scene: Scene, tmp_path) -> None:
    """render_view puts a checkpoint's offset on every view (held out too), before the view's own
    correction; boosting, whose walked views start at the given poses, refuses such a field."""
    fld = random_field(resolution=9)
    off = _offset_of(colour_offset(TRUE_OFFSET), rig_scene.scale)
    i = rig_scene.indices("eval")[0]
    f = rig_scene.frames[i]
    K2, c2 = rig_camera(f.K, f.c2w, off)
    got = render_view(fld, rig_scene, i, rig=off)["rgb"]
    assert np.array_equal(got, render_camera(fld, K2, c2, f.width, f.height)["rgb"])
    assert not np.allclose(got, render_view(fld, rig_scene, i)["rgb"])
    corr = {f.name: [0.01, 0.0, 0.0, 0.0, 0.02, 0.0]}
    both = render_view(fld, rig_scene, i, corrections=corr, rig=off)["rgb"]
    assert np.array_equal(both, render_camera(fld, K2, corrected_c2w(c2, corr[f.name]), f.width, f.height)["rgb"])
    save_checkpoint(tmp_path / "f.pt", fld, {"train_config": asdict(make_config("fast")), "rig_offset": off})
    with pytest.raises(InputError, match="rig_offset"):
        start_field(tmp_path / "f.pt")
