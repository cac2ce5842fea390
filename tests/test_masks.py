"""Object masks: prompt checks, first frame from one click, propagation (depth and flow), ONNX, sheet."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from onnx_models import prior_model, red_model
from PIL import Image
from scipy import ndimage
from tiny_scene import box, floor, red_box_spec, simulate_and_import, tiny_spec

from nerase.io import InputError, read_json, write_json
from nerase.masks import OnnxSegmenter, contact_sheet, first_frame_mask, object_masks, parse_prompt
from nerase.masks.depth_propagation import DepthTracker
from nerase.masks.depth_region import depth_region
from nerase.masks.prompt import check_first_mask
from nerase.masks.propagate import choose_method, propagate
from nerase.masks.reanchor import reanchor, refine_on_colour
from nerase.masks.sheet import LABEL_HEIGHT
from nerase.masks.soft_edge import add_soft_edge
from nerase.scene import Scene, load_masks
from nerase.steps.masks import scene_masks


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Scene:
    return simulate_and_import(tmp_path_factory.mktemp("masks"), red_box_spec(), "tinymask")


@pytest.fixture()
def no_depth(scene: Scene) -> Scene:
    """The same scene with its depth maps removed (in memory)."""
    s = copy.copy(scene)
    s.frames = [copy.copy(f) for f in scene.frames]
    for f in s.frames:
        f.depth = None
    return s


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def click(mask: np.ndarray) -> list[int]:
    """The most interior pixel of a mask (distance transform maximum)."""
    d = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    v, u = np.unravel_index(int(np.argmax(d)), d.shape)
    return [int(u), int(v)]


def true_masks(scene: Scene) -> list[np.ndarray]:
    return [scene.mask(i) for i in range(len(scene))]


# --------------------------------------------------------------------------------------------
# prompts
# --------------------------------------------------------------------------------------------


def test_prompt_parses_clicks_box_and_defaults(scene: Scene) -> None:
    p = parse_prompt({"points": [[10.4, 20.6]], "negative": [[1, 1]], "object": "box"}, scene)
    assert p.kind == "points" and p.index == 0 and p.frame == scene.names[0] and p.object == "box"
    assert p.points.tolist() == [[10, 21]] and p.negative.tolist() == [[1, 1]]
    b = parse_prompt({"frame": scene.names[3], "box": [50, 40, 10, 5]}, scene)
    assert b.index == 3 and b.box == (10, 5, 50, 40)


def test_click_outside_the_image_names_the_size(scene: Scene) -> None:
    with pytest.raises(InputError, match=r"points\[1\] = \[96, 10\] is outside the image .*96x72 pixels"):
        parse_prompt({"points": [[5, 5], [96, 10]]}, scene)
    with pytest.raises(InputError, match=r"negative\[0\] = \[-1, 3\] is outside"):
        parse_prompt({"points": [[5, 5]], "negative": [[-1, 3]]}, scene)


def test_unknown_frame_lists_valid_names(scene: Scene) -> None:
    with pytest.raises(InputError, match=r"frame 'nope' is not in the scene \(8 frames: frame-000000, frame-000001"):
        parse_prompt({"frame": "nope", "points": [[5, 5]]}, scene)


@pytest.mark.parametrize(
    "prompt, message",
    [
        ({}, r"exactly one of points, box, mask, provided \(got none\)"),
        ({"points": [[1, 1]], "box": [0, 0, 5, 5]}, r"exactly one .*got points, box"),
        ({"points": [[1, 1]], "colour": 3}, r"unknown key\(s\) colour"),
        ({"points": [[1, 2, 3]]}, r"points\[0\] must be a \[u, v\] pair"),
        ({"points": []}, r"'points' must be a non-empty list"),
        ({"box": [0, 0, 1, 1]}, r"too small"),
        ({"provided": True, "negative": [[1, 1]]}, r"'negative' clicks go with 'points' or 'box'"),
        ({"points": [[1, 1]], "object": "a/b"}, r"'object' must be a name"),
    ],
)
def test_malformed_prompts(scene: Scene, prompt: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_prompt(prompt, scene)


def test_mask_prompt_files(scene: Scene, tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"mask file .*missing\.png does not exist"):
        parse_prompt({"mask": "missing.png"}, scene, base_dir=tmp_path)
    Image.fromarray(np.zeros((10, 12), np.uint8)).save(tmp_path / "small.png")
    with pytest.raises(InputError, match=r"small\.png is 12x10 pixels but frame frame-000000 is 96x72"):
        parse_prompt({"mask": "small.png"}, scene, base_dir=tmp_path)
    good = scene.mask(2)
    Image.fromarray(good.astype(np.uint8) * 255).save(tmp_path / "m.png")
    p = parse_prompt({"frame": scene.names[2], "mask": str(tmp_path / "m.png")}, scene)
    assert p.kind == "mask" and np.array_equal(p.mask, good)
    assert np.array_equal(first_frame_mask(scene.image(2), p), good)
    q = parse_prompt({"frame": scene.names[1], "provided": True}, scene)
    assert np.array_equal(q.mask, scene.mask(1))


def test_empty_and_whole_image_masks_are_refused(scene: Scene, tmp_path: Path) -> None:
    for value, message in [(0, r"is empty; click on the object"), (255, r"covers 100% of the image \(more than 90%\)")]:
        Image.fromarray(np.full((72, 96), value, np.uint8)).save(tmp_path / "m.png")
        with pytest.raises(InputError, match=message):
            parse_prompt({"mask": "m.png"}, scene, base_dir=tmp_path)
    p = parse_prompt({"points": [[5, 5]]}, scene)
    with pytest.raises(InputError, match="covers 95%"):
        check_first_mask(np.arange(72 * 96).reshape(72, 96) < 0.95 * 72 * 96, p)


def test_click_on_nothing_separable_is_an_error(scene: Scene) -> None:
    """A uniform image gives GrabCut nothing to separate: the result is refused, not returned."""
    flat = np.full((72, 96, 3), 128, np.uint8)
    p = parse_prompt({"points": [[40, 30]]}, scene)
    with pytest.raises(InputError, match=r"prompt: the mask of object 'object' in frame frame-000000"):
        first_frame_mask(flat, p)


# --------------------------------------------------------------------------------------------
# first frame
# --------------------------------------------------------------------------------------------


def test_first_frame_from_one_click_with_depth(scene: Scene) -> None:
    gt = scene.mask(0)
    f = scene.frames[0]
    p = parse_prompt({"points": [click(gt)]}, scene)
    depth = scene.depth(0, normalized=True)
    found = depth_region(depth, f.K, f.c2w, p.points)
    assert found is not None and found.plane is not None
    # the support plane's normal points up in the (z-up) simulator world
    assert found.plane.normal[2] > 0.95
    assert iou(found.region, gt) > 0.9
    m = first_frame_mask(scene.image(0), p, depth=depth, K=f.K, c2w=f.c2w)
    assert iou(m, gt) > 0.9


def test_first_frame_from_one_click_without_depth(scene: Scene) -> None:
    gt = scene.mask(0)
    p = parse_prompt({"points": [click(gt)]}, scene)
    assert iou(first_frame_mask(scene.image(0), p), gt) > 0.9


def test_first_frame_from_a_box(scene: Scene) -> None:
    gt = scene.mask(0)
    vs, us = np.nonzero(gt)
    p = parse_prompt({"box": [int(us.min()) - 3, int(vs.min()) - 3, int(us.max()) + 3, int(vs.max()) + 3]}, scene)
    f = scene.frames[0]
    assert iou(first_frame_mask(scene.image(0), p), gt) > 0.9
    m = first_frame_mask(scene.image(0), p, depth=scene.depth(0, normalized=True), K=f.K, c2w=f.c2w)
    assert iou(m, gt) > 0.9


def test_soft_edge_adds_blended_pixels_only() -> None:
    img = np.zeros((20, 20, 3), np.uint8)
    img[:] = (40, 40, 200)
    img[5:15, 5:15] = (220, 30, 30)
    mask = np.zeros((20, 20), bool)
    mask[5:15, 5:15] = True
    assert np.array_equal(add_soft_edge(img, mask), mask)  # a sharp edge stays as it is
    img[5:15, 15] = (130, 35, 115)  # a half-covered column right of the object
    grown = add_soft_edge(img, mask)
    assert grown[5:15, 15].all() and np.count_nonzero(grown) == 110


# --------------------------------------------------------------------------------------------
# propagation
# --------------------------------------------------------------------------------------------


def test_propagation_with_depth(scene: Scene) -> None:
    gts = true_masks(scene)
    assert choose_method(scene, 0) == "depth"
    res = object_masks(scene, {"points": [click(gts[0])]})
    assert res.method == "depth" and len(res.masks) == len(scene)
    ious = [iou(m, g) for m, g in zip(res.masks, gts, strict=True)]
    assert np.median(ious) > 0.85 and min(ious) > 0.7, ious


def test_propagation_from_a_middle_frame_goes_both_ways(scene: Scene) -> None:
    gts = true_masks(scene)
    masks = propagate(scene, 4, gts[4])
    ious = [iou(m, g) for m, g in zip(masks, gts, strict=True)]
    assert min(ious[:4]) > 0.8 and min(ious[5:]) > 0.8, ious


def test_depth_propagation_remembers_the_neighbour_it_left_out(tmp_path: Path, monkeypatch) -> None:
    """A blue box and a red can beside it, depth smoothed across their edges (as an estimate's hole
    filling joins them): the can is one depth region with the box and within the cloud's growth
    radius. Left out of the prompt frame's mask, it is remembered as not the object, and no later
    frame's mask takes it; without that memory (the control) the first frame it touches the box in
    takes it, and the cloud keeps it from then on."""
    spec = tiny_spec("pair", frames=12, size=(96, 72), support=floor(texture="noise"), objects=[
        box(size=(0.12, 0.12, 0.12), position=[-0.07, 0.0], yaw_deg=0, color=[0.2, 0.4, 0.85]),
        {"name": "can", "shape": "cylinder", "radius": 0.035, "height": 0.1, "position": [0.07, 0.0],
         "color": [0.85, 0.2, 0.1]}])
    sc = simulate_and_import(tmp_path, spec, "pair")
    for f in sc.frames:
        np.save(sc.root / f.depth, ndimage.gaussian_filter(np.load(sc.root / f.depth).astype(np.float64), 2.5))
    boxes, cans = (load_masks(sc, tmp_path / "gt" / "masks" / o) for o in ("box", "can"))

    def taken() -> tuple[list[float], list[int]]:
        masks = propagate(sc, 0, boxes[0])
        return [iou(m, b) for m, b in zip(masks, boxes, strict=True)], [int((m & c).sum()) for m, c in zip(masks, cans, strict=True)]

    ious, can_px = taken()
    assert min(ious) > 0.9 and max(can_px) <= 5, (ious, can_px)
    monkeypatch.setattr(DepthTracker, "_remember_around", lambda *args: None)
    ious, can_px = taken()
    assert np.median(ious) < 0.8 and np.median(np.array(can_px) / np.array([c.sum() for c in cans])) > 0.9, (ious, can_px)


def test_depth_propagation_takes_the_cloud_where_a_frame_has_no_depth(tmp_path: Path, monkeypatch) -> None:
    """An estimate leaves parts of an object without depth in some views (the fox's head seen from
    the side: no neighbour saw it): there the object cloud's splat stands in for the depth region,
    joined to it, so the part stays in the mask; without (the control) the mask loses it."""
    sc = simulate_and_import(tmp_path, red_box_spec(), "blind")
    gts = true_masks(sc)
    for k, f in enumerate(sc.frames):
        if k == 0:
            continue
        d = np.load(sc.root / f.depth)
        vs, us = np.nonzero(gts[k])
        left = gts[k] & (np.arange(d.shape[1])[None, :] < np.median(us))  # the object's left half: no depth
        np.save(sc.root / f.depth, np.where(left, 0.0, d).astype(np.float32))

    def ious() -> list[float]:
        return [iou(m, g) for m, g in zip(propagate(sc, 0, gts[0]), gts, strict=True)]

    with_splat = ious()
    assert np.median(with_splat) > 0.85, with_splat
    monkeypatch.setattr(DepthTracker, "_blind_splat", lambda self, u, v, z, valid, region, f: np.zeros_like(region))
    without = ious()
    assert np.median(without) < np.median(with_splat) - 0.1, (with_splat, without)


def test_a_negative_click_on_a_neighbour_keeps_it_out_of_every_frame(tmp_path: Path, monkeypatch) -> None:
    """A red box touching a lower blue box: one depth region. One click on the red box takes both
    (side by side, no pedestal split); a negative click on the blue one splits it off, and its
    colours travel with the mask (object_masks -> propagate -> DepthTracker), so no frame takes it."""
    spec = tiny_spec("two", frames=10, size=(96, 72), support=floor(texture="noise"), objects=[
        box(name="red", size=(0.12, 0.12, 0.12), position=[-0.06, 0.0], yaw_deg=0, color=[0.85, 0.15, 0.1], texture="plain"),
        box(name="blue", size=(0.12, 0.12, 0.08), position=[0.06, 0.0], yaw_deg=0, color=[0.15, 0.3, 0.85],
            texture="plain")])
    sc = simulate_and_import(tmp_path, spec, "two")
    red, blue = (load_masks(sc, tmp_path / "gt" / "masks" / o) for o in ("red", "blue"))
    handed = []
    init = DepthTracker.__init__

    def spy(self, *args, **kwargs):
        handed.append(kwargs.get("pedestal"))
        init(self, *args, **kwargs)

    monkeypatch.setattr(DepthTracker, "__init__", spy)
    whole = object_masks(sc, {"points": [click(red[0])]})
    assert handed[-1] is None and np.median([(m & b).sum() for m, b in zip(whole.masks, blue, strict=True)]) > 50
    split = object_masks(sc, {"points": [click(red[0])], "negative": [click(blue[0])]})
    assert split.method == "depth" and handed[-1] is not None
    assert max(int((m & b).sum()) for m, b in zip(split.masks, blue, strict=True)) <= 3
    assert np.median([iou(m, r) for m, r in zip(split.masks, red, strict=True)]) > 0.9


def test_propagation_without_depth_uses_flow(no_depth: Scene) -> None:
    gts = true_masks(no_depth)
    assert choose_method(no_depth, 0) == "flow"
    with pytest.raises(ValueError, match="has no depth"):
        choose_method(no_depth, 0, "depth")
    res = object_masks(no_depth, {"points": [click(gts[0])]})
    assert res.method == "flow"
    ious = [iou(m, g) for m, g in zip(res.masks, gts, strict=True)]
    assert np.median(ious) > 0.85 and min(ious) > 0.7, ious


def test_the_mask_step_grows_every_mask_once(scene: Scene, tmp_path: Path) -> None:
    """``dilation_px`` grows every written mask by a disk of that radius, whatever the source; the
    propagation itself returns the object's own masks."""
    gts = true_masks(scene)
    plain = propagate(scene, 0, gts[0])
    assert np.array_equal(plain[0], gts[0]) and plain[0] is not gts[0]
    for px in (0, 2):
        report = scene_masks(scene.root, tmp_path / f"m{px}", tmp_path / f"s{px}.png", None, dilation_px=px)
        assert report["dilation_px"] == px and report["source"] == "provided"
        written = load_masks(scene, tmp_path / f"m{px}", strict=True)
        for g, w in zip(gts, written, strict=True):
            if px == 0:
                assert np.array_equal(w, g)
            else:
                ring = w & ~g
                assert (w | g).sum() == w.sum() and ring.any()
                assert ndimage.distance_transform_edt(~g)[ring].max() <= np.sqrt(5) + 1e-6  # a radius-2 disk
    with pytest.raises(ValueError, match="dilation_px"):
        scene_masks(scene.root, tmp_path / "bad", tmp_path / "bad.png", None, dilation_px=-1)


def test_the_mask_step_never_reads_a_held_out_frame(scene: Scene, tmp_path: Path) -> None:
    """One mask per TRAINING frame (what the geometry and erase steps read strictly); the held-out
    frames get none and are never opened (their images are deleted here), and a prompt on a
    held-out frame is refused by name."""
    root = tmp_path / "scene"
    shutil.copytree(scene.root, root)
    cams = read_json(root / "cameras.json")
    for k, f in enumerate(cams["frames"]):
        f["split"] = "eval" if k % 4 == 3 else "train"
    write_json(root / "cameras.json", cams)
    held = Scene(root)
    assert held.indices("eval")
    for i in held.indices("eval"):  # a step that opened one would fail
        (root / held.frames[i].image).unlink()
    out = tmp_path / "m"
    report = scene_masks(root, out, tmp_path / "s.png", None)
    train = held.training()
    assert sorted(p.stem for p in out.glob("*.png")) == sorted(train.names) and report["frames"] == len(train)
    assert report["held_out_frames_unmasked"] == len(held) - len(train)
    assert all(m is not None for m in load_masks(train, out, strict=True))
    with pytest.raises(InputError, match=f"prompt's frame {held.names[3]} is a held-out frame"):
        scene_masks(root, tmp_path / "p", tmp_path / "p.png", {"frame": held.names[3], "points": [[10, 10]]})


# --------------------------------------------------------------------------------------------
# ONNX segmenter
# --------------------------------------------------------------------------------------------


def test_onnx_segmenter_contract(tmp_path: Path) -> None:
    img = np.zeros((24, 32, 3), np.uint8)
    img[4:12, 6:20] = (230, 20, 20)
    seg = OnnxSegmenter(red_model(tmp_path / "red.onnx"))
    assert not seg.uses_prior
    prob = seg.predict(img)
    assert prob.shape == (24, 32) and prob.dtype == np.float32
    assert (prob[4:12, 6:20] > 0.99).all() and (np.delete(prob.ravel(), np.flatnonzero(img[..., 0] > 0)) < 0.05).all()
    prior = np.zeros((24, 32), bool)
    prior[2:9, 3:30] = True
    echo = OnnxSegmenter(prior_model(tmp_path / "prior.onnx"))
    assert echo.uses_prior and np.array_equal(echo.predict(img, prior) > 0.5, prior)
    fixed = OnnxSegmenter(prior_model(tmp_path / "fixed.onnx", fixed=(16, 12)))
    assert fixed.size == (16, 12)
    assert iou(fixed.predict(img, prior) > 0.5, prior) > 0.8
    with pytest.raises(InputError, match="segmentation model not found"):
        OnnxSegmenter(tmp_path / "none.onnx")
    (tmp_path / "bad.onnx").write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a loadable ONNX model"):
        OnnxSegmenter(tmp_path / "bad.onnx")


def test_onnx_segmenter_end_to_end(scene: Scene, tmp_path: Path) -> None:
    gts = true_masks(scene)
    seg = OnnxSegmenter(red_model(tmp_path / "red4.onnx", channels=4))  # RGB + prior channel (unused weights)
    assert seg.prior_channel
    res = object_masks(scene, {"points": [click(gts[0])]}, segmenter=seg)
    assert iou(res.first, gts[0]) > 0.9
    ious = [iou(m, g) for m, g in zip(res.masks, gts, strict=True)]
    assert np.median(ious) > 0.85, ious


# --------------------------------------------------------------------------------------------
# contact sheet
# --------------------------------------------------------------------------------------------


def test_contact_sheet_size_and_overlay(scene: Scene, tmp_path: Path) -> None:
    n = len(scene)
    images = [scene.image(i) for i in range(n)]
    masks = true_masks(scene)
    masks[3] = None
    out = tmp_path / "sheet" / "masks.png"
    sheet = contact_sheet(images, masks, scene.names, out, cols=3, thumb_width=48)
    rows = -(-n // 3)
    expected = (rows * (36 + LABEL_HEIGHT), 3 * 48, 3)
    assert sheet.shape == expected
    assert np.asarray(Image.open(out)).shape == expected
    # the first cell is tinted red where the mask is, cell 3 (no mask) is the plain image
    cell0 = sheet[:36, :48].astype(int)
    plain0 = cv2.resize(images[0], (48, 36), interpolation=cv2.INTER_AREA).astype(int)
    assert np.abs(cell0 - plain0).sum() > 0
    cell3 = sheet[36 + LABEL_HEIGHT : 2 * 36 + LABEL_HEIGHT, 0:48].astype(int)
    assert np.array_equal(cell3, cv2.resize(images[3], (48, 36), interpolation=cv2.INTER_AREA).astype(int))
    with pytest.raises(ValueError, match="got 8 images, 7 masks"):
        contact_sheet(images, masks[:-1], scene.names, out)


def test_reanchoring_on_the_poses_cuts_drift_off(no_depth: Scene) -> None:
    """Masks that leaked onto the floor in a few frames are cut back to the pose-consistent hull;
    masks that agree with the hull are kept as they are, and a too-short sequence is left alone."""
    gts = true_masks(no_depth)
    drifted = [g.copy() for g in gts]
    bad = (2, 5)
    for i in bad:
        vs, us = np.nonzero(gts[i])
        drifted[i][vs.max() : vs.max() + 20, max(us.min() - 25, 0) : us.max() + 25] = True  # a floor patch below
        assert iou(drifted[i], gts[i]) < 0.7
    res = reanchor(no_depth, drifted, refine_on_colour(), protect=(0,))
    assert sorted(res.replaced) == list(bad)
    for i in bad:
        assert iou(res.masks[i], gts[i]) > 0.85, (i, iou(res.masks[i], gts[i]))
    for i in set(range(len(gts))) - set(bad):
        assert np.array_equal(res.masks[i], drifted[i])
    assert all(a is not None and a >= 0.8 for i, a in enumerate(res.agreement) if i not in bad)
    few = reanchor(no_depth, [m if i < 3 else np.zeros_like(m) for i, m in enumerate(drifted)], refine_on_colour())
    assert few.replaced == [] and few.voxels == 0
