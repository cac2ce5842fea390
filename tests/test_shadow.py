"""The removed object's cast shadow (nerase.inpaint.shadow): found on the plane's mosaic, told apart
from dark texture and from another object's shadow, and lifted from the photos of a simulated
capture against the simulator's object-free views."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image
from tiny_scene import dome, orbit, simulate_and_import, tiny_spec

from nerase.inpaint.mosaic import PlaneSquare
from nerase.inpaint.shadow import cast_region, find_shadow, find_shadows, relight_frame
from nerase.rays import Box
from nerase.scene import load_masks

S = 200  # cells on a side
FOOT = np.array([[95.0, 95.0], [105.0, 95.0], [105.0, 105.0], [95.0, 105.0]])  # a 10-cell square footprint


def square() -> PlaneSquare:
    return PlaneSquare(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), 0.005, S)


def corners(height: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """The box's 8 corners dropped on the plane (cells) and their heights (cells)."""
    return np.concatenate([FOOT, FOOT]), np.concatenate([np.zeros(4), np.full(4, height)])


def support(seed: int = 0, texture: str = "noise") -> np.ndarray:
    """A lit support's mosaic (0-255): smooth colour noise, or a checker of dark and light tiles;
    the footprint unseen (NaN)."""
    rng = np.random.default_rng(seed)
    if texture == "noise":
        from scipy import ndimage

        grain = ndimage.gaussian_filter(rng.normal(0, 1, (S, S)), 3)
        img = np.stack([170, 150, 120], axis=-1) * (1 + 0.12 * grain / grain.std())[..., None]
    else:
        tiles = ((np.arange(S)[:, None] // 16 + np.arange(S)[None, :] // 16) % 2).astype(float)
        img = np.stack([40 + 170 * tiles] * 3, axis=-1)
    img = img.astype(np.float64)
    foot = cast_region(*corners(), 0.0, 0.0, S)
    img[foot] = np.nan
    return img


def shade(img: np.ndarray, region: np.ndarray, ratio=(0.3, 0.32, 0.38)) -> np.ndarray:
    out = img.copy()
    out[region] *= np.asarray(ratio)
    return out


def test_the_objects_shadow_is_found_with_its_light_and_gain() -> None:
    foot, heights = corners()
    az, cot = np.deg2rad(30.0), 2.5  # a light 21.8 degrees high
    true = cast_region(foot, heights, az, cot, S) & ~cast_region(foot, heights, 0.0, 0.0, S)
    sh = find_shadow(square(), shade(support(), true), foot, heights)
    assert sh.found, sh.reason
    got = sh.alpha > 0.5
    iou = (got & true).sum() / (got | true).sum()
    assert iou > 0.85, iou
    assert abs(sh.stats["light_azimuth_deg"] - 30.0) <= 5.0
    assert abs(sh.stats["light_elevation_deg"] - np.rad2deg(np.arctan(1 / cot))) <= 3.0
    # the gain undoes the shading, within the texture's own spread between the shadowed cells and
    # the lit ones (6 % here), and per channel (bluer skylight in the shadow) much closer
    true_gain = 1 / np.array([0.3, 0.32, 0.38])
    np.testing.assert_allclose(sh.gain, true_gain, rtol=0.1)
    np.testing.assert_allclose(sh.gain / sh.gain[0], true_gain / true_gain[0], rtol=0.01)


def test_a_dark_textured_support_is_not_taken_for_a_shadow() -> None:
    foot, heights = corners()
    true = cast_region(foot, heights, np.deg2rad(30.0), 2.5, S) & ~cast_region(foot, heights, 0.0, 0.0, S)
    sh = find_shadow(square(), shade(support(texture="checker"), true), foot, heights)
    assert not sh.found and "dark elsewhere" in sh.reason, sh.reason
    assert not sh.alpha.any()


def test_no_shadow_no_change() -> None:
    foot, heights = corners()
    sh = find_shadow(square(), support(), foot, heights)
    assert not sh.found and "no shadow" in sh.reason


def flat_shadow() -> tuple:
    """A found shadow on the plane z = 0 (cells 5 mm), a camera 1 m above it looking down, and the
    plane's depth seen by that camera."""
    foot, heights = corners()
    true = cast_region(foot, heights, np.deg2rad(30.0), 2.5, S) & ~cast_region(foot, heights, 0.0, 0.0, S)
    sq = PlaneSquare(np.array([-0.5, -0.5, 0.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                     np.array([0, 0, 1.0]), 0.005, S)
    mosaic = shade(support(), true)
    sh = find_shadow(sq, mosaic, foot, heights)
    assert sh.found
    K = np.array([[200.0, 0, 63.5], [0, 200.0, 63.5], [0, 0, 1]])
    c2w = np.diag([1.0, -1.0, -1.0, 1.0])  # looking down -z from 1 m: a pixel is a cell
    c2w[2, 3] = 1.0
    v, u = np.mgrid[0:128, 0:128]
    x, y = (u - 63.5) / 200.0, -(v - 63.5) / 200.0  # where each pixel's ray meets z = 0
    col, row = np.round((x + 0.5) / 0.005).astype(int), np.round((y + 0.5) / 0.005).astype(int)
    img = np.nan_to_num(mosaic[row, col], nan=128.0).astype(np.uint8)  # the photo of the shadowed support
    return sh, K, c2w, img, np.ones((128, 128), np.float32)


def test_relighting_needs_the_plane_seen_and_from_above() -> None:
    sh, K, c2w, img, depth = flat_shadow()
    none = np.zeros((128, 128), bool)
    out, n = relight_frame(img, K, c2w, depth, none, [sh])
    lifted = (out != img).any(axis=2)
    assert n > 200 and (out[lifted].astype(int) >= img[lifted]).all()  # lifted where the shadow falls
    # a surface in front of the plane there (depth half the plane's): not the plane, unchanged
    out, n = relight_frame(img, K, c2w, depth * 0.5, none, [sh])
    assert n == 0 and np.array_equal(out, img)
    # inside the object's mask: unchanged
    out, n = relight_frame(img, K, c2w, depth, np.ones((128, 128), bool), [sh])
    assert n == 0
    # the camera below the plane, looking up at it
    below = c2w.copy()
    below[:3, :3] = np.diag([1.0, 1.0, 1.0])
    below[2, 3] = -1.0
    out, n = relight_frame(img, K, below, depth, none, [sh])
    assert n == 0


def test_two_removed_objects_shadows_overlapping_are_lifted_once() -> None:
    """Two removed objects side by side under one light: each one's shadow is found (the other's
    does not count as dark texture), and where they overlap the lift is one shadow deep."""
    sh, K, c2w, img, depth = flat_shadow()
    out1, _ = relight_frame(img, K, c2w, depth, np.zeros((128, 128), bool), [sh])
    out2, _ = relight_frame(img, K, c2w, depth, np.zeros((128, 128), bool), [sh, sh])
    assert np.array_equal(out1, out2)
    foot, heights = corners()
    az, cot = np.deg2rad(30.0), 2.5
    other_foot = FOOT + [20.0, -50.0]  # its shadow 30 cells from ours
    other = (np.concatenate([other_foot, other_foot]), heights)
    theirs = cast_region(*other, az, cot, S) & ~cast_region(*other, 0.0, 0.0, S)
    ours = cast_region(foot, heights, az, cot, S) & ~cast_region(foot, heights, 0.0, 0.0, S)
    mosaic = shade(support(), ours | theirs)
    mosaic[cast_region(*other, 0.0, 0.0, S)] = np.nan
    alone = find_shadow(square(), mosaic, foot, heights, other_dark=0.01)  # the other's shadow: 1.8 %
    told = find_shadow(square(), mosaic, foot, heights, other_dark=0.01, others=[other])
    assert not alone.found and "dark elsewhere" in alone.reason  # without the other box: taken for texture
    assert told.found, told.reason
    assert (told.alpha[ours] > 0.5).mean() > 0.85 and (told.alpha[theirs & ~ours] > 0.5).mean() < 0.1


def test_another_objects_shadow_beside_it_is_left() -> None:
    """A second object stands 4 cells beside the footprint (it stays in the scene): its shadow,
    cast by the same light, touches the removed object's surroundings but is not its shape."""
    foot, heights = corners()
    az, cot = np.deg2rad(30.0), 2.5
    ours = cast_region(foot, heights, az, cot, S) & ~cast_region(foot, heights, 0.0, 0.0, S)
    other_foot = FOOT + [0.0, -16.0]  # above it in the square, 6 cells apart
    other_h = np.concatenate([np.zeros(4), np.full(4, 8.0)])
    other = cast_region(np.concatenate([other_foot, other_foot]), other_h, az + np.pi / 2, cot, S)
    other &= ~cast_region(foot, heights, 0.0, 0.0, S) & ~ours
    sh = find_shadow(square(), shade(shade(support(), ours), other), foot, heights)
    assert sh.found, sh.reason
    assert (sh.alpha[other] > 0.5).mean() < 0.1
    assert (sh.alpha[ours] > 0.5).mean() > 0.85


@pytest.fixture(scope="module")
def shadow_capture(tmp_path_factory):
    """A tall box under a low light (long cast shadow) on a textured floor, exact depth and poses."""
    root = tmp_path_factory.mktemp("shadow")
    spec = tiny_spec(
        "shadowed", frames=10, size=(128, 96), seed=5,
        path=orbit(radius=0.8, height=0.5, arc_deg=120),
        support={"kind": "floor", "size": [3.0, 3.0], "texture": "noise", "color": [0.7, 0.6, 0.45]},
        background=dome(),
        objects=[{"name": "post", "shape": "box", "size": [0.06, 0.06, 0.22], "position": [0.0, 0.0],
                  "color": [0.2, 0.5, 0.8]}],
        light={"direction": [0.7, -0.4, 0.5], "ambient": 0.15, "intensity": 1.0},
        effects={"shadows": {"softness_deg": 1.0, "samples": 4}},
    )
    scene = simulate_and_import(root, spec, "shadowed")
    return scene, root


def test_the_simulated_cast_shadow_is_lifted(shadow_capture) -> None:
    scene, root = shadow_capture
    truth = json.loads((root / "gt" / "scene.json").read_text())
    masks = load_masks(scene, root / "gt" / "masks" / "post")
    b = truth["objects"][0]["box"]
    box = Box(scene.to_normalized(np.array([b["center"]]))[0], np.asarray(b["axes"]),
              np.asarray(b["half_extents"]) * scene.scale)
    n = np.asarray(truth["plane"]["normal"])
    offset = scene.scale * (truth["plane"]["offset"] + n @ scene.center)
    images = [scene.image(i) for i in range(len(scene))]
    Ks, c2ws = [f.K for f in scene.frames], [f.c2w for f in scene.frames]

    def depth(i):
        return scene.depth(i, normalized=True)

    (sh,) = find_shadows(images, Ks, c2ws, depth, masks, n, offset, [box])
    assert sh.found, sh.reason
    light = np.array([0.7, -0.4, 0.5])
    assert abs(sh.stats["light_elevation_deg"] - np.rad2deg(np.arcsin(light[2] / np.linalg.norm(light)))) <= 3.0
    shadow_before = shadow_after = count = 0.0
    image_before = image_after = pixels = 0.0
    for i in range(len(scene)):
        out, _ = relight_frame(images[i], Ks[i], c2ws[i], depth(i), masks[i], [sh])
        free = np.asarray(Image.open(root / "gt" / "removed" / "post" / f"{scene.names[i]}.png").convert("RGB"))
        shadowed = np.asarray(Image.open(root / "gt" / "shadow_masks" / "post" / f"{scene.names[i]}.png")) > 0
        shadow_before += np.abs(images[i][shadowed].astype(float) - free[shadowed]).sum()
        shadow_after += np.abs(out[shadowed].astype(float) - free[shadowed]).sum()
        count += shadowed.sum() * 3
        # everything outside the mask: the shadow lifted, and the rim around it not made worse
        off = ~masks[i]
        image_before += np.abs(images[i][off].astype(float) - free[off]).sum()
        image_after += np.abs(out[off].astype(float) - free[off]).sum()
        pixels += off.sum() * 3
    assert count > 0
    assert shadow_after < 0.1 * shadow_before, (shadow_before / count, shadow_after / count)
    assert image_after < 0.12 * image_before, (image_before / pixels, image_after / pixels)


def test_the_removal_scores_see_the_shadow_left_behind(shadow_capture) -> None:
    """removal_metrics' ``shadow_psnr``: the truth's shadow pixels (outside the object's mask)
    scored apart, so a fill that leaves the cast shadow scores low there whatever it does inside
    the mask. The photos themselves (the shadow kept) against the same photos relit."""
    from nerase.steps.removal_metrics import removal_table, simulator_truth

    scene, root = shadow_capture
    truth = simulator_truth(scene, root / "gt", "removed/post", ["post"])
    assert truth.shadows is not None and sum(m.sum() for m in truth.shadows.values()) > 0
    b = json.loads((root / "gt" / "scene.json").read_text())["objects"][0]["box"]
    box = Box(scene.to_normalized(np.array([b["center"]]))[0], np.asarray(b["axes"]),
              np.asarray(b["half_extents"]) * scene.scale)
    masks = [truth.masks[n] for n in scene.names]
    n = np.array([0.0, 0.0, 1.0])
    offset = scene.scale * (n @ scene.center)
    images = [scene.image(i) for i in range(len(scene))]
    Ks, c2ws = [f.K for f in scene.frames], [f.c2w for f in scene.frames]
    shadows = find_shadows(images, Ks, c2ws, lambda i: scene.depth(i, normalized=True), masks, n, offset, [box])
    relit = [relight_frame(images[i], Ks[i], c2ws[i], scene.depth(i, normalized=True), masks[i], shadows)[0]
             for i in range(len(scene))]
    as_float = [x.astype(np.float32) / 255 for x in images], [x.astype(np.float32) / 255 for x in relit]
    _, summary = removal_table(truth, {"kept": (scene.names, as_float[0]), "lifted": (scene.names, as_float[1])})
    assert summary["lifted"]["shadow_psnr"] > summary["kept"]["shadow_psnr"] + 12, summary  # 26.6 against 10.8 dB
    assert summary["kept"]["shadow_px"] == summary["lifted"]["shadow_px"] > 0


def test_the_step_writes_relit_training_frames_only(shadow_capture, tmp_path) -> None:
    """remove_shadows: the relit training frames and the record; held-out frames never read (one
    is unreadable here); off, or without a plane, nothing is changed and the record says why."""
    import shutil

    from nerase.steps.shadows import remove_shadows

    scene, root = shadow_capture
    truth = json.loads((root / "gt" / "scene.json").read_text())
    held = tmp_path / "scene"
    shutil.copytree(scene.root, held)
    cams = json.loads((held / "cameras.json").read_text())
    cams["frames"][4]["split"] = "eval"
    (held / cams["frames"][4]["image"]).write_bytes(b"not a picture")
    (held / "cameras.json").write_text(json.dumps(cams))
    b = truth["objects"][0]["box"]
    n = np.asarray(truth["plane"]["normal"])
    geo = tmp_path / "geometry"
    geo.mkdir()
    box = {"center": scene.to_normalized(np.array([b["center"]]))[0].tolist(), "axes": b["axes"],
           "half_extents": (np.asarray(b["half_extents"]) * scene.scale).tolist()}
    (geo / "box.json").write_text(json.dumps(box))
    plane = {"normal": n.tolist(), "offset": float(scene.scale * (truth["plane"]["offset"] + n @ scene.center)),
             "inlier_residual": 0.0, "inlier_fraction": 1.0, "confidence": 1.0, "n_points": 1}
    (geo / "plane.json").write_text(json.dumps(plane))
    masks = root / "gt" / "masks" / "post"
    rec = remove_shadows(held, masks, geo, tmp_path / "out", {"remove": True})
    written = sorted(p.stem for p in (tmp_path / "out" / "images").iterdir())
    assert rec["objects"][0]["found"] and rec["frames_changed"] == len(written) > 5
    assert written == sorted(rec["pixels_changed"]) and cams["frames"][4]["name"] not in written
    assert rec["frames_without_depth"] == [] and (tmp_path / "out" / "shadow_sheet.png").is_file()
    assert json.loads((tmp_path / "out" / "shadows.json").read_text())["frames_changed"] == len(written)
    off = remove_shadows(held, masks, geo, tmp_path / "off", {"remove": False})
    assert off["frames_changed"] == 0 and "off" in off["reason"] and not any((tmp_path / "off" / "images").iterdir())
    (geo / "plane.json").write_text(json.dumps({"normal": None, "offset": None, "mode": "none"}))
    flat = remove_shadows(held, masks, geo, tmp_path / "none", {"remove": True})
    assert "no support plane" in flat["reason"] and not any((tmp_path / "none" / "images").iterdir())


def test_the_unseen_support_at_the_objects_foot_is_shadow_where_the_light_casts() -> None:
    """The cells right around the footprint are seen by few frames (the masks are grown): within
    the fitted light's cast region they are taken as shadow, so the frames that do see them there
    are relit; elsewhere around the foot not."""
    from nerase.morphology import dilate

    foot, heights = corners()
    az, cot = np.deg2rad(30.0), 2.5
    body = cast_region(foot, heights, 0.0, 0.0, S)
    cast = cast_region(foot, heights, az, cot, S) & ~body
    mosaic = shade(support(), cast)
    gap = dilate(body, 4) & ~body
    mosaic[gap] = np.nan
    sh = find_shadow(square(), mosaic, foot, heights)
    assert sh.found, sh.reason
    assert (sh.alpha[gap & cast] == 1.0).all() and (gap & cast).sum() > 20
    rows, cols = np.nonzero(gap)
    behind = (cols - 100.0) * np.cos(az) + (rows - 100.0) * np.sin(az) < -2.0  # the side the light comes from
    assert behind.sum() > 20 and (sh.alpha[rows[behind], cols[behind]] == 0.0).all()
