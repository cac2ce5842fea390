"""The voxel field: analytic gradients, numerical hard cases, skip box, overfitting, checkpoints."""

from __future__ import annotations

import copy
import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from tiny_scene import floor, orbit, simulate_and_import, tiny_spec

from nerase.camera import FAR_T, NEAR_T, camera_rays
from nerase.field.appearance import AppearanceCodes
from nerase.field.config import TrainConfig, make_config, scene_background
from nerase.field.evaluate import evaluate
from nerase.field.grid import FieldSpec, VoxelField, load_checkpoint, save_checkpoint
from nerase.field.ray_bank import RayBank
from nerase.field.render import render_camera, render_view
from nerase.field.torch_field import TorchVoxelField, distortion, render_torch
from nerase.field.train import lr_scale, train
from nerase.io import InputError
from nerase.metrics import psnr
from nerase.scene import Scene

RNG = np.random.default_rng(0)


def random_field(resolution=9, shift=-2.0, scale=1.0, background=(0.3, 0.6, 0.9), t_stop=0.0) -> VoxelField:
    spec = FieldSpec(resolution=resolution, sh_degree=1, density_shift=shift, t_stop=t_stop,
                     background=list(background), max_samples=100000)
    f = VoxelField.create(spec, threads=2)
    f.params[:] = np.random.default_rng(1).normal(0, scale, f.params.size).astype(np.float32)
    return f


def rays(n=48, origin=(0.0, 0.0, -1.5)):
    rng = np.random.default_rng(2)
    o = (np.asarray(origin) + rng.normal(0, 0.2, (n, 3))).astype(np.float32)
    d = rng.normal(0, 0.3, (n, 3)) + [0, 0, 1]
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    return o, d, np.full(n, NEAR_T, np.float32), np.full(n, FAR_T, np.float32)


@pytest.mark.parametrize("frame", [None, ([0.05, 0.1, -0.1], 0.7)], ids=["default_frame", "fitted_frame"])
@pytest.mark.parametrize("channel_kind", ["density", "color"])
def test_analytic_gradients_match_finite_differences(channel_kind: str, frame) -> None:
    """Also in a fitted grid frame (FieldSpec center / half): rays and depths scale by ``half``."""
    f = random_field()
    if frame is not None:
        f.spec.center, f.spec.half = frame
    o, d, near, far = rays()
    rng = np.random.default_rng(3)
    tr, td, ta = rng.random((len(o), 3)), rng.random(len(o)) * 3, rng.random(len(o))

    def loss(out):
        return float(((out["rgb"].astype(np.float64) - tr) ** 2).sum() + ((out["depth"] - td) ** 2).sum()
                     + ((out["acc"] - ta) ** 2).sum())

    fwd = f.render(o, d, near, far)
    f.backward(o, d, near, far, fwd, 2 * (fwd["rgb"] - tr), 2 * (fwd["depth"] - td), 2 * (fwd["acc"] - ta))
    grad = f.gbufs.sum(0).astype(np.float64)
    ch = np.arange(grad.size) % f.spec.channels
    sel = np.where((ch == 0) if channel_kind == "density" else (ch > 0), np.abs(grad), 0.0)
    p0 = f.params.copy()
    for i in np.argsort(-sel)[:5]:
        eps = 1e-2
        f.params[:] = p0
        f.params[i] += eps
        lp = loss(f.render(o, d, near, far))
        f.params[:] = p0
        f.params[i] -= eps
        lm = loss(f.render(o, d, near, far))
        fd = (lp - lm) / (2 * eps)
        assert abs(fd - grad[i]) <= 2e-3 * max(1.0, abs(fd)), (i, fd, grad[i])


def test_accumulation_bounded_and_weights_consistent() -> None:
    f = random_field(scale=2.0)
    o, d, near, far = rays(200)
    out = f.render(o, d, near, far)
    assert np.all(out["acc"] >= 0) and np.all(out["acc"] <= 1 + 1e-6)
    # with a black background, colour is a convex combination scaled by the opacity
    f.spec.background = [0.0, 0.0, 0.0]
    out = f.render(o, d, near, far)
    assert np.all(out["rgb"] <= out["acc"][:, None] + 1e-5)


def test_huge_densities_stay_finite_forward_and_backward() -> None:
    f = random_field()
    f.params[0 :: f.spec.channels] = 1e30  # softplus(1e30) overflows nothing: it returns the input
    o, d, near, far = rays()
    out = f.render(o, d, near, far)
    assert all(np.isfinite(v).all() for v in out.values())
    np.testing.assert_allclose(out["acc"], 1.0, atol=1e-6)
    f.backward(o, d, near, far, out, np.ones((len(o), 3), np.float32), np.ones(len(o), np.float32),
               np.ones(len(o), np.float32))
    assert np.isfinite(f.gbufs).all()


def test_zero_length_and_grazing_rays() -> None:
    f = random_field()
    o, d, near, far = rays(10)
    out = f.render(o, d, near, near)  # zero length: nothing rendered but the background
    np.testing.assert_allclose(out["acc"], 0.0)
    np.testing.assert_allclose(out["rgb"], np.tile([0.3, 0.6, 0.9], (10, 1)), atol=1e-6)
    # grazing: directions almost inside a grid plane, origin on a vertex plane
    g = np.array([[1.0, 1e-9, 0.0], [0.0, 1.0, 1e-12], [1e-7, 0.0, 1.0]], np.float32)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    og = np.array([[-1.5, 0.0, 0.0], [0.0, -1.5, 0.5], [0.25, 0.25, -1.5]], np.float32)
    out = f.render(og, g, np.zeros(3, np.float32), np.full(3, FAR_T, np.float32))
    assert all(np.isfinite(v).all() for v in out.values())


def test_skip_box_renders_what_is_behind_and_handles_camera_inside() -> None:
    spec = FieldSpec(resolution=33, sh_degree=0, density_shift=0.0, background=[0.0, 0.0, 0.0])
    f = VoxelField.create(spec, threads=2)
    grid = f.params.reshape(33, 33, 33, spec.channels)
    xs = np.linspace(-2, 2, 33)
    X, Y, Z = np.meshgrid(xs, xs, xs, indexing="ij")
    blob = (np.abs(X) < 0.25) & (np.abs(Y) < 0.25) & (np.abs(Z) < 0.25)
    wall = np.abs(Z - 0.9) < 0.1
    grid[..., 0] = np.where(blob | wall, 40.0, -40.0)
    grid[..., 1:] = np.where(blob, 5.0, -5.0)[..., None]  # blob bright (sigmoid(5 * SH_C0)), wall dark
    K = np.array([[40.0, 0, 15.5], [0, 40.0, 15.5], [0, 0, 1]])
    c2w = np.eye(4)
    c2w[2, 3] = -1.5
    box = (np.zeros(3), np.eye(3), np.full(3, 0.3))
    plain = render_camera(f, K, c2w, 32, 32)
    skipped = render_camera(f, K, c2w, 32, 32, boxes=[box])
    centre = (16, 16)
    assert plain["rgb"][centre].mean() > 0.6  # the blob
    assert skipped["rgb"][centre].mean() < 0.6 and skipped["acc"][centre] > 0.9  # the wall behind it
    assert skipped["depth"][centre] > plain["depth"][centre] + 0.8  # wall at z~0.8 vs blob face at z=-0.25
    corner = (0, 0)  # rays missing the box are unchanged
    np.testing.assert_allclose(skipped["rgb"][corner], plain["rgb"][corner], atol=1e-6)
    # a camera inside the box: its rays start at the box exit, so the blob is not seen
    c2w_in = np.eye(4)
    c2w_in[2, 3] = -0.28
    inside = render_camera(f, K, c2w_in, 32, 32, boxes=[box])
    assert np.isfinite(inside["rgb"]).all() and inside["rgb"][centre].mean() < 0.6
    # rendering only some pixels gives exactly those pixels of the full render, zeros elsewhere
    sel = np.zeros((32, 32), bool)
    sel[10:20, 12:25] = True
    part = render_camera(f, K, c2w, 32, 32, boxes=[box], pixels=sel)
    for k in ("rgb", "depth", "acc"):
        np.testing.assert_allclose(part[k][sel], skipped[k][sel], atol=1e-6)
        assert part[k].shape == skipped[k].shape and not part[k][~sel].any()
    empty = render_camera(f, K, c2w, 32, 32, pixels=np.zeros((32, 32), bool))
    assert not empty["rgb"].any() and empty["acc"].shape == (32, 32)


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory) -> Scene:
    spec = tiny_spec(path=orbit(height=0.45), support=floor(texture="plain"))
    return simulate_and_import(tmp_path_factory.mktemp("tiny"), spec, "tiny", {"holdout": {"every": 5}})


FAST = {"resolution_schedule": [[0, 32], [60, 48]], "batch_rays": 1024, "max_steps": 150, "max_time_s": 60,
        "eval_every_s": 1000.0, "threads": 2}


def test_tiny_scene_overfits(tiny_scene: Scene, tmp_path: Path) -> None:
    cfg = make_config("fast", **FAST)
    fld, rep = train(tiny_scene, cfg, checkpoint=tmp_path / "f.pt", curve_csv=tmp_path / "c.csv", progress=False)
    i = tiny_scene.indices("train")[0]
    out = render_view(fld, tiny_scene, i)
    assert psnr(out["rgb"], tiny_scene.image(i)) > 20.0
    assert rep["depth_supervision"] and rep["curve"] and (tmp_path / "c.csv").read_text().startswith("step,")
    assert np.isfinite(fld.params).all()
    # checkpoint round trip: identical renders
    fld2, extra = load_checkpoint(tmp_path / "f.pt", threads=2)
    np.testing.assert_array_equal(render_view(fld2, tiny_scene, i)["rgb"], out["rgb"])
    assert extra["normalization"]["scale"] == tiny_scene.scale
    assert not (tmp_path / "f.pt.last_good").exists()


def test_training_is_deterministic(tiny_scene: Scene) -> None:
    cfg = make_config("fast", **{**FAST, "max_steps": 20})
    a, _ = train(tiny_scene, cfg, progress=False)
    b, _ = train(tiny_scene, cfg, progress=False)
    np.testing.assert_array_equal(a.params, b.params)


def test_nan_loss_stops_with_step_and_keeps_last_good(tiny_scene: Scene, tmp_path: Path, monkeypatch) -> None:
    original = VoxelField.adam

    def poisoned(self, cfg, lr_scale=1.0):
        n = original(self, cfg, lr_scale)
        if self.opt_step == 8:
            self.params[:] = np.nan
        return n

    monkeypatch.setattr(VoxelField, "adam", poisoned)
    cfg = make_config("fast", **{**FAST, "eval_at_s": [1e-9, 2e-9, 3e-9], "max_steps": 50})
    with pytest.raises(FloatingPointError, match=r"step 8: training loss is nan .*parameters contain NaN.*last_good"):
        train(tiny_scene, cfg, checkpoint=tmp_path / "f.pt", progress=False)
    fld, extra = load_checkpoint(tmp_path / "f.pt.last_good")
    assert np.isfinite(fld.params).all() and extra["step"] <= 7
    assert not (tmp_path / "f.pt").exists()


def test_estimated_depth_supervises_only_when_asked(tiny_scene: Scene) -> None:
    """depth_supervision auto: the capture's own depth supervises, estimated depth does not, on an
    orbit as on a forward-facing capture (it cost held-out PSNR on fox's half orbit and on the
    statue; docs/depth.md); on: any depth; off: none. Same rays either way. The training report
    says how the cameras face."""
    estimated = copy.copy(tiny_scene)
    estimated.depth_origin = "estimated"
    # the orbit's training frames near the first one's view: a forward-facing capture
    axis0 = tiny_scene.frames[tiny_scene.indices("train")[0]].c2w[:3, 2]
    near0 = [i for i in tiny_scene.indices("train") if tiny_scene.frames[i].c2w[:3, 2] @ axis0 > np.cos(np.radians(30))]
    forward = copy.copy(estimated)
    forward.frames = [f if f.split != "train" or i in near0 else replace(f, split="eval") for i, f in enumerate(forward.frames)]
    assert 2 <= len(near0) < len(tiny_scene.indices("train"))
    cfg = make_config("fast", **{**FAST, "max_steps": 3})
    runs = {(origin, choice): train(scene, replace(cfg, depth_supervision=choice), progress=False)[1]
            for origin, scene in (("sensor", tiny_scene), ("estimated", estimated)) for choice in ("auto", "on", "off")}
    assert {k: r["depth_supervision"] for k, r in runs.items()} == {
        ("sensor", "auto"): True, ("sensor", "on"): True, ("sensor", "off"): False,
        ("estimated", "auto"): False, ("estimated", "on"): True, ("estimated", "off"): False,
    }
    assert not runs["estimated", "auto"]["cameras"]["faces_forward"]
    ahead = {choice: train(forward, replace(cfg, depth_supervision=choice), progress=False)[1] for choice in ("auto", "on")}
    assert ahead["auto"]["cameras"]["faces_forward"] and ahead["auto"]["cameras"]["axis_spread_deg"] < 30
    assert not ahead["auto"]["depth_supervision"] and ahead["on"]["depth_supervision"]
    assert len({r["rays"] for r in runs.values()}) == 1
    with pytest.raises(ValueError, match="depth_supervision must be auto, on or off"):
        make_config("fast", depth_supervision="sometimes")
    # YAML's bare on / off
    assert make_config("fast", depth_supervision=True).depth_supervision == "on"
    assert make_config("fast", depth_supervision=False).depth_supervision == "off"


def test_exclude_mask_drops_object_rays(tiny_scene: Scene) -> None:
    idx = tiny_scene.indices("train")
    full = RayBank.from_scene(tiny_scene, idx)
    masked = RayBank.from_scene(tiny_scene, idx, exclude_mask=True)
    n_mask = sum(int(tiny_scene.mask(i).sum()) for i in idx)
    assert n_mask > 0 and len(full) - len(masked) == n_mask


def test_cameras_that_see_nothing_of_the_box_are_an_error(tiny_scene: Scene, tmp_path: Path) -> None:
    bad = tmp_path / "scene"
    shutil.copytree(tiny_scene.root, bad)
    meta = json.loads((bad / "cameras.json").read_text())
    for fr in meta["frames"]:  # every camera far away, looking away from the scene
        fr["c2w"] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 50.0], [0, 0, 0, 1]]
    (bad / "cameras.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="no training camera sees any part of the scene box"):
        train(Scene(bad), make_config("fast", **FAST), progress=False)


def test_the_rates_decay_over_the_schedule_then_hold_while_time_is_left() -> None:
    """A preset's step cap is no budget (the time is): its rates decay over ``lr_decay_steps`` and
    then hold at the final ratio; a run by steps (``max_steps`` below it) decays over its own steps,
    as every run did before the cap was lifted."""
    bal = make_config("balanced")
    assert bal.max_steps >= 3 * bal.lr_decay_steps  # the time budget, not the cap, ends it on 2 cores
    assert lr_scale(bal, 0) == 1.0
    assert lr_scale(bal, bal.lr_decay_steps // 2) == pytest.approx(bal.lr_final_ratio ** 0.5)
    assert lr_scale(bal, bal.lr_decay_steps) == lr_scale(bal, 2 * bal.lr_decay_steps) == pytest.approx(bal.lr_final_ratio)
    by_steps = make_config("balanced", max_steps=900, max_time_s=3600)
    for step in (0, 300, 899):
        assert lr_scale(by_steps, step) == pytest.approx(by_steps.lr_final_ratio ** (step / 900))
    q = make_config("quality")
    assert q.lr_decay_steps == 2 * bal.lr_decay_steps and q.max_steps > q.lr_decay_steps
    assert lr_scale(q, q.lr_decay_steps) == pytest.approx(q.lr_final_ratio)


def test_unknown_options_and_presets_are_errors() -> None:
    with pytest.raises(ValueError, match="unknown preset"):
        make_config("turbo")
    with pytest.raises(ValueError, match="unknown field options: bogus"):
        make_config("fast", bogus=1)


def test_world_scale_1e4_trains_in_float32(tmp_path: Path) -> None:
    """A scene far from the origin normalizes into the unit box; float32 rays stay accurate."""
    spec = tiny_spec(frames=6, path=orbit(height=0.45), support=floor(origin=[1.0e4, -2.0e4, 5.0e3], tilt_deg=15.0))
    scene = simulate_and_import(tmp_path, spec, "far")
    bank = RayBank.from_scene(scene, scene.indices("train"))
    assert np.abs(bank.origins).max() <= 1.0 + 1e-6 and np.isfinite(bank.depth).all()
    cfg = make_config("fast", **{**FAST, "max_steps": 40})
    fld, rep = train(scene, cfg, progress=False)
    assert np.isfinite(rep["final_loss"]) and np.isfinite(fld.params).all()


def test_appearance_codes_recover_per_image_exposure() -> None:
    rng = np.random.default_rng(4)
    gains = np.array([0.6, 1.0, 1.4])
    codes = AppearanceCodes(3, lr=1e-2)
    for _ in range(1500):
        img = rng.integers(0, 3, 512)
        rgb = rng.random((512, 3)).astype(np.float32)
        target = rgb * gains[img, None]
        out = codes.apply(rgb, img)
        codes.backward(rgb, img, 2 * (out - target) / out.size)
    a, b = codes.matrices(np.arange(3))
    np.testing.assert_allclose(np.diagonal(a, axis1=1, axis2=2), np.repeat(gains[:, None], 3, 1), atol=0.03)
    assert np.abs(b).max() < 0.03


def test_appearance_gradient_to_colour_is_the_transpose() -> None:
    codes = AppearanceCodes(2, lr=0.0)
    codes.params[1, :9] = np.random.default_rng(5).normal(0, 0.2, 9)
    rgb = np.random.default_rng(6).random((4, 3)).astype(np.float32)
    img = np.array([0, 1, 1, 0])
    g = np.random.default_rng(7).random((4, 3)).astype(np.float32)
    grad_rgb = codes.backward(rgb, img, g)
    a, _ = codes.matrices(img)
    np.testing.assert_allclose(grad_rgb, np.einsum("nji,nj->ni", a, g), rtol=1e-6)


def test_training_views_are_scored_through_their_appearance_codes(tiny_scene: Scene, tmp_path: Path) -> None:
    """A photo taken darker (its exposure at 0.6): training with appearance codes fits the drift into
    the photo's code and the field keeps the scene's colour, so the render step scores that training
    view through its code (the fit: far above the field's own colour against the darker photo) and
    the held-out views through none; the rendered images stay the field's colour."""
    from PIL import Image

    from nerase.steps.render import render_scene_views

    root = tmp_path / "scene"
    shutil.copytree(tiny_scene.root, root)
    scene = Scene(root)
    k = scene.indices("train")[1]
    dark = np.round(scene.image(k) * 0.6).astype(np.uint8)
    Image.fromarray(dark).save(root / scene.frames[k].image)
    cfg = make_config("fast", **{**FAST, "appearance": True, "appearance_lr": 1e-2})
    train(scene, cfg, checkpoint=tmp_path / "f.pt", progress=False)
    rep = render_scene_views(root, tmp_path / "f.pt", tmp_path / "r", threads=2)
    view = {v["name"]: v for v in rep["views"]}
    f = scene.frames[k]
    assert view[f.name]["appearance"] and not any(v["appearance"] for v in rep["views"] if v["split"] == "eval")
    own = np.asarray(Image.open(tmp_path / "r" / "rgb" / f"{f.name}.png")).astype(np.float32) / 255
    raw = psnr(own, dark)  # the field's own colour against the darker photo
    assert view[f.name]["psnr"] > raw + 3.0, (view[f.name]["psnr"], raw)  # measured 32.29 against 16.60


def test_torch_reference_matches_the_kernels_forward_and_backward() -> None:
    """The torch implementation (the CUDA path) renders and differentiates like the kernels."""
    f = random_field(resolution=9, t_stop=0.0)
    o, d, near, far = rays(32)
    fwd = f.render(o, d, near, far)
    p = torch.tensor(f.params, dtype=torch.float64, requires_grad=True)
    t = {k: torch.tensor(v, dtype=torch.float64) for k, v in (("o", o), ("d", d), ("n", near), ("f", far))}
    ref = render_torch(p, f.spec, t["o"], t["d"], t["n"], t["f"])
    np.testing.assert_allclose(ref["rgb"].detach().numpy(), fwd["rgb"], atol=2e-4)
    np.testing.assert_allclose(ref["acc"].detach().numpy(), fwd["acc"], atol=2e-4)
    np.testing.assert_allclose(ref["depth"].detach().numpy(), fwd["depth"], atol=2e-3, rtol=1e-3)
    g_rgb = np.random.default_rng(8).random((len(o), 3)).astype(np.float32)
    g_d = np.random.default_rng(9).random(len(o)).astype(np.float32)
    torch.autograd.backward([ref["rgb"], ref["depth"]], [torch.tensor(g_rgb, dtype=torch.float64),
                                                         torch.tensor(g_d, dtype=torch.float64)])
    f.backward(o, d, near, far, fwd, g_rgb, g_d, np.zeros(len(o), np.float32))
    ours = f.gbufs.sum(0)
    theirs = p.grad.numpy()
    scale = np.abs(theirs).max()
    assert np.abs(ours - theirs).max() < 2e-3 * scale


def test_empty_cells_skipped_whole_keep_every_sample_a_step_by_step_march_takes() -> None:
    """The march skips the rest of an empty occupancy cell inside the unit cube at once: the samples
    it keeps are the torch reference's (which marches every step and drops those in empty cells),
    with rays along the grid's axes (a sample on a cell's face), diagonal and grazing ones."""
    f = random_field(resolution=33, t_stop=0.0)
    rng = np.random.default_rng(4)
    f.occ = (rng.random(f.occ.shape) < 0.3).astype(np.uint8)  # 70 % of the cells empty, scattered
    o, d, near, far = rays(40)
    axis = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.577350, 0.577350, 0.577350],
                     [1.0, 1e-7, 0.0], [0.0, -1.0, 1e-9]], np.float32)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    o = np.concatenate([o, np.array([[0.0, 0.0, -0.99], [-0.99, 0.25, 0.0], [0.1, -0.99, 0.3], [-0.6, -0.6, -0.6],
                                     [-0.99, 0.5, 0.125], [0.5, 0.99, -0.99]], np.float32)])
    d = np.concatenate([d, axis])
    near, far = np.full(len(o), NEAR_T, np.float32), np.full(len(o), FAR_T, np.float32)
    fwd = f.render(o, d, near, far)
    t = {k: torch.tensor(v, dtype=torch.float64) for k, v in (("o", o), ("d", d), ("n", near), ("f", far))}
    ref = render_torch(torch.tensor(f.params, dtype=torch.float64), f.spec, t["o"], t["d"], t["n"], t["f"],
                       occ=torch.from_numpy(f.occ))
    assert 0.05 < fwd["acc"].mean() < 0.95  # the empty cells matter
    np.testing.assert_allclose(ref["rgb"].numpy(), fwd["rgb"], atol=2e-4)
    np.testing.assert_allclose(ref["acc"].numpy(), fwd["acc"], atol=2e-4)
    np.testing.assert_allclose(ref["depth"].numpy(), fwd["depth"], atol=2e-3, rtol=1e-3)


def test_distortion_is_the_double_sum_and_its_hard_cases() -> None:
    """The O(S) distortion equals its definition; a single sample has only its own interval's
    term; no weight, no distortion; weights far apart cost more than the same weights close."""
    rng = np.random.default_rng(11)
    w = torch.tensor(rng.random((5, 7)) / 7, dtype=torch.float64)
    s = torch.tensor(np.sort(rng.random((5, 7)) * 3, axis=1), dtype=torch.float64)
    ds = torch.tensor(rng.random((5, 7)) * 0.1, dtype=torch.float64)
    pair = (w[:, :, None] * w[:, None, :] * (s[:, :, None] - s[:, None, :]).abs()).sum((1, 2))
    np.testing.assert_allclose(distortion(w, s, ds).numpy(), (pair + (w * w * ds).sum(1) / 3).numpy(), rtol=1e-12)
    one = torch.tensor([[0.9]], dtype=torch.float64)
    assert float(distortion(one, torch.tensor([[2.0]], dtype=torch.float64), torch.tensor([[0.3]], dtype=torch.float64))) \
        == pytest.approx(0.81 * 0.3 / 3)
    assert float(distortion(torch.zeros(1, 4), torch.arange(4.0)[None], torch.ones(1, 4))) == 0.0
    two = torch.tensor([[0.5, 0.5]], dtype=torch.float64)
    near_, far_ = (torch.tensor([[1.0, x]], dtype=torch.float64) for x in (1.1, 3.0))
    assert float(distortion(two, far_, torch.zeros(1, 2))) > float(distortion(two, near_, torch.zeros(1, 2)))


@pytest.mark.parametrize("t_stop", [0.0, 0.3], ids=["whole_ray", "early_stop"])
def test_distortion_kernels_match_torch_autograd(t_stop: float) -> None:
    """The kernels' distortion and its gradient (one pass, from the forward's totals): alone, against
    torch autograd of the reference renderer (whole rays) and against finite differences of the
    kernels' own forward on several densities (rays stopped early too)."""
    f = random_field(resolution=9, t_stop=t_stop)
    o, d, near, far = rays(32)
    fwd = f.render(o, d, near, far, distortion=True)
    if t_stop > 0:  # the rays really stop early here
        whole = random_field(resolution=9, t_stop=0.0).render(o, d, near, far)
        assert (fwd["samples"] < whole["samples"]).mean() > 0.5
    assert np.isfinite(fwd["distortion"]).all() and (fwd["distortion"] >= 0).all() and fwd["distortion"].max() > 0
    g_dist = np.random.default_rng(12).random(len(o)).astype(np.float32)
    zero = np.zeros(len(o), np.float32)
    f.backward(o, d, near, far, fwd, np.zeros((len(o), 3), np.float32), zero, zero, grad_dist=g_dist)
    g = f.gbufs.sum(0)
    if t_stop == 0.0:  # the reference marches every ray to its end
        p = torch.tensor(f.params, dtype=torch.float64, requires_grad=True)
        t = {k: torch.tensor(v, dtype=torch.float64) for k, v in (("o", o), ("d", d), ("n", near), ("f", far))}
        ref = render_torch(p, f.spec, t["o"], t["d"], t["n"], t["f"])
        np.testing.assert_allclose(ref["distortion"].detach().numpy(), fwd["distortion"], rtol=2e-3, atol=1e-5)
        torch.autograd.backward([ref["distortion"]], [torch.tensor(g_dist, dtype=torch.float64)])
        theirs = p.grad.numpy()
        assert np.abs(g - theirs).max() < 2e-3 * np.abs(theirs).max()
        assert np.abs(g[:: f.spec.channels]).max() > 0 and not g[1 :: f.spec.channels].any()  # densities only
    dens = np.abs(g[:: f.spec.channels])
    h = 1e-2
    for k in np.argsort(-dens)[:4] * f.spec.channels:  # the four densities most used
        vals = []
        for sign in (1, -1):
            f.params[k] += sign * h
            vals.append(float((f.render(o, d, near, far, distortion=True)["distortion"].astype(np.float64)
                               * g_dist).sum()))
            f.params[k] -= sign * h
        assert (vals[0] - vals[1]) / (2 * h) == pytest.approx(float(g[k]), rel=0.05, abs=1e-3 * float(dens.max()))
    with pytest.raises(ValueError, match="distortion"):
        f.backward(o, d, near, far, f.render(o, d, near, far), np.zeros((len(o), 3), np.float32), zero, zero,
                   grad_dist=g_dist)


def test_torch_backend_differentiates_the_distortion_like_the_kernels() -> None:
    f = random_field(resolution=9, t_stop=0.0)
    o, d, near, far = rays(32)
    g_dist = np.random.default_rng(13).random(len(o)).astype(np.float32)
    zero = np.zeros(len(o), np.float32)
    f.backward(o, d, near, far, f.render(o, d, near, far, distortion=True), np.zeros((len(o), 3), np.float32), zero,
               zero, grad_dist=g_dist)
    tf = TorchVoxelField(f.spec, device="cpu")
    with torch.no_grad():
        tf.tparams.copy_(torch.from_numpy(f.params))
    fwd = tf.render_for_training(o, d, near, far, distortion=True)
    np.testing.assert_allclose(fwd["distortion"], f.render(o, d, near, far, distortion=True)["distortion"],
                               rtol=2e-3, atol=1e-5)
    tf.backward(o, d, near, far, fwd, np.zeros((len(o), 3), np.float32), zero, zero, grad_dist=g_dist)
    ours, theirs = f.gbufs.sum(0), tf.tparams.grad.numpy()
    assert np.abs(ours - theirs).max() < 2e-3 * np.abs(theirs).max()


def test_distortion_loss_trains_and_concentrates_the_weights(tiny_scene: Scene) -> None:
    """With the loss on, training stays finite and the training rays' mean distortion ends lower
    than without it (measured after 60 steps: 0.802 at weight 1.0 against 0.855 without; 0.850 at
    0.1: most of this tiny scene's rays end on the far background shell)."""
    out = {}
    for w in (0.0, 1.0):
        cfg = make_config("fast", **{**FAST, "max_steps": 60, "distortion_weight": w})
        fld, rep = train(tiny_scene, cfg, progress=False)
        assert rep["steps"] == 60 and np.isfinite(rep["final_loss"]) and np.isfinite(fld.params).all()
        bank = RayBank.from_scene(tiny_scene, tiny_scene.indices("train"))
        idx = np.random.default_rng(0).integers(0, len(bank), 4096)
        n = np.full(4096, cfg.near, np.float32)
        out[w] = float(fld.render(bank.origins[idx], bank.dirs[idx], n, np.full(4096, cfg.far, np.float32),
                                  distortion=True)["distortion"].mean())
    assert out[1.0] < 0.97 * out[0.0], out


def test_distortion_loss_at_its_default_weight(tiny_scene: Scene) -> None:
    """The default weight (1e-3) does what the loss is for on the tiny scene: after 300 steps with the
    same batches the training rays' mean distortion ends lower than without the loss (measured
    0.4208 against 0.4220; 0.4123 at 1e-2) at equal accuracy (held-out PSNR 25.586 against 25.576
    dB). Its effect on a real capture is larger (fox at 5 minutes, docs/field.md); here it is the
    direction, and the default's gradient reaching the field at all, that a test can check."""
    default = TrainConfig().distortion_weight
    assert default > 0
    out, psnr_at = {}, {}
    for w in (0.0, default):
        cfg = make_config("fast", **{**FAST, "max_steps": 300, "max_time_s": 1e9, "distortion_weight": w})
        fld, rep = train(tiny_scene, cfg, progress=False)
        assert rep["steps"] == 300
        bank = RayBank.from_scene(tiny_scene, tiny_scene.indices("train"))
        idx = np.random.default_rng(0).integers(0, len(bank), 4096)
        n = np.full(4096, cfg.near, np.float32)
        out[w] = float(fld.render(bank.origins[idx], bank.dirs[idx], n, np.full(4096, cfg.far, np.float32),
                                  distortion=True)["distortion"].mean())
        psnr_at[w] = evaluate(fld, tiny_scene, tiny_scene.indices("eval"), cfg)["psnr"]
    assert out[default] < 0.999 * out[0.0], out
    assert psnr_at[default] > psnr_at[0.0] - 0.05, psnr_at


def test_torch_backend_trains_on_cpu(tiny_scene: Scene) -> None:
    cfg = make_config("fast", **{**FAST, "max_steps": 40, "backend": "torch", "device": "cpu", "depth_weight": 0.0,
                                 "resolution_schedule": [[0, 24], [10, 32]]})
    fld, rep = train(tiny_scene, cfg, progress=False)
    assert rep["steps"] == 40 and np.isfinite(rep["final_loss"]) and fld.n == 32
    # the untrained field, measured here: a fresh field of the trained one's resolution and settings
    # on the held-out views, and the loss of the first batch (a one-step run's last loss is computed
    # before its only update)
    spec = FieldSpec(resolution=fld.n, sh_degree=cfg.sh_degree, density_shift=cfg.density_shift,
                     step_ratio=cfg.step_ratio, background=scene_background(tiny_scene, cfg.background))
    eval_idx = tiny_scene.indices("eval")
    before = evaluate(TorchVoxelField(spec, device="cpu"), tiny_scene, eval_idx, cfg)["psnr"]
    after = rep["curve"][-1]["psnr"]
    assert rep["curve"][-1]["step"] == 40 and after == pytest.approx(evaluate(fld, tiny_scene, eval_idx, cfg)["psnr"])
    _, first = train(tiny_scene, replace(cfg, max_steps=1), progress=False)
    # measured: 11.7 dB untrained -> 14.5 dB after 40 steps (+2.8 dB; other seeds within 0.03 dB),
    # the loss down to 0.49x the first batch's. With the learning rates at 0 the PSNR gain is 0 and
    # the loss ends at 1.05x; a single step gains 0.23 dB: both bounds fail for a field that does not learn
    assert after > before + 1.5, (before, after)
    assert rep["final_loss"] < 0.7 * first["final_loss"], (first["final_loss"], rep["final_loss"])


def test_checkpoint_loads_into_the_torch_backend(tiny_scene: Scene, tmp_path: Path) -> None:
    cfg = make_config("fast", **{**FAST, "max_steps": 10})
    fld, _ = train(tiny_scene, cfg, checkpoint=tmp_path / "f.pt", progress=False)
    state = torch.load(tmp_path / "f.pt", map_location="cpu", weights_only=False)
    tf = TorchVoxelField.from_state(state["field"], device="cpu")
    f = tiny_scene.frames[0]
    o, d, _ = camera_rays(f.K, f.c2w, f.width, f.height)
    fld.spec.t_stop = 0.0  # the torch path never stops early
    a = fld.render(o, d, NEAR_T, FAR_T)
    b = tf.render(o, d, NEAR_T, FAR_T)
    np.testing.assert_allclose(a["rgb"], b["rgb"], atol=1e-3)


@pytest.mark.parametrize("preset", ["fast", "balanced", "quality"])
def test_every_preset_trains(tiny_scene: Scene, preset: str) -> None:
    cfg = make_config(preset, max_steps=3, eval_every_s=1000.0, threads=2)
    fld, rep = train(tiny_scene, cfg, progress=False)
    assert rep["steps"] == 3 and np.isfinite(rep["final_loss"])
    assert fld.spec.sh_degree == cfg.sh_degree and fld.n == cfg.resolution_schedule[0][1]


def test_a_damaged_checkpoint_is_an_error_that_names_it(tmp_path: Path) -> None:
    """Missing, truncated, zero-byte, garbage and field-less checkpoints: each an InputError naming the file."""
    fld = VoxelField.create(FieldSpec(resolution=9, sh_degree=0), threads=1)
    good = tmp_path / "field.pt"
    save_checkpoint(good, fld, {"train_config": {}})
    data = good.read_bytes()
    cases = {"missing.pt": None, "truncated.pt": data[: len(data) // 2], "empty.pt": b"",
             "garbage.pt": b"\x00not a checkpoint" * 50}
    for name, content in cases.items():
        p = tmp_path / name
        if content is not None:
            p.write_bytes(content)
        with pytest.raises(InputError, match=re.escape(str(p))):
            load_checkpoint(p)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(InputError, match="not a readable field checkpoint"):
        load_checkpoint(other)
    loaded, extra = load_checkpoint(good)
    assert np.array_equal(loaded.params, fld.params) and extra == {"train_config": {}}
