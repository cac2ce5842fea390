"""Tests of the scene simulator (nerase.sim): exact depth, masks, removal ground truth, effects, NSA.

Every scene here is tiny (64x48, a few frames) so that the whole file runs in well under a minute.
"""

from __future__ import annotations

import copy
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import cv2
import jsonschema
import numpy as np
import open3d as o3d
import pytest
import yaml
from tiny_scene import box as box_object
from tiny_scene import dome, floor, orbit, tiny_spec

import nerase.sim.render as render
from nerase.io import InputError
from nerase.sim.render import simulate
from nerase.sim.spec import SCHEMA_PATH, load_schema, load_spec, validate_spec

ROOT = Path(__file__).resolve().parents[1]
BUILTIN = sorted((ROOT / "config" / "sim").glob("*.yaml"))


# -- helpers ----------------------------------------------------------------------------------------


def tiny(*, frames: int = 6, path=None, support=None, background=None, **over) -> dict:
    """A small valid spec: a box (and optionally more) on a large floor under a dome, seen from above."""
    return tiny_spec(frames=frames, path=orbit(height=0.5) if path is None else path,
                     support=floor(20.0, texture="noise") if support is None else support,
                     background=dome(40.0) if background is None else background, **over)


def run(spec: dict, out: Path):
    out.mkdir(parents=True, exist_ok=True)
    timing = simulate(spec, out / "capture", out / "gt", progress=False)
    return out / "capture", out / "gt", timing


def names(spec, n=None):
    return [f"frame-{i:06d}" for i in range(n if n is not None else spec["frames"])]


def rgb(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, path
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB) if img.ndim == 3 else img


def gray(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, path
    return img


def backproject(depth: np.ndarray, intr: dict, c2w: np.ndarray) -> np.ndarray:
    """World points (H, W, 3) of a z-depth map, pinhole (no distortion)."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    cam = np.stack([(u - intr["cx"]) / intr["fx"] * depth, (v - intr["cy"]) / intr["fy"] * depth, depth], axis=-1)
    return cam @ c2w[:3, :3].T + c2w[:3, 3]


def box_distance(points: np.ndarray, box: dict) -> np.ndarray:
    """Signed distance-like measure to an oriented box's surface: 0 on it, < 0 inside, > 0 outside."""
    axes = np.asarray(box["axes"])
    q = (points - np.asarray(box["center"])) @ axes.T
    excess = np.abs(q) - np.asarray(box["half_extents"])
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
    return np.where(excess.max(axis=-1) > 0, outside, excess.max(axis=-1))


def folder_hashes(root: Path) -> dict:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.name != "scene.json":
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The clean (no effect) tiny scene with two objects, rendered once for the whole module."""
    spec = tiny(objects=[box_object(), {"name": "ball", "shape": "sphere", "radius": 0.06, "position": [0.2, -0.15], "specular": 1.0}])
    cap, gt, timing = run(spec, tmp_path_factory.mktemp("clean"))
    return spec, cap, gt, timing


def with_effects(spec: dict, **effects) -> dict:
    s = copy.deepcopy(spec)
    s["effects"] = effects
    return validate_spec(s)


# -- specs ------------------------------------------------------------------------------------------


def test_schema_is_valid_draft7():
    jsonschema.Draft7Validator.check_schema(load_schema())
    assert SCHEMA_PATH.name == "sim.schema.yaml"


@pytest.mark.parametrize("path", BUILTIN, ids=[p.stem for p in BUILTIN])
def test_builtin_specs_validate(path):
    spec = load_spec(path)
    assert spec["name"] == path.stem
    assert (spec["objects"] or spec["path"]["look_at"] is not None) and spec["image"]["width"] > 0


def test_builtin_scenes_are_all_there():
    want = {
        "demo",
        "multi",
        "border",
        "grazing",
        "tilted_far",
        "small_object",
        "tall_object",
        "plain_support",
        "effects",
    }
    assert want <= {p.stem for p in BUILTIN}
    assert load_spec(ROOT / "config/sim/demo.yaml")["effects"] == {}


def test_defaults_are_filled():
    spec = validate_spec({"name": "x", "objects": [{"name": "b", "shape": "sphere", "radius": 0.1}]})
    assert spec["image"] == {"width": 256, "height": 192, "fov_deg": 60.0}
    assert spec["path"]["arc_deg"] == 360.0 and spec["path"]["look_at"] is None
    assert spec["objects"][0]["position"] == [0.0, 0.0]
    assert spec["effects"] == {}
    spec = validate_spec(
        {"name": "x", "objects": [{"name": "b", "shape": "sphere", "radius": 0.1}], "effects": {"shadows": {}}}
    )
    assert spec["effects"] == {"shadows": {"softness_deg": 0.0, "samples": 8}}


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"name": "x", "objects": [{"name": "b", "shape": "box"}]}, "size"),
        ({"name": "x", "objects": [{"name": "b", "shape": "sphere", "radius": 0.1}], "bogus": 1}, "bogus"),
        ({"name": "x", "objects": [{"name": "b", "shape": "sphere", "radius": 0.1}], "effects": {"blur": {}}}, "blur"),
        ({"name": "x", "objects": [{"name": "b", "shape": "sphere", "radius": 0.1}] * 2}, "unique"),
        ({"name": "x", "objects": []}, "look_at"),
    ],
)
def test_bad_specs_name_the_file(tmp_path, bad, words):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    with pytest.raises(InputError) as exc:
        load_spec(path)
    assert str(path) in str(exc.value) and words in str(exc.value)


@pytest.mark.parametrize("path", BUILTIN, ids=[p.stem for p in BUILTIN])
def test_builtin_scenes_render(tmp_path, path):
    spec = load_spec(path)
    spec["frames"], spec["image"]["width"], spec["image"]["height"] = 3, 40, 30
    if spec["free_sweep"]:
        spec["free_sweep"]["frames"] = 2
    cap, gt, _ = run(spec, tmp_path)
    assert len(list(cap.glob("frame-*.color.png"))) == 3
    assert len(list(cap.glob("a-free-*.color.png"))) == len(list((cap / "test_label").glob("*.png"))) == (
        2 if spec["free_sweep"] else 0)
    scene = json.loads((gt / "scene.json").read_text())
    assert len(scene["nsa"]) == len(spec["objects"])


# -- capture layout ---------------------------------------------------------------------------------


def test_capture_and_gt_layout(clean):
    spec, cap, gt, _ = clean
    intr = json.loads((cap / "intrinsics.json").read_text())
    assert {"width", "height", "fx", "fy", "cx", "cy", "depth_scale", "depth_shift"} <= set(intr)
    assert (intr["cx"], intr["cy"]) == (31.5, 23.5)
    assert "k1" not in intr
    assert json.loads((cap / "objects.json").read_text()) == [{"id": 1, "name": "box"}, {"id": 2, "name": "ball"}]
    for n in names(spec):
        color = rgb(cap / f"{n}.color.png")
        assert color.shape == (48, 64, 3) and color.dtype == np.uint8
        depth = gray(cap / f"{n}.depth.png")
        assert depth.dtype == np.uint16 and depth.shape == (48, 64)
        assert np.loadtxt(cap / f"{n}.pose.txt").shape == (4, 4)
        mask, segm = gray(cap / f"{n}.mask.png"), gray(cap / f"{n}.segm.png")
        assert set(np.unique(mask)) <= {0, 255}
        assert set(np.unique(segm)) <= {0, 1, 2}
        np.testing.assert_array_equal(mask > 0, segm > 0)
        for k, obj in enumerate(["box", "ball"], start=1):
            np.testing.assert_array_equal(gray(gt / "masks" / obj / f"{n}.png") > 0, segm == k)
            assert (gt / "removed" / obj / f"{n}.png").is_file()
        assert (gt / "removed_all" / f"{n}.png").is_file()
        assert np.load(gt / "depth" / f"{n}.npy").dtype == np.float32
    assert (gt / "nsa" / "box.png").is_file() and not (gt / "shadow_masks").exists()
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    assert [c["name"] for c in cams] == names(spec)


def test_depth_scale_rule(clean, tmp_path):
    _, cap, _, _ = clean
    assert json.loads((cap / "intrinsics.json").read_text())["depth_scale"] == 1e-4
    spec = tiny(frames=2, path={"radius": 7.0, "height": 3.0})  # far away: depths beyond 6.5 m
    cap2, _, _ = run(spec, tmp_path)
    assert json.loads((cap2 / "intrinsics.json").read_text())["depth_scale"] == 1e-3


# -- exact geometry ---------------------------------------------------------------------------------


def _check_metric_depth(spec, cap, gt):
    scene = json.loads((gt / "scene.json").read_text())
    intr = json.loads((cap / "intrinsics.json").read_text())
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    n, off = np.asarray(scene["plane"]["normal"]), scene["plane"]["offset"]
    boxes = [o["box"] for o in scene["objects"]]
    for cam in cams:
        c2w = np.asarray(cam["c2w"])
        segm = gray(cap / f"{cam['name']}.segm.png")
        z_gt = np.load(gt / "depth" / f"{cam['name']}.npy").astype(float)
        z_cap = gray(cap / f"{cam['name']}.depth.png") * intr["depth_scale"]
        assert (z_gt > 0).all()
        for z, tol in ((z_gt, 1e-4), (z_cap, 1e-4 + intr["depth_scale"])):
            pts = backproject(z, intr, c2w)
            plane = segm == 0
            assert np.abs(pts[plane] @ n + off).max() < tol
            for k, box in enumerate(boxes, start=1):
                if scene["objects"][k - 1]["shape"] == "box":
                    assert np.abs(box_distance(pts[segm == k], box)).max() < tol
                elif scene["objects"][k - 1]["shape"] == "sphere":
                    r = box["half_extents"][0]
                    assert np.abs(np.linalg.norm(pts[segm == k] - box["center"], axis=1) - r).max() < tol


def test_depth_is_metric(clean):
    spec, cap, gt, _ = clean
    _check_metric_depth(spec, cap, gt)


def test_depth_is_metric_tilted_far_away(tmp_path):
    spec = tiny(support=floor(20.0, texture=None, tilt_deg=20, origin=[1e4, 2e4, 5e3]))  # the default texture
    cap, gt, _ = run(spec, tmp_path)
    _check_metric_depth(spec, cap, gt)
    scene = json.loads((gt / "scene.json").read_text())
    n = np.asarray(scene["plane"]["normal"])
    assert np.isclose(np.degrees(np.arccos(n[2])), 20.0)
    box = scene["objects"][0]["box"]
    axes = np.asarray(box["axes"])
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(axes[2], n, atol=1e-12)  # third axis = plane normal, bottom face on plane
    bottom = np.asarray(box["center"]) - box["half_extents"][2] * axes[2]
    assert abs(bottom @ n + scene["plane"]["offset"]) < 1e-9


def test_poses_rigid_and_full_precision(tmp_path):
    spec = load_spec(ROOT / "config/sim/tilted_far.yaml")
    spec["frames"], spec["image"]["width"], spec["image"]["height"] = 4, 32, 24
    cap, gt, _ = run(spec, tmp_path)
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    for cam in cams:
        written = np.loadtxt(cap / f"{cam['name']}.pose.txt")
        c2w = np.asarray(cam["c2w"])
        np.testing.assert_array_equal(written, c2w)  # '%.17g' round-trips float64 exactly
        r = written[:3, :3]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) > 0.999999
        assert np.abs(written[:3, 3] - [1e4, 2e4, 5e3]).max() < 3.0
        np.testing.assert_array_equal(written[3], [0, 0, 0, 1])


def test_masks_agree_with_depth_discontinuities(clean):
    spec, cap, gt, _ = clean
    scene = json.loads((gt / "scene.json").read_text())
    intr = json.loads((cap / "intrinsics.json").read_text())
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    box = scene["objects"][0]["box"]
    n, off = np.asarray(scene["plane"]["normal"]), scene["plane"]["offset"]
    jumps = 0
    for cam in cams:
        z = np.load(gt / "depth" / f"{cam['name']}.npy").astype(float)
        mask = gray(gt / "masks" / "box" / f"{cam['name']}.png") > 0
        pts = backproject(z, intr, np.asarray(cam["c2w"]))
        assert (box_distance(pts[~mask], box) > -1e-6).all()  # nothing outside the mask is in the box
        height = pts @ n + off
        tall = 0.3 * 2 * box["half_extents"][2]
        for axis in (0, 1):
            m1, z1, h1 = (np.take(x, range(x.shape[axis] - 1), axis=axis) for x in (mask, z, height))
            m2, z2, h2 = (np.take(x, range(1, x.shape[axis]), axis=axis) for x in (mask, z, height))
            edge = m1 != m2
            obj_z, other_z = np.where(m1, z1, z2), np.where(m1, z2, z1)
            obj_h = np.where(m1, h1, h2)
            # mask boundaries away from the contact line are occluding contours: a clear depth jump
            sel = edge & (obj_h > tall)
            assert (other_z[sel] - obj_z[sel] > 0.01 * obj_z[sel]).all()
            jumps += int(sel.sum())
    assert jumps > 20


# -- removal ground truth ---------------------------------------------------------------------------


def test_removed_equal_original_outside_mask(clean):
    spec, cap, gt, _ = clean
    for n in names(spec):
        color = rgb(cap / f"{n}.color.png")
        union = np.zeros(color.shape[:2], bool)
        for obj in ("box", "ball"):
            mask = gray(gt / "masks" / obj / f"{n}.png") > 0
            union |= mask
            removed = rgb(gt / "removed" / obj / f"{n}.png")
            np.testing.assert_array_equal(removed[~mask], color[~mask])
            if mask.sum() > 20:
                assert np.abs(removed[mask].astype(int) - color[mask]).max() > 10
        removed_all = rgb(gt / "removed_all" / f"{n}.png")
        np.testing.assert_array_equal(removed_all[~union], color[~union])
        # without the ball, the box still shows: removed/ball equals the original on the box
        box = gray(gt / "masks" / "box" / f"{n}.png") > 0
        np.testing.assert_array_equal(rgb(gt / "removed" / "ball" / f"{n}.png")[box], color[box])


def test_no_effect_scene_is_bit_identical(clean, tmp_path):
    spec, cap, gt, _ = clean
    cap2, gt2, _ = run(spec, tmp_path)
    assert folder_hashes(cap) == folder_hashes(cap2)
    assert folder_hashes(gt) == folder_hashes(gt2)
    s1, s2 = (json.loads((g / "scene.json").read_text()) for g in (gt, gt2))
    s1.pop("timing"), s2.pop("timing")
    assert s1 == s2


def test_no_effect_scene_pays_for_no_effect(clean):
    _, _, gt, timing = clean
    c = timing["counters"]
    assert c["shadow_rays"] == 0
    assert c["shutter_samples"] == 6
    assert c["primary_rays"] == 6 * 64 * 48
    assert json.loads((gt / "scene.json").read_text())["timing"]["counters"] == c


# -- effects ----------------------------------------------------------------------------------------


def _same(a: Path, b: Path, pattern: str) -> bool:
    fa, fb = sorted(a.glob(pattern)), sorted(b.glob(pattern))
    assert [p.name for p in fa] == [p.name for p in fb] and fa
    return all(x.read_bytes() == y.read_bytes() for x, y in zip(fa, fb, strict=True))


def test_pose_noise_changes_only_poses(clean, tmp_path):
    spec, cap, gt, _ = clean
    cap2, gt2, _ = run(with_effects(spec, pose_noise={"rot_deg": 0.5, "trans_m": 0.01}), tmp_path)
    for pat in ("*.color.png", "*.depth.png", "*.mask.png", "*.segm.png"):
        assert _same(cap, cap2, pat), pat
    assert _same(gt, gt2, "removed/box/*.png")
    assert (gt / "cameras.json").read_bytes() == (gt2 / "cameras.json").read_bytes()
    for n in names(spec):
        a, b = np.loadtxt(cap / f"{n}.pose.txt"), np.loadtxt(cap2 / f"{n}.pose.txt")
        assert 1e-4 < np.abs(a - b).max() < 0.1
        np.testing.assert_allclose(b[:3, :3].T @ b[:3, :3], np.eye(3), atol=1e-12)


def test_exposure_changes_only_colours(clean, tmp_path):
    spec, cap, gt, _ = clean
    cap2, gt2, _ = run(with_effects(spec, exposure={"gain_sigma": 0.2, "wb_sigma": 0.05}), tmp_path)
    for pat in ("*.depth.png", "*.mask.png", "*.segm.png", "*.pose.txt"):
        assert _same(cap, cap2, pat), pat
    assert not _same(cap, cap2, "*.color.png")
    scene = json.loads((gt2 / "scene.json").read_text())
    gains = np.asarray(scene["exposure_factors"])
    assert gains.shape == (6, 3) and np.std(gains[:, 1]) > 0.01
    # the removal GT follows the same exposure: still equal to the capture outside the mask
    for n in names(spec):
        mask = gray(gt2 / "masks" / "box" / f"{n}.png") > 0
        np.testing.assert_array_equal(
            rgb(gt2 / "removed" / "box" / f"{n}.png")[~mask], rgb(cap2 / f"{n}.color.png")[~mask]
        )


def test_depth_noise_changes_only_capture_depth(clean, tmp_path):
    spec, cap, gt, _ = clean
    params = {"sigma_at_1m": 0.004, "growth": 2.0, "edge_holes": 2, "hole_rate": 0.02}
    cap2, gt2, _ = run(with_effects(spec, depth_noise=params), tmp_path)
    for pat in ("*.color.png", "*.mask.png", "*.segm.png", "*.pose.txt"):
        assert _same(cap, cap2, pat), pat
    assert _same(gt, gt2, "depth/*.npy")
    scale = json.loads((cap / "intrinsics.json").read_text())["depth_scale"]
    for n in names(spec):
        clean_d = gray(cap / f"{n}.depth.png") * scale
        noisy = gray(cap2 / f"{n}.depth.png") * scale
        mask = gray(cap / f"{n}.mask.png") > 0
        holes = noisy == 0
        assert 0.01 < holes.mean() < 0.5
        edge = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) != cv2.erode(
            mask.astype(np.uint8), np.ones((3, 3), np.uint8)
        )
        upper = edge & (np.roll(clean_d, 1, axis=0) > 1.05 * clean_d)  # object's top silhouette
        if upper.any():
            assert holes[upper].mean() > 0.9
        ok = ~holes
        err = noisy[ok] - clean_d[ok]
        sigma = 0.004 * clean_d[ok] ** 2
        assert np.abs(err).max() < 6 * sigma.max() + 2 * scale
        assert np.std(err / sigma) == pytest.approx(1.0, abs=0.15)


def test_motion_blur_changes_colours_not_depth(clean, tmp_path):
    spec, cap, gt, _ = clean
    cap2, gt2, timing = run(with_effects(spec, motion_blur={"samples": 4, "shutter": 0.8}), tmp_path)
    assert timing["counters"]["shutter_samples"] == 6 * 4
    assert _same(cap, cap2, "*.depth.png") and _same(cap, cap2, "*.pose.txt")
    assert not _same(cap, cap2, "*.color.png")
    for n in names(spec):
        m1 = gray(gt / "masks" / "box" / f"{n}.png") > 0
        m2 = gray(gt2 / "masks" / "box" / f"{n}.png") > 0
        assert (m2 | ~m1).all() and m2.sum() > m1.sum()  # masks cover every sample
        np.testing.assert_array_equal(rgb(gt2 / "removed" / "box" / f"{n}.png")[~m2], rgb(cap2 / f"{n}.color.png")[~m2])


def test_specular_brightens_only_glossy_objects(clean, tmp_path):
    spec, cap, gt, _ = clean
    cap2, _, _ = run(with_effects(spec, specular={"shininess": 10, "strength": 1.0}), tmp_path)
    assert _same(cap, cap2, "*.depth.png")
    changed = 0
    for n in names(spec):
        a, b = rgb(cap / f"{n}.color.png").astype(int), rgb(cap2 / f"{n}.color.png").astype(int)
        ball = gray(gt / "masks" / "ball" / f"{n}.png") > 0
        np.testing.assert_array_equal(a[~ball], b[~ball])  # the box has specular 0
        assert (b[ball] >= a[ball]).all()
        changed += int((b[ball] > a[ball]).any(axis=1).sum())
    assert changed > 10


def test_lens_distortion(tmp_path):
    base = tiny(frames=3, size=(96, 72), support=floor(20.0, texture="noise", texture_scale=0.3))
    cap, _, _ = run(base, tmp_path / "clean")
    coeffs = {"k1": -0.3, "k2": 0.08, "p1": 0.002, "p2": -0.001, "k3": 0.0}
    cap2, gt2, _ = run(with_effects(base, lens_distortion=coeffs), tmp_path / "dist")
    intr = json.loads((cap2 / "intrinsics.json").read_text())
    assert {k: intr[k] for k in coeffs} == coeffs
    cam0 = json.loads((gt2 / "cameras.json").read_text())["frames"][0]
    assert cam0["k1"] == coeffs["k1"]
    scene = json.loads((gt2 / "scene.json").read_text())
    n_pl, off = np.asarray(scene["plane"]["normal"]), scene["plane"]["offset"]
    box = scene["objects"][0]["box"]
    kmat = np.array([[intr["fx"], 0, intr["cx"]], [0, intr["fy"], intr["cy"]], [0, 0, 1]])
    dist = np.array([coeffs[k] for k in ("k1", "k2", "p1", "p2", "k3")])
    u, v = np.meshgrid(np.arange(96.0), np.arange(72.0))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    xy = cv2.undistortPoints(np.stack([u, v], -1).reshape(-1, 1, 2), kmat, dist, criteria=crit).reshape(72, 96, 2)
    inner = (slice(10, -10), slice(14, -14))
    for cam in json.loads((gt2 / "cameras.json").read_text())["frames"]:
        n = cam["name"]
        # exact: OpenCV's undistortion of each pixel gives the ray the renderer used
        z = np.load(gt2 / "depth" / f"{n}.npy").astype(float)
        c2w = np.asarray(cam["c2w"])
        pts = np.concatenate([xy * z[..., None], z[..., None]], -1) @ c2w[:3, :3].T + c2w[:3, 3]
        segm = gray(cap2 / f"{n}.segm.png")
        assert np.abs(pts[segm == 0] @ n_pl + off).max() < 1e-4
        assert np.abs(box_distance(pts[segm == 1], box)).max() < 1e-4
        # approximate: undistorting the image with cv2 recovers the clean render
        ref = rgb(cap / f"{n}.color.png").astype(float)
        distorted = rgb(cap2 / f"{n}.color.png")
        und = cv2.undistort(distorted, kmat, dist).astype(float)
        err_before = np.abs(distorted.astype(float)[inner] - ref[inner]).mean()
        assert np.abs(und[inner] - ref[inner]).mean() < 0.6 * err_before
        m_ref = gray(cap / f"{n}.mask.png") > 0
        m_dist = gray(cap2 / f"{n}.mask.png") > 0
        m_und = cv2.undistort(gray(cap2 / f"{n}.mask.png"), kmat, dist) > 127
        iou = lambda a, b: (a & b).sum() / (a | b).sum()  # noqa: E731
        assert iou(m_ref, m_und) > 0.9 and iou(m_ref, m_und) >= iou(m_ref, m_dist)


@pytest.mark.parametrize("softness", [0.0, 3.0])
def test_shadows(clean, tmp_path, softness):
    spec, cap, gt, clean_timing = clean
    cap2, gt2, timing = run(with_effects(spec, shadows={"softness_deg": softness, "samples": 4}), tmp_path)
    assert clean_timing["counters"]["shadow_rays"] == 0 and timing["counters"]["shadow_rays"] > 0
    assert _same(cap, cap2, "*.depth.png") and _same(cap, cap2, "*.mask.png")
    in_shadow = 0
    for n in names(spec):
        off, on = rgb(cap / f"{n}.color.png").astype(int), rgb(cap2 / f"{n}.color.png").astype(int)
        shadow = {o: gray(gt2 / "shadow_masks" / o / f"{n}.png") > 0 for o in ("box", "ball")}
        mask = {o: gray(gt2 / "masks" / o / f"{n}.png") > 0 for o in ("box", "ball")}
        any_shadow = shadow["box"] | shadow["ball"]
        assert (on <= off).all()  # shadows only darken
        darker = (on < off).any(axis=2)
        assert not (darker & ~any_shadow).any()  # ... and only inside the shadow masks
        in_shadow += int(any_shadow.sum())
        color = rgb(cap2 / f"{n}.color.png")
        for o in ("box", "ball"):
            assert not (shadow[o] & mask[o]).any()
            keep = ~(mask[o] | shadow[o])
            np.testing.assert_array_equal(rgb(gt2 / "removed" / o / f"{n}.png")[keep], color[keep])
        # with every object gone, no shadow is left: equal to the shadow-free render without objects
        np.testing.assert_array_equal(rgb(gt2 / "removed_all" / f"{n}.png"), rgb(gt / "removed_all" / f"{n}.png"))
    assert in_shadow > 50


# -- never-seen area --------------------------------------------------------------------------------


def test_nsa_of_box_seen_from_orbit_above(clean):
    spec, cap, gt, _ = clean
    scene = json.loads((gt / "scene.json").read_text())
    obj, nsa = scene["objects"][0], scene["nsa"][0]
    assert nsa["name"] == "box" and not nsa["truncated"]
    assert obj["footprint_area"] == pytest.approx(0.2 * 0.14)
    assert nsa["area_m2"] == pytest.approx(obj["footprint_area"], rel=0.06)
    raster = gray(gt / nsa["raster"]) > 0
    grid = nsa["grid"]
    assert list(raster.shape) == grid["shape"]
    assert raster.sum() * grid["cell_size"] ** 2 == pytest.approx(nsa["area_m2"])
    r, c = np.nonzero(raster)
    pts = (
        np.asarray(grid["origin"])
        + (c[:, None] * np.asarray(grid["u_axis"]) + r[:, None] * np.asarray(grid["v_axis"])) * grid["cell_size"]
    )
    box = obj["box"]
    q = (pts - np.asarray(box["center"])) @ np.asarray(box["axes"]).T
    assert (np.abs(q[:, :2]) <= np.asarray(box["half_extents"][:2]) + 1.5 * grid["cell_size"]).all()  # inside
    n, off = np.asarray(scene["plane"]["normal"]), scene["plane"]["offset"]
    poly = np.asarray(nsa["polygons_world"][0])
    assert len(nsa["polygons_world"]) == 1 and np.abs(poly @ n + off).max() < 1e-9
    assert cv2.contourArea(
        ((poly - grid["origin"]) @ np.stack([grid["u_axis"], grid["v_axis"]]).T).astype(np.float32)
    ) == pytest.approx(nsa["area_m2"], rel=0.1)


def test_nsa_of_partial_arc_extends_behind_the_object(tmp_path):
    spec = tiny(frames=5, path={"radius": 0.6, "height": 0.25, "arc_deg": 30, "start_deg": -15})
    _, gt, _ = run(spec, tmp_path)
    scene = json.loads((gt / "scene.json").read_text())
    nsa = scene["nsa"][0]
    assert nsa["area_m2"] > 2.0 * scene["objects"][0]["footprint_area"]
    # the unseen part lies on the far side of the object from the cameras (which sit at +x)
    raster = gray(gt / nsa["raster"]) > 0
    r, c = np.nonzero(raster)
    grid = nsa["grid"]
    pts = (
        np.asarray(grid["origin"])
        + (c[:, None] * np.asarray(grid["u_axis"]) + r[:, None] * np.asarray(grid["v_axis"])) * grid["cell_size"]
    )
    assert np.mean(pts[:, 0] < -0.1) > 0.3


def test_mesh_object(tmp_path):
    mesh = o3d.geometry.TriangleMesh.create_box(0.2, 0.14, 0.12)
    path = tmp_path / "box.ply"
    o3d.io.write_triangle_mesh(str(path), mesh)
    spec = tiny(frames=3, objects=[{"name": "meshbox", "shape": "mesh", "mesh_path": str(path), "yaw_deg": 20}])
    cap, gt, _ = run(spec, tmp_path / "out")
    _check_metric_depth(spec, cap, gt)
    scene = json.loads((gt / "scene.json").read_text())
    intr = json.loads((cap / "intrinsics.json").read_text())
    box = scene["objects"][0]["box"]
    np.testing.assert_allclose(box["half_extents"], [0.1, 0.07, 0.06], atol=1e-12)
    for cam in json.loads((gt / "cameras.json").read_text())["frames"]:
        z = np.load(gt / "depth" / f"{cam['name']}.npy").astype(float)
        pts = backproject(z, intr, np.asarray(cam["c2w"]))
        mask = gray(gt / "masks" / "meshbox" / f"{cam['name']}.png") > 0
        assert mask.sum() > 50 and np.abs(box_distance(pts[mask], box)).max() < 1e-4
    assert scene["nsa"][0]["area_m2"] == pytest.approx(0.2 * 0.14, rel=0.08)


def test_cli(tmp_path):
    spec = {
        "name": "cli",
        "frames": 2,
        "image": {"width": 32, "height": 24},
        "objects": [{"name": "can", "shape": "cylinder", "radius": 0.05, "height": 0.1}],
    }
    path = tmp_path / "cli.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = subprocess.run(
        [sys.executable, "-m", "nerase.sim", "--quiet", str(path), str(tmp_path / "out")],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "simulated cli" in out.stdout and " s " in out.stdout
    assert (tmp_path / "out/capture/frame-000001.color.png").is_file()
    assert (tmp_path / "out/gt/scene.json").is_file()
    assert not list(tmp_path.glob("out/.*tmp*"))


def test_failed_simulation_leaves_no_output(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr(render, "true_never_seen_area", boom)
    with pytest.raises(RuntimeError):
        run(tiny(frames=1), tmp_path)
    assert not (tmp_path / "capture").exists() and not (tmp_path / "gt").exists()
    assert list(tmp_path.iterdir()) == []


def test_shadows_on_a_table_in_a_room(tmp_path):
    spec = tiny(frames=3, path={"radius": 0.9, "height": 0.3}, support={"kind": "table", "size": [0.8, 0.6]},
                background={"kind": "walls", "size": 4.0}, effects={"shadows": {}})
    cap, gt, timing = run(spec, tmp_path)
    assert timing["counters"]["shadow_rays"] > 0
    for n in names(spec):
        color = rgb(cap / f"{n}.color.png")
        keep = ~((gray(gt / "masks/box" / f"{n}.png") > 0) | (gray(gt / "shadow_masks/box" / f"{n}.png") > 0))
        np.testing.assert_array_equal(rgb(gt / "removed/box" / f"{n}.png")[keep], color[keep])
        np.testing.assert_array_equal(rgb(gt / "removed_all" / f"{n}.png")[keep], color[keep])


def test_render_views_gives_the_truth_at_any_pose(tmp_path: Path) -> None:
    """At a frame's own (world) pose the truth is that frame's photo; elsewhere a new view."""
    spec = tiny(frames=3)
    simulate(spec, tmp_path / "cap", tmp_path / "gt", progress=False)
    poses = [np.loadtxt(tmp_path / "cap" / f"frame-{i:06d}.pose.txt") for i in range(3)]
    moved = poses[0].copy()
    moved[:3, 3] += 0.05 * moved[:3, 0]
    out = render.render_views(spec, poses + [moved])
    for i in range(3):
        photo = cv2.cvtColor(cv2.imread(str(tmp_path / "cap" / f"frame-{i:06d}.color.png")), cv2.COLOR_BGR2RGB)
        np.testing.assert_array_equal(out[i]["rgb"], photo)
        np.testing.assert_allclose(out[i]["depth"], np.load(tmp_path / "gt" / "depth" / f"frame-{i:06d}.npy"), atol=1e-6)
    assert np.abs(out[3]["rgb"].astype(int) - out[0]["rgb"]).mean() > 1.0  # another view


# -- a benchmark's second sweep, without the objects (SPIn-NeRF's layout) -----------------------------


def test_free_sweep_writes_object_free_views_their_test_masks_and_their_truth(tmp_path: Path) -> None:
    """The free sweep's views are sorted first, show no object (their colour is the object-free
    render at their pose, their depth the object-free scene's), bring no capture mask, and their
    test masks (where the object stood, ``label_pad_px`` rows taller) and truth are written."""
    spec = validate_spec(tiny(frames=3, free_sweep={"frames": 2, "path": {"height": 0.7}, "label_pad_px": 1}))
    cap, gt, _ = run(spec, tmp_path)
    free = ["a-free-000000", "a-free-000001"]
    assert sorted(p.name.split(".")[0] for p in cap.glob("*.color.png")) == free + names(spec)
    assert not list(cap.glob("a-free-*.mask.png")) and not list(cap.glob("a-free-*.segm.png"))
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    assert [c["name"] for c in cams] == free + names(spec)
    truth = render.render_views(spec, [np.loadtxt(cap / f"{n}.pose.txt") for n in free])
    for n, t in zip(free, truth, strict=True):
        photo = rgb(cap / f"{n}.color.png")
        label = gray(cap / "test_label" / f"{n}.png")
        where = t["masks"]["box"]
        assert label.shape == (49, 64) and where.any()
        np.testing.assert_array_equal(cv2.resize(label, (64, 48), interpolation=cv2.INTER_NEAREST) > 0,
                                      cv2.resize(cv2.resize(where.astype(np.uint8), (64, 49),
                                                            interpolation=cv2.INTER_NEAREST), (64, 48),
                                                 interpolation=cv2.INTER_NEAREST) > 0)
        # outside the object the photo is the full render; inside it shows what is behind the object
        np.testing.assert_array_equal(photo[~where], t["rgb"][~where])
        assert np.abs(photo[where].astype(int) - t["rgb"][where]).mean() > 5.0
        np.testing.assert_array_equal(rgb(gt / "removed_all" / f"{n}.png"), photo)
        np.testing.assert_array_equal(gray(gt / "masks" / "box" / f"{n}.png") > 0, where)
        depth = np.load(gt / "depth" / f"{n}.npy")
        assert (depth[where] > t["depth"][where] + 1e-3).all()  # the floor behind, not the box
        np.testing.assert_allclose(depth[~where], t["depth"][~where], atol=1e-5)
    # the capture's own frames are what they are without a free sweep
    plain = copy.deepcopy(spec)
    plain["free_sweep"] = None
    cap2, _, _ = run(plain, tmp_path / "plain")
    for n in names(spec):
        np.testing.assert_array_equal(rgb(cap / f"{n}.color.png"), rgb(cap2 / f"{n}.color.png"))


@pytest.mark.parametrize("layout", ["ff_bench_b", "ff_bench_phone"])
def test_an_object_free_spec_is_its_scene_without_the_object(tmp_path: Path, layout: str) -> None:
    """The field benchmark's object-free forward-facing specs (config/ff_field.yaml) photograph the
    box scene's own object-free truth: every photo and pose of the capture and of its second sweep
    equals the box scene's ``removed_all`` image and pose, phone effects included."""
    cams = {}
    for name in (layout, f"{layout}_free"):
        spec = load_spec(ROOT / "config" / "sim" / f"{name}.yaml")
        spec["frames"], spec["image"]["width"], spec["image"]["height"] = 3, 48, 36
        spec["free_sweep"]["frames"] = 2
        cams[name] = run(spec, tmp_path / name)
    (cap, gt, _), (free, free_gt, _) = cams[layout], cams[f"{layout}_free"]
    shots = ["a-free-000000", "a-free-000001"] + names(spec, 3)
    assert sorted(p.name.split(".")[0] for p in free.glob("*.color.png")) == shots
    for n in shots:
        photo = rgb(free / f"{n}.color.png")
        np.testing.assert_array_equal(photo, rgb(gt / "removed_all" / f"{n}.png"))
        np.testing.assert_array_equal(np.loadtxt(free / f"{n}.pose.txt"), np.loadtxt(cap / f"{n}.pose.txt"))
        if n.startswith("frame-"):
            assert not gray(free / f"{n}.mask.png").any() and gray(cap / f"{n}.mask.png").any()
    assert json.loads((free_gt / "scene.json").read_text())["nsa"] == []


def test_free_sweep_path_fields_are_checked(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"free_sweep.path: unknown path field\(s\) hieght"):
        validate_spec(tiny(free_sweep={"frames": 2, "path": {"hieght": 0.7}}), "s.yaml")


def test_foliage_and_paving_textures() -> None:
    """Deterministic, in [0, 1]; foliage has dark gaps between lit leaves; paving has mortar joints
    between bricks of their own tones, in a running bond."""
    from nerase.sim.textures import ValueNoise, albedo

    u = np.linspace(0.0, 1.0, 400)
    xy = np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)
    leaves = albedo("foliage", [0.2, 0.4, 0.14], xy, 0.05, ValueNoise(1))
    np.testing.assert_array_equal(leaves, albedo("foliage", [0.2, 0.4, 0.14], xy, 0.05, ValueNoise(1)))
    lum = leaves.mean(axis=1)
    assert 0.0 <= leaves.min() and leaves.max() <= 1.0
    top = np.percentile(lum, 90)
    assert np.mean(lum < 0.35 * top) > 0.3 and np.mean(lum > 0.6 * top) > 0.3  # two populations: gaps, leaves
    scale = 0.1
    bricks = albedo("paving", [0.6, 0.27, 0.18], xy, scale, ValueNoise(2))
    assert 0.0 <= bricks.min() and bricks.max() <= 1.0
    red = bricks[:, 0] - bricks[:, 2]
    fy = (xy[:, 1] / scale) % 1.0
    assert red[np.abs(fy - 0.5) < 0.2].mean() > 0.15 > red[np.minimum(fy, 1 - fy) < 0.02].mean()
    # a row's joints sit half a brick from the next row's
    row0 = (xy[:, 1] > 0.02) & (xy[:, 1] < 0.08)
    row1 = (xy[:, 1] > 0.12) & (xy[:, 1] < 0.18)

    def joints(sel):
        x = xy[sel, 0]
        return np.unique(np.round(x[red[sel] < 0.05] / (2 * scale) % 1.0, 1))
    assert 0.0 in joints(row0) or 1.0 in joints(row0)
    assert 0.5 in joints(row1)
