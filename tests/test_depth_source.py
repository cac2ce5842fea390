"""Where every step's depth comes from (scene option ``depth_source``): the capture's sensor depth,
the depth step's multi-view estimate (``nerase.steps.depth``), or none.

Unit tests of the pieces (the scene opened with estimated depth, discovery's choice, the import
withholding depth, the confidence-weighted depth loss, the erased scene carrying the estimate, the
occupancy bounds never inverted) and one workflow test: with ``depth_source: estimated`` on an
RGB-D capture whose depth maps are replaced by noise, every output (normalization, depth, masks,
geometry, erased frames, stage one) is byte-identical to the clean capture's, and the geometry
from the estimated depth still finds the box.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from PIL import Image
from test_workflow import tensors
from tiny_scene import RED, box, orbit, red_box_spec, simulate_and_import
from workflow_runner import snakemake

from nerase.discovery import SceneSpec
from nerase.field.losses import depth_huber_loss
from nerase.geometry.occupancy import _grown_bounds
from nerase.importers import import_scene
from nerase.io import InputError
from nerase.scene import Scene, open_scene
from nerase.sim.render import simulate
from nerase.steps.depth import estimate_scene_depth
from nerase.steps.erase import write_erased_scene


@pytest.fixture(scope="module")
def rgbd(tmp_path_factory) -> Path:
    """A red box on a checker floor, 10 frames at 96 x 72 on a 90 degree arc, two held out, imported
    with its sensor depth; the depth step run on it (``root/depth``)."""
    root = tmp_path_factory.mktemp("depthsource")
    spec = red_box_spec("dsrc", frames=10, path=orbit(height_jitter=0.01, jitter=0.003, arc_deg=90))
    simulate_and_import(root, spec, "dsrc", {"holdout": {"every": 5}})
    estimate_scene_depth(root / "scene", root / "depth", root / "depth_sheet.png")
    return root


def test_scene_with_estimated_depth_reads_the_estimate_and_never_its_own(rgbd: Path) -> None:
    own = Scene(rgbd / "scene")
    est = own.with_depth("estimated", rgbd / "depth")
    assert own.depth_origin == "sensor" and est.depth_origin == "estimated"
    train, held = own.indices("train"), own.indices("eval")
    assert held and all(est.frames[i].depth is None and est.confidence(i) is None for i in held)
    for i in train:
        z = np.load(rgbd / "depth" / "depth" / f"{own.frames[i].name}.npy")
        assert np.array_equal(est.depth(i), z) and not np.array_equal(z, own.depth(i))
        c = est.confidence(i)
        assert c.dtype == np.float32 and np.array_equal(c > 0, z > 0) and c.max() <= 1.0
    # the estimate is in source units like sensor depth: median relative error against it small
    i = train[0]
    v = est.depth(i) > 0
    assert np.median(np.abs(est.depth(i)[v] - own.depth(i)[v]) / own.depth(i)[v]) < 0.02
    # sensor depth without a confidence file: 1 wherever there is depth; none: no depth anywhere
    assert np.array_equal(own.confidence(i), (own.depth(i) > 0).astype(np.float32))
    none = open_scene(rgbd / "scene", "none")
    assert all(f.depth is None for f in none.frames) and none.depth(i) is None
    with pytest.raises(InputError, match="depth step's folder"):
        own.with_depth("estimated", rgbd / "missing")
    with pytest.raises(ValueError, match="depth origin"):
        own.with_depth("lidar")


def test_depth_step_report_and_sheet(rgbd: Path) -> None:
    names = Scene(rgbd / "scene").training().names
    assert sorted(p.stem for p in (rgbd / "depth" / "depth").glob("*.npy")) == sorted(names)
    assert sorted(p.stem for p in (rgbd / "depth" / "confidence").glob("*.npy")) == sorted(names)
    assert (rgbd / "depth_sheet.png").stat().st_size > 0


def test_depth_step_errors_name_the_problem(rgbd: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown option"):
        estimate_scene_depth(rgbd / "scene", tmp_path / "d", tmp_path / "s.png", {"planes": 3})
    # one training frame: no multi-view depth, and nothing is written
    meta = json.loads((rgbd / "scene" / "cameras.json").read_text())
    for f in meta["frames"][1:]:
        f["split"] = "eval"
    one = tmp_path / "one"
    shutil.copytree(rgbd / "scene", one)
    (one / "cameras.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="at least two training frames"):
        estimate_scene_depth(one, tmp_path / "d", tmp_path / "s.png")
    assert not (tmp_path / "d").exists()


def test_discovery_chooses_the_depth_and_withholds_sensor_depth_at_import(tmp_path: Path) -> None:
    rgbd = SceneSpec("a", tmp_path, "rgbd", {})
    photos = SceneSpec("b", tmp_path, "llff", {})
    assert rgbd.depth_source == "sensor" and photos.depth_source == "estimated"
    assert "depth" not in rgbd.import_options()
    withheld = SceneSpec("c", tmp_path, "rgbd", {"depth_source": "estimated", "depth": {"scale": 1e-3}})
    assert withheld.depth_source == "estimated"
    assert withheld.import_options()["depth"] == {"scale": 1e-3, "withhold": True}
    assert SceneSpec("d", tmp_path, "llff", {"depth_source": "none"}).depth_source == "none"
    assert "estimated" in photos.input_quality()["depth"]
    with pytest.raises(InputError, match="brings no depth"):
        _ = SceneSpec("e", tmp_path, "llff", {"depth_source": "sensor"}).depth_source


def test_withheld_depth_is_never_read_at_import(rgbd: Path, tmp_path: Path) -> None:
    capture = tmp_path / "capture"
    shutil.copytree(rgbd / "capture", capture)
    for p in capture.glob("*.depth.png"):
        p.write_bytes(b"not a png")  # read, it would be an error naming the file
    report = import_scene(capture, tmp_path / "scene", "w", {"depth": {"withhold": True}})
    scene = Scene(tmp_path / "scene")
    assert all(f.depth is None for f in scene.frames) and not scene.meta["has_depth"]
    assert any("withheld" in n for n in report.get("notes", [])), report
    with pytest.raises(InputError, match="depth"):
        import_scene(capture, tmp_path / "scene2", "w", {})


def test_depth_loss_confidence_weights_each_ray() -> None:
    depth = np.array([1.0, 1.0, 1.0, 2.0], np.float32)
    target = np.array([1.1, 1.5, 0.0, 2.0], np.float32)
    plain = depth_huber_loss(depth, target, 0.1, 0.2)
    ones = depth_huber_loss(depth, target, 0.1, 0.2, np.ones(4, np.float32))
    assert plain[0] == ones[0] and np.array_equal(plain[1], ones[1])
    half = depth_huber_loss(depth, target, 0.1, 0.2, np.array([0.5, 0.0, 1.0, 1.0], np.float32))
    assert half[1][1] == 0.0 and half[1][0] == pytest.approx(0.5 * plain[1][0]) and half[1][2] == 0.0
    assert half[0] == pytest.approx(0.1 * (0.5 * 0.5 * 0.25) / 3)


def test_erased_scene_carries_the_estimated_depth_and_its_confidence(rgbd: Path, tmp_path: Path) -> None:
    full = open_scene(rgbd / "scene", "estimated", rgbd / "depth")
    train = full.training()
    erased = {}
    for i, f in enumerate(train.frames):
        m = np.zeros((f.height, f.width), bool)
        m[20:40, 30:60] = True
        erased[f.name] = (train.image(i).astype(np.float32) / 255.0, m)
    write_erased_scene(full, erased, tmp_path / "erased", {})
    out = Scene(tmp_path / "erased")
    assert out.depth_origin == "estimated" and out.with_depth("sensor").depth_origin == "estimated"
    for i, f in enumerate(out.frames):
        if f.split == "eval":
            assert f.depth is None  # never estimated, and the sensor's is not carried
            continue
        z, c = out.depth(i), out.confidence(i)
        assert not z[20:40, 30:60].any() and not c[20:40, 30:60].any()
        zi = full.depth(i).copy()
        zi[20:40, 30:60] = 0
        assert np.array_equal(z, zi) and np.array_equal(c > 0, z > 0)


def test_grown_occupancy_bounds_are_never_inverted() -> None:
    """An occupancy touching the border of bounds already past the scene limit (an LLFF object
    beyond the normalized box): growing must keep lo <= hi (it used to clip hi below lo, and the
    grid allocation raised 'negative dimensions are not allowed')."""
    lo, hi = np.array([-0.2, 0.1, 1.552]), np.array([0.3, 0.6, 1.7])
    touch = np.array([[True, False, True], [True, True, True]])
    lo2, hi2 = _grown_bounds(lo, hi, touch)
    assert np.all(lo2 <= lo) and np.all(hi2 >= hi) and np.all(lo2 <= hi2)
    assert hi2[2] == 1.7 and lo2[2] < 1.552  # past the limit: not pulled back; the free side grows
    lo3, hi3 = _grown_bounds(np.array([1.6, 1.6, 1.6]), np.array([1.7, 1.7, 1.7]), np.ones((2, 3), bool))
    assert np.all(lo3 <= hi3)


def _without_paths(obj):
    """A cameras.json record without the capture's file paths (``source``, ``source_image``)."""
    if isinstance(obj, dict):
        return {k: _without_paths(v) for k, v in obj.items() if k not in ("source", "source_image")}
    return [_without_paths(v) for v in obj] if isinstance(obj, list) else obj


@pytest.mark.integration
def test_withheld_sensor_depth_reaches_nothing(tmp_path: Path) -> None:
    """depth_source: estimated on an RGB-D capture: its depth maps replaced by noise, every output of
    the chain (scene, depth, masks, geometry, erased frames, stage one) is byte-identical; the
    geometry from the estimated depth finds the box (IoU with the truth measured 0.48 on this tiny
    96 x 72 capture, 0.67 from its sensor depth: the estimate has holes on the box's top, so less
    of the visual hull's roof is carved and the box comes out too tall)."""
    spec = red_box_spec("withheld", frames=12, path=orbit(height_jitter=0.01, jitter=0.003, arc_deg=120),
                        objects=[box(color=list(RED))])
    simulate(spec, tmp_path / "clean", tmp_path / "gt", progress=False)
    shutil.copytree(tmp_path / "clean", tmp_path / "poisoned")
    rng = np.random.default_rng(3)
    for p in sorted((tmp_path / "poisoned").glob("*.depth.png")):
        shape = np.asarray(Image.open(p)).shape
        cv2.imwrite(str(p), rng.integers(1, 60000, shape[:2], dtype=np.uint16))
    field = {"preset": "fast", "max_time_s": 100000, "max_steps": 40, "resolution_schedule": [[0, 24]], "batch_rays": 1024,
             "eval_max_views": 1}
    outputs = {}
    for name in ("clean", "poisoned"):
        cfg = {"scenes": {"demo": {"enabled": False},
                          "cap": {"path": str(tmp_path / name), "depth_source": "estimated", "remove": True,
                                  "holdout": {"every": 6}}},
               "field": field, "removal": {"stage2": {"max_steps": 5}}}
        work = tmp_path / f"work_{name}"
        work.mkdir()
        snakemake(work, cfg, "results/cap/erased/method", "results/cap/stage1/field.pt")
        res = work / "results" / "cap"
        outputs[name] = {str(p.relative_to(res)): p.read_bytes() for p in sorted(res.rglob("*"))
                         if p.is_file() and not p.name.endswith(("_report.json", "_sheet.png", ".pt", ".json", ".csv"))}
        for p in sorted(res.rglob("cameras.json")):  # all but the capture's paths, which differ
            outputs[name][str(p.relative_to(res))] = _without_paths(json.loads(p.read_text()))
        for p in sorted((res / "geometry").glob("*.json")):
            outputs[name][f"geometry/{p.name}"] = json.loads(p.read_text())
        curve = (res / "stage1" / "curve.csv").read_text().splitlines()  # without its wall-clock column
        cols = curve[0].split(",")
        outputs[name]["stage1/curve.csv"] = [[v for c, v in zip(cols, row.split(","), strict=True) if "time" not in c]
                                             for row in curve]
        outputs[name]["stage1/field.pt"] = tensors(torch.load(res / "stage1" / "field.pt", map_location="cpu",
                                                              weights_only=False))
    clean, poisoned = outputs["clean"], outputs["poisoned"]
    assert clean.keys() == poisoned.keys() and any(k.startswith("depth/depth/") for k in clean)
    changed = sorted(k for k in clean if clean[k] != poisoned[k])
    assert not changed, changed
    res = tmp_path / "work_clean" / "results" / "cap"
    assert not (res / "scene" / "depth").exists()
    assert json.loads((res / "geometry" / "plane.json").read_text())["depth_source"] == "estimated"
    assert json.loads((res / "stage1" / "train_report.json").read_text())["depth_source"] == "estimated"
    from nerase.geometry import box_iou
    from nerase.rays import Box

    w = json.loads((res / "geometry" / "box.json").read_text())["world"]
    t = json.loads((tmp_path / "gt" / "scene.json").read_text())["objects"][0]["box"]
    iou = box_iou(Box(np.array(w["center"]), np.array(w["axes"]), np.array(w["half_extents"])),
                  Box(np.array(t["center"]), np.array(t["axes"]), np.array(t["half_extents"])))
    assert iou > 0.4, iou


def _masks_dir(scene: Scene, out: Path) -> Path:
    """The scene's own (simulator) masks of its training frames, as the mask step writes them."""
    out.mkdir()
    train = scene.training()
    for i, f in enumerate(train.frames):
        Image.fromarray(train.mask(i).astype(np.uint8) * 255).save(out / f"{f.name}.png")
    return out


def test_plane_from_three_clicks_on_estimated_depth(rgbd: Path, tmp_path: Path) -> None:
    """geometry.plane: {frame, points}: the plane through three clicked floor pixels, lifted by the
    estimated depth, agrees with the fitted one (measured 0.3 degrees; clicks spread over the floor) and is recorded as clicked."""
    from nerase.steps.geometry import removal_geometry

    scene = Scene(rgbd / "scene")
    masks = _masks_dir(scene, tmp_path / "masks")
    fit = tmp_path / "fit"
    removal_geometry(rgbd / "scene", masks, fit, depth="estimated", depth_dir=rgbd / "depth")
    frame = scene.training().names[0]
    clicks = {"frame": frame, "points": [[10, 66], [86, 66], [10, 40]]}
    clicked = tmp_path / "clicked"
    removal_geometry(rgbd / "scene", masks, clicked, depth="estimated", depth_dir=rgbd / "depth", plane_mode=clicks)
    a, b = (json.loads((d / "plane.json").read_text()) for d in (fit, clicked))
    assert b["mode"] == "clicked" and b["clicks"] == clicks and b["depth_source"] == "estimated"
    angle = np.degrees(np.arccos(min(1.0, abs(float(np.dot(a["normal"], b["normal"]))))))
    assert angle < 2.0, angle
    truth = json.loads((rgbd / "gt" / "scene.json").read_text())["plane"]["normal"]
    assert np.degrees(np.arccos(min(1.0, abs(float(np.dot(a["world"]["normal"], truth)))))) < 1.0
    for bad, match in (({"frame": frame, "points": [[10, 66], [30, 66], [50, 66.2]]}, "nearly on one line"),
                       ({"frame": frame, "points": [[10, 66], [86, 66], [48, 99]]}, "outside"),
                       ({"frame": "nope", "points": [[10, 66], [86, 66], [48, 56]]}, "not a training frame")):
        with pytest.raises(InputError, match=match):
            removal_geometry(rgbd / "scene", masks, tmp_path / "bad", depth="estimated", depth_dir=rgbd / "depth",
                             plane_mode=bad)


def test_plane_refusal_says_why_and_what_to_do(rgbd: Path, tmp_path: Path) -> None:
    """No plane in the depth beside the object (here: every depth map a random field): the error
    names the depth, the points and the reason, and offers the three-click plane and plane: none."""
    from nerase.steps.geometry import removal_geometry

    scene = Scene(rgbd / "scene")
    masks = _masks_dir(scene, tmp_path / "masks")
    noisy = tmp_path / "depth"
    shutil.copytree(rgbd / "depth", noisy)
    rng = np.random.default_rng(0)
    for p in (noisy / "depth").glob("*.npy"):
        z = np.load(p)
        np.save(p, np.where(z > 0, rng.uniform(0.2, 3.0, z.shape), 0).astype(np.float32))
    with pytest.raises(InputError) as err:
        removal_geometry(rgbd / "scene", masks, tmp_path / "g", depth="estimated", depth_dir=noisy)
    msg = str(err.value)
    assert "estimated depth" in msg and "points sampled" in msg and "plane fit:" in msg
    assert "three clicks" in msg and "plane: none" in msg and not (tmp_path / "g").exists()


def test_wall_mounted_object_has_the_wall_as_its_support(tmp_path: Path) -> None:
    """A support plane need not be horizontal: a plaque on a vertical wall (the fox capture's case),
    from estimated depth. The plane found is the wall (normal within 1 degree of the truth's,
    horizontal; measured 0.15), the box stands on it in front (IoU measured 0.75: before the box
    took the side of the wall most occupied vertices lay on, and the vote keeps the unseen space
    behind the wall, IoU 0.001), the never-seen area is the plaque's footprint on the wall
    (0.0417 m2 against the truth's 0.0418)."""
    from nerase.geometry import box_iou
    from nerase.rays import Box
    from nerase.sim.spec import load_spec
    from nerase.steps.geometry import removal_geometry

    spec = load_spec(Path(__file__).resolve().parents[1] / "config" / "sim" / "wall_plaque.yaml")
    spec = {**spec, "frames": 16, "image": {**spec["image"], "width": 128, "height": 96}}
    scene = simulate_and_import(tmp_path, spec, "wall", {"depth": {"withhold": True}})
    estimate_scene_depth(tmp_path / "scene", tmp_path / "depth", tmp_path / "sheet.png")
    masks = _masks_dir(scene, tmp_path / "masks")
    report = removal_geometry(tmp_path / "scene", masks, tmp_path / "geo", depth="estimated", depth_dir=tmp_path / "depth")
    truth = json.loads((tmp_path / "gt" / "scene.json").read_text())
    plane = json.loads((tmp_path / "geo" / "plane.json").read_text())
    n, nt = np.asarray(plane["world"]["normal"]), np.asarray(truth["plane"]["normal"])
    assert abs(nt[2]) < 1e-9  # the truth: a vertical wall
    assert np.degrees(np.arccos(min(1.0, abs(float(n @ nt))))) < 1.0
    w = json.loads((tmp_path / "geo" / "box.json").read_text())["world"]
    t = truth["objects"][0]["box"]
    iou = box_iou(Box(np.array(w["center"]), np.array(w["axes"]), np.array(w["half_extents"])),
                  Box(np.array(t["center"]), np.array(t["axes"]), np.array(t["half_extents"])))
    assert iou > 0.7, iou
    area_true = truth["nsa"][0]["area_m2"]
    assert abs(report["nsa_area_world_m2"] - area_true) < 0.3 * area_true, (report["nsa_area_world_m2"], area_true)


def test_sparse_method_triangulates_with_the_poses_fixed(rgbd: Path, tmp_path: Path) -> None:
    """depth_estimation: {method: sparse}: SIFT matches triangulated with the known poses: few pixels,
    but where there is depth it agrees with the sensor's (measured: 40 pixels over the 8 training
    frames, median relative error 1.3 %, the worst 28 %)."""
    rep = estimate_scene_depth(rgbd / "scene", tmp_path / "d", tmp_path / "s.png", {"method": "sparse"})
    assert "SIFT" in rep["method"] and rep["valid_share_mean"] < 0.05
    own = Scene(rgbd / "scene")
    est = own.with_depth("estimated", tmp_path / "d")
    rel = []
    for i in own.indices("train"):
        z, zt = est.depth(i), own.depth(i)
        v = (z > 0) & (zt > 0)
        rel.append(np.abs(z[v] - zt[v]) / zt[v])
    rel = np.concatenate(rel)
    assert len(rel) > 20 and np.median(rel) < 0.02, (len(rel), np.median(rel))
    with pytest.raises(InputError, match="method must be"):
        estimate_scene_depth(rgbd / "scene", tmp_path / "e", tmp_path / "t.png", {"method": "lidar"})


def test_pose_refinement_rescues_depth_under_tracking_noise(tmp_path: Path) -> None:
    """Noisy (phone-tracking-like) poses: the plane sweep matches along wrong epipolar lines. With
    refine_poses auto the depth step detects it (feature tracks reproject worse than 0.75 px),
    refines the poses for the sweep and the depth is right again (measured: 16 % of the pixels with
    depth at a median error of 2.1 % without, 43 % at 1.7 % with); on exact poses auto keeps them."""
    from nerase.depth import estimate_depths

    spec = red_box_spec("noisy", frames=12, size=(128, 96), path=orbit(height_jitter=0.01, jitter=0.003, arc_deg=90),
                        support={"kind": "floor", "size": [6.0, 6.0], "texture": "noise"},
                        effects={"pose_noise": {"rot_deg": 0.4, "trans_m": 0.006}})
    scene = simulate_and_import(tmp_path, spec, "noisy", {"depth": {"withhold": True}})
    truth = {f.name: np.load(tmp_path / "gt" / "depth" / f"{f.name}.npy") for f in scene.frames}

    def errors(est):
        rel = []
        for i, d in zip(est.indices, est.depths, strict=True):
            z, zt = d / scene.scale, truth[scene.frames[i].name]
            v = (z > 0) & (zt > 0)
            rel.append(np.abs(z[v] - zt[v]) / zt[v])
        rel = np.concatenate(rel)
        return float(np.median(rel)), float(np.mean([(d > 0).mean() for d in est.depths]))

    off, auto = estimate_depths(scene, refine_poses="off"), estimate_depths(scene)
    (e_off, c_off), (e_auto, c_auto) = errors(off), errors(auto)
    rep = auto.pose_refinement
    assert rep["refined"] and rep["reprojection_px_median_given"] > 0.75
    assert rep["reprojection_px_after"]["median"] < 0.6 * rep["reprojection_px_before"]["median"]
    assert e_auto < e_off and c_auto > 2 * c_off, (e_off, c_off, e_auto, c_auto)
    exact = simulate_and_import(tmp_path / "exact", {**spec, "effects": {}}, "exact", {"depth": {"withhold": True}})
    kept = estimate_depths(exact).pose_refinement
    assert not kept["refined"] and kept["reprojection_px_median_given"] < 0.75, kept
