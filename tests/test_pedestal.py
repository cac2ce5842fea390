"""The pedestal split of a one-click depth region (nerase.masks.pedestal): a statue on its plinth is
one region in depth and two in colour; a two-tone object is not split; a negative click splits."""

from __future__ import annotations

import numpy as np
import pytest

from nerase.masks import pedestal
from nerase.masks.pedestal import MIN_SEPARATION, cie_lab, is_floor, judge_pedestal, pedestal_pixels, split_pedestal

H, W = 120, 100
DARK, BRIGHT = (70, 50, 30), (225, 225, 215)


def scene(upper=DARK, lower=BRIGHT, noise: float = 6.0, seed: int = 0):
    """A 60 x 40 region: its upper 40 rows one colour, its lower 20 another (a statue on a plinth),
    on a mid-grey background, with texture noise."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W, 3), 128.0)
    region = np.zeros((H, W), bool)
    region[30:90, 30:70] = True
    img[30:70, 30:70] = upper
    img[70:90, 30:70] = lower
    img += rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), region


def test_a_plinth_of_another_material_under_the_click_is_split_off() -> None:
    img, region = scene()
    out = split_pedestal(img, region, np.array([[50, 45]]))
    assert out.split and "pedestal" in out.reason and out.separation >= MIN_SEPARATION
    truth = np.zeros_like(region)
    truth[30:70, 30:70] = True
    assert (out.region == truth).mean() > 0.995
    obj, ped = out.colours
    assert obj[0] < ped[0]  # the object is the darker part (CIELAB lightness)
    # the pedestal's colour model finds it in another picture of the scene
    side = pedestal_pixels(img, out.colours)
    assert side[72:88, 32:68].mean() > 0.99 and side[32:68, 32:68].mean() < 0.01


@pytest.mark.parametrize(
    "case, kwargs, click, why",
    [
        ("one material", {"lower": DARK}, [50, 45], "one material"),
        ("texture within one material", {"lower": (90, 65, 40), "noise": 12.0}, [50, 45], "one material"),
        ("the click on the lower part", {}, [50, 80], "not under the clicked part"),
    ],
)
def test_no_split_without_a_pedestal(case, kwargs, click, why) -> None:
    img, region = scene(**kwargs)
    out = split_pedestal(img, region, np.array([click]))
    assert not out.split and why in out.reason, (case, out.reason)
    assert out.region is region and out.colours is None


def test_shading_on_one_curved_surface_is_not_a_pedestal() -> None:
    """A ball lit from above: bright on top, dark below, no edge between (a smooth ramp)."""
    img, region = scene(noise=4.0)
    ramp = np.linspace(235, 50, 60)[:, None, None] * np.array([1.0, 0.85, 0.3])
    img[30:90, 30:70] = np.clip(ramp + np.random.default_rng(2).normal(0, 4, (60, 40, 3)), 0, 255).astype(np.uint8)
    out = split_pedestal(img, region, np.array([[50, 40]]))
    assert not out.split and "shading" in out.reason, out.reason


def test_a_two_tone_object_side_by_side_is_kept_whole() -> None:
    img, region = scene()
    img[30:90, 30:50] = DARK  # left half dark, right half bright, top to bottom
    img[30:90, 50:70] = BRIGHT
    out = split_pedestal(img, region, np.array([[40, 60]]))
    assert not out.split and "not under" in out.reason
    # unless the user says the bright half is not the object
    out = split_pedestal(img, region, np.array([[40, 60]]), negative=np.array([[60, 60]]))
    assert out.split and "negative click" in out.reason
    assert out.region[30:90, 31:49].all() and not out.region[:, 51:].any()


def test_a_negative_click_on_the_clicked_colour_changes_nothing() -> None:
    img, region = scene(lower=DARK)
    out = split_pedestal(img, region, np.array([[50, 45]]), negative=np.array([[50, 80]]))
    assert not out.split and "share the clicked part's colour" in out.reason


def test_a_small_or_scattered_other_colour_is_not_a_pedestal() -> None:
    img, region = scene()
    img[70:85, 30:70] = DARK  # the bright part a thin strip at the bottom: too small a part
    lab = cie_lab(img)
    obj = region.copy()
    obj[85:90] = False
    ok, why, _ = judge_pedestal(lab, obj, region & ~obj)
    assert not ok and "too small" in why
    rng = np.random.default_rng(1)
    speckle = region & (rng.random(region.shape) < 0.3)  # scattered bright pixels, not one part
    img, _ = scene(lower=DARK)
    img[speckle] = BRIGHT
    ok, why, _ = judge_pedestal(cie_lab(img), region & ~speckle, speckle)
    assert not ok and "scattered" in why, why


def test_degenerate_regions() -> None:
    img, region = scene()
    assert not split_pedestal(img, region, np.array([[5, 5]])).split  # click outside the region
    tiny = np.zeros_like(region)
    tiny[50:55, 50:55] = True
    assert not split_pedestal(img, tiny, np.array([[52, 52]])).split
    flat = np.full_like(img, 100)
    out = split_pedestal(flat, region, np.array([[50, 45]]))  # one colour exactly: no NaN, no split
    assert not out.split


def test_only_a_floor_carries_a_pedestal() -> None:
    """On a wall (a trophy's plaque under its head) the other part is the object's mount: kept,
    unless a negative click says otherwise."""
    img, region = scene()
    out = split_pedestal(img, region, np.array([[50, 45]]), on_floor=False)
    assert not out.split and "no floor" in out.reason
    assert split_pedestal(img, region, np.array([[50, 45]]), negative=np.array([[50, 80]]), on_floor=False).split
    # a camera looking along +z (OpenCV axes, y down), tilted 30 degrees down: the world's up is -y
    tilt = np.radians(30)
    c2w = np.eye(4)
    c2w[:3, :3] = [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
    assert is_floor(np.array([0.0, -1.0, 0.0]), c2w) and is_floor(np.array([0.0, 1.0, 0.0]), c2w)
    assert not is_floor(np.array([0.0, 0.0, -1.0]), c2w)  # the wall the camera faces
    assert not is_floor(np.array([1.0, 0.0, 0.0]), c2w)


def box_points(flat_lower: bool = True, flat_upper: bool = True) -> np.ndarray:
    """World points of the region of :func:`scene`: the upper part the top of a box (z = 1 - y,
    a plane) or a bump, the lower part its front face (z = 1, a plane) or a bump."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    x, y = u / 100.0, v / 100.0
    bump = 0.1 * np.sin(u / 6.0) * np.cos(v / 7.0)
    z = np.where(v < 70, 1.0 - y + (0 if flat_upper else bump), 1.0 + (0 if flat_lower else bump))
    return np.stack([x, y, z], axis=-1)


def test_the_shaded_face_of_a_plain_box_is_not_a_pedestal() -> None:
    """Lit top over shaded front of a plain box: colours apart by lightness alone, a crease between
    (an edge): tests 1-4 pass, the flat faces fail test 5. Curved parts (a statue, a round plinth) pass."""
    img, region = scene(upper=(200, 170, 120), lower=(150, 125, 85), noise=4.0)
    click = np.array([[50, 45]])
    assert split_pedestal(img, region, click).split  # without the 3D points it would be cut
    out = split_pedestal(img, region, click, points=box_points())
    assert not out.split and "flat face" in out.reason, out.reason
    assert not split_pedestal(img, region, click, points=box_points(flat_lower=False)).split  # the top is flat
    assert split_pedestal(img, region, click, points=box_points(False, False)).split
    sparse = box_points(False, False)
    sparse[70:90] = np.nan  # the plinth without depth: no way to tell
    out = split_pedestal(img, region, click, points=sparse)
    assert not out.split and "too few points" in out.reason


def test_box_prompts_and_clicks_beside_the_region() -> None:
    img, region = scene()
    out = split_pedestal(img, region, np.array([[50, 45]]), automatic=False)  # a box prompt's centre
    assert not out.split and "box prompt" in out.reason
    out = split_pedestal(img, region, np.array([[27, 45]]))  # 3 px left of the region: snapped onto it
    assert out.split
    # a negative click beside the region marks background, not a part: the tests decide as without it
    out = split_pedestal(img, region, np.array([[50, 45]]), negative=np.array([[50, 92]]))
    assert out.split and "pedestal" in out.reason


def test_a_negative_click_carries_colours_only_when_they_tell_the_parts_apart(monkeypatch) -> None:
    img, region = scene()
    args = (img, region, np.array([[50, 45]]))
    out = split_pedestal(*args, negative=np.array([[50, 85]]))
    assert out.split and out.colours is not None and out.separation >= MIN_SEPARATION
    monkeypatch.setattr(pedestal, "MIN_SEPARATION", out.separation + 1.0)  # as if the colours were close
    out = split_pedestal(*args, negative=np.array([[50, 85]]))
    assert out.split and out.colours is None  # the prompt frame split, nothing for the other frames


def test_the_pedestal_sim_one_click_on_the_figure_leaves_the_plinth_out(tmp_path) -> None:
    """Through the simulator and the mask step, on a scene the thresholds were not set on
    (config/sim/pedestal.yaml: a bronze figure standing on a stone plinth, ``elevation``): the
    simulator stands the figure on the plinth, and one click on the figure with exact depth gives
    its mask without the plinth in every frame; with the split off the depth region is figure and
    plinth (measured at 8 frames of 128x96: median IoU 1.0 against 0.37)."""
    import json
    from pathlib import Path
    from unittest import mock

    from nerase.importers import import_scene
    from nerase.masks import first_frame, object_masks
    from nerase.masks.pedestal import PedestalSplit
    from nerase.scene import Scene, read_mask
    from nerase.sim.render import simulate
    from nerase.sim.spec import load_spec

    spec = load_spec(Path(__file__).resolve().parents[1] / "config" / "sim" / "pedestal.yaml")
    spec["frames"], spec["image"]["width"], spec["image"]["height"] = 8, 128, 96
    simulate(spec, tmp_path / "capture", tmp_path / "gt", progress=False)
    figure, plinth = json.loads((tmp_path / "gt" / "scene.json").read_text())["objects"]
    top = plinth["box"]["center"][2] + plinth["box"]["half_extents"][2]
    assert abs(figure["box"]["center"][2] - figure["box"]["half_extents"][2] - top) < 1e-6  # it stands on it
    import_scene(tmp_path / "capture", tmp_path / "scene", "pedestal", {})
    scene = Scene(tmp_path / "scene")
    truth = [read_mask(tmp_path / "gt" / "masks" / "figure" / f"{n}.png") for n in scene.names]
    px = np.argwhere(truth[0])
    v, u = px[np.abs(px - px.mean(axis=0)).sum(axis=1).argmin()]  # the figure's middle in the first frame
    prompt = {"frame": scene.names[0], "points": [[int(u), int(v)]], "object": "figure"}

    def median_iou(res) -> float:
        return float(np.median([(m & g).sum() / (m | g).sum() for m, g in zip(res.masks, truth, strict=True)]))

    on = median_iou(object_masks(scene, prompt))
    with mock.patch.object(first_frame, "split_pedestal",
                           lambda image, region, *a, **k: PedestalSplit(region, False, "off")):
        off = median_iou(object_masks(scene, prompt))
    assert on > 0.9 and off < 0.6, (on, off)
