"""Integration: the real Snakemake workflow on tiny captures made by the tests."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from browser import assert_report_video_plays, browser, browser_missing
from capture_factory import K_matrix, cameras, write_colmap, write_polycam, write_rgbd, write_transforms
from claims import steadier_and_as_accurate
from conftest import shared_scene
from PIL import Image
from tiny_scene import GREY, box, orbit, red_box_spec
from workflow_runner import ROOT, snakemake

from nerase.geometry.box import box_iou
from nerase.metrics import psnr
from nerase.rays import Box
from nerase.scene import Scene, read_mask
from nerase.sim.render import simulate
from nerase.steps.removal_metrics import load_images
from nerase.video import probe

K = K_matrix()

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A dataset folder with one tiny scene per posed format (the Polycam one zipped)."""
    root = tmp_path_factory.mktemp("datasets") / "captures"
    cams = cameras()
    write_transforms(root / "tf", cams, K)
    write_colmap(root / "col", cams, K)
    write_rgbd(root / "rgbd", cams, K)
    pc = write_polycam(tmp_path_factory.mktemp("pc") / "pc", cams, K)
    with zipfile.ZipFile(root / "phone scan.zip", "w") as zf:
        for p in sorted(pc.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(pc))
    return root


def base_config(dataset: Path) -> dict:
    return {"datasets": [str(dataset)], "scenes": {"demo": {"enabled": False}}}


def test_dry_run_plans_one_import_per_scene(dataset: Path, tmp_path: Path) -> None:
    proc = snakemake(tmp_path, base_config(dataset), "imports", "-n", "--quiet", "rules")
    text = proc.stdout + proc.stderr
    assert "import_scene" in text
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("import_scene"))
    assert line.split()[-1] == "4", text


def test_run_imports_every_scene_then_nothing_to_do(dataset: Path, tmp_path: Path) -> None:
    cfg = base_config(dataset)
    cfg["scenes"]["rgbd"] = {"holdout": {"every": 2}}
    snakemake(tmp_path, cfg, "imports")
    for name in ("tf", "col", "rgbd", "phone_scan"):
        meta = json.loads((tmp_path / "results" / name / "scene" / "cameras.json").read_text())
        assert len(meta["frames"]) == 5
        assert (tmp_path / "results" / "logs" / "import_scene" / f"{name}.log").is_file()
        assert (tmp_path / "results" / "benchmarks" / "import_scene" / f"{name}.tsv").is_file()
    rep = json.loads((tmp_path / "results" / "rgbd" / "scene" / "import_report.json").read_text())
    assert rep["eval"] == 3
    again = snakemake(tmp_path, cfg, "imports", "-n")
    assert "Nothing to be done" in again.stdout + again.stderr


def test_failed_import_leaves_no_output_and_names_the_file(dataset: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    write_rgbd(bad / "broken", cameras(), K)
    (bad / "broken" / "frame-000001.color.png").write_bytes(b"not a png")
    proc = snakemake(tmp_path, {"datasets": [str(bad)], "scenes": {"demo": {"enabled": False}}}, "imports", check=False)
    assert proc.returncode != 0
    log = (tmp_path / "results" / "logs" / "import_scene" / "broken.log").read_text()
    assert "frame-000001.color.png: unreadable or corrupt image" in log
    assert not (tmp_path / "results" / "broken" / "scene").exists()
    assert not list((tmp_path / "results" / "broken").glob(".scene.tmp-*"))


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: None, "dataset folder does not exist"),
        (lambda d: d.mkdir(), "dataset folder has no scene sub-folders"),
        (lambda d: (d / "junk").mkdir(parents=True) or (d / "junk" / "a.txt").write_text("x"), "format not recognised"),
        (lambda d: (d / "empty").mkdir(parents=True), "scene folder is empty"),
    ],
)
def test_bad_dataset_folders_fail_at_start(tmp_path: Path, make, message: str) -> None:
    folder = tmp_path / "data"
    make(folder)
    proc = snakemake(tmp_path, {"datasets": [str(folder)], "scenes": {"demo": {"enabled": False}}}, "-n", check=False)
    assert proc.returncode != 0
    assert message in proc.stdout + proc.stderr
    assert str(folder) in proc.stdout + proc.stderr


def test_config_schema_rejects_unknown_options(dataset: Path, tmp_path: Path) -> None:
    cfg = base_config(dataset)
    cfg["scenes"]["tf"] = {"downscal": 2}
    proc = snakemake(tmp_path, cfg, "-n", check=False)
    assert proc.returncode != 0
    assert "downscal" in proc.stdout + proc.stderr


def test_explicit_scene_with_path_and_options(dataset: Path, tmp_path: Path) -> None:
    cfg = {"scenes": {"demo": {"enabled": False}, "mine": {"path": str(dataset / "tf"), "downscale": 2}}}
    snakemake(tmp_path, cfg, "imports")
    meta = json.loads((tmp_path / "results" / "mine" / "scene" / "cameras.json").read_text())
    assert meta["frames"][0]["width"] == 32


def test_lint_and_format_clean() -> None:
    lint = subprocess.run([sys.executable, "-m", "snakemake", "--lint", "-s", str(ROOT / "Snakefile"), "-d", str(ROOT)],
                          capture_output=True, text=True, timeout=300)
    assert lint.returncode == 0, lint.stdout + lint.stderr
    assert "Congratulations" in lint.stdout + lint.stderr
    fmt = subprocess.run([str(Path(sys.executable).parent / "snakefmt"), "--check", str(ROOT)],
                         capture_output=True, text=True, timeout=120)
    assert fmt.returncode == 0, fmt.stdout + fmt.stderr


@pytest.mark.shared
def test_plain_photos_are_posed_by_the_colmap_fallback(tmp_path: Path) -> None:
    """A scene of photos without poses runs colmap_sfm, then imports with COLMAP's cameras."""
    fox = shared_scene("fox")
    photos = tmp_path / "data" / "photos" / "images"
    photos.mkdir(parents=True)
    for p in sorted((fox / "images").glob("*.jpg"))[:12]:
        with Image.open(p) as im:
            im.resize((270, 480), Image.BICUBIC).save(photos / p.name, quality=95)
    cfg = {"datasets": [str(tmp_path / "data")], "scenes": {"demo": {"enabled": False}}, "colmap": {"max_image_size": 480}}
    snakemake(tmp_path, cfg, "imports")
    res = tmp_path / "results" / "photos"
    timings = json.loads((res / "colmap" / "timings.json").read_text())
    meta = json.loads((res / "scene" / "cameras.json").read_text())
    assert meta["format"] == "colmap"
    assert timings["num_registered"] >= 10 and len(meta["frames"]) == timings["num_registered"]
    assert set(timings["timings"]) >= {"features_s", "matching_s", "mapping_s", "total_s"}
    assert (tmp_path / "results" / "benchmarks" / "colmap_sfm" / "photos.tsv").is_file()


FAST_FIELD = {"preset": "fast", "max_time_s": 20, "max_steps": 80, "resolution_schedule": [[0, 32]], "batch_rays": 2048}


def half_size_demo(folder: Path) -> dict:
    """The demo scene's options with its simulator spec at half the frames (30) and half the size
    (128x96), the click scaled with it: the whole chain in about a third of the time."""
    spec = yaml.safe_load((ROOT / "config" / "sim" / "demo.yaml").read_text())
    spec["frames"] //= 2
    spec["image"].update(width=spec["image"]["width"] // 2, height=spec["image"]["height"] // 2)
    path = folder / "demo_half.yaml"
    path.write_text(yaml.safe_dump(spec))
    demo = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["scenes"]["demo"]
    prompt = {**demo["prompt"], "points": [[x // 2, y // 2] for x, y in demo["prompt"]["points"]]}
    return {"simulate": str(path), "prompt": prompt}


def test_default_config_simulates_imports_trains_and_renders_the_demo(tmp_path: Path) -> None:
    """The README's main job (with a tiny field budget, a short path, the demo at half its frames
    and size): simulate, import, masks, geometry, stage one, removal, stage two, renders, the path,
    the metrics, the mesh, isolation, the edit, boosting, the render sheet, the summary, the report."""
    boost = {"views": 2, "eval_views": 2, "steps": 10, "every": 5, "checkpoint_every": 5}
    # 200 steps: at 80 the half-size capture's 32^3 field is too soft for the isolation's surface level;
    # by steps alone (a time budget trains fewer on a loaded machine: 84 steps in 20 s beside a benchmark)
    field = {**FAST_FIELD, "max_steps": 200, "max_time_s": 600}
    cfg = {"field": field, "removal": {"path": {"frames": 8}}, "scenes": {"demo": {"boost": True, **half_size_demo(tmp_path)}},
           "boost": boost, "mesh": {"resolution": 96, "opacity": 0.05}, "isolate": {"opacity": 0.05}}
    snakemake(tmp_path, cfg)
    res = tmp_path / "results"
    report = json.loads((res / "demo" / "stage1" / "train_report.json").read_text())
    assert report["depth_supervision"] and report["steps"] > 0
    metrics = json.loads((res / "demo" / "stage1" / "render_metrics.json").read_text())
    # measured on the half-size demo: 24.3 dB on the training views, 23.8 dB held out (the full demo
    # at 80 steps: 24.6 / 24.5; an untrained field: 13.8 dB)
    assert len(metrics["views"]) == 30
    assert metrics["summary"]["train"]["psnr"] > 21.0 and metrics["summary"]["eval"]["psnr"] > 21.0, metrics["summary"]
    assert metrics["summary"]["eval"]["psnr_fitted"] > 20.0 and metrics["summary"]["eval"]["psnr_right"] > 20.0
    assert "psnr_fitted" not in metrics["summary"]["train"]
    assert len(list((res / "demo" / "stage1" / "renders" / "rgb").glob("*.png"))) == 30
    # the removal chain: erased frames of the method and the baselines (the 27 training frames; the 3
    # held-out ones copied through), stage two, the metrics table
    train = [v["name"] for v in metrics["views"] if v["split"] == "train"]
    assert len(train) == 27
    for kind in ("method", "skip", "per_frame", "unrectified", "pca_box"):
        assert len(list((res / "demo" / "erased" / kind / "images").glob("*.png"))) == 30, kind
        assert sorted(p.stem for p in (res / "demo" / "erased" / kind / "masks").glob("*.png")) == sorted(train)
    erased = json.loads((res / "demo" / "erased" / "method" / "inpaint_report.json").read_text())
    assert erased["reference"] and erased["carried_frames"] >= 25 and erased["reprojected_share"] > 0.5, erased
    assert erased["held_out_frames_copied"] == 3
    # the skip render no longer lands on the box: its depth inside the masks is off the box's surface
    assert erased["skip_checked_px"] > 1000 and erased["skip_still_on_object_share"] < 0.05, erased
    assert json.loads((res / "demo" / "geometry" / "box.json").read_text())["object_depth_inside"] > 0.9
    s2 = json.loads((res / "demo" / "stage2" / "method" / "train_report.json").read_text())
    assert s2["steps"] > 0
    assert len(list((res / "demo" / "stage2" / "method" / "renders" / "rgb").glob("*.png"))) == 30
    out = json.loads((res / "demo" / "removal" / "metrics.json").read_text())
    summary = out["methods"]
    assert len(summary) == 6 and all(np.isfinite(v["masked_psnr"]) for v in summary.values())
    assert "true masks of box" in out["mask_source"] and out["inputs"]["perfect"] == ["depth", "poses"]
    method = summary["nerase (erased frames)"]
    assert method["frames"] == 27 and set(method["splits"]) == {"train"}
    stage2 = summary["nerase (stage two)"]
    assert stage2["frames"] == 30 and set(stage2["splits"]) == {"train", "eval"}
    # masked PSNR inside the true mask, measured on the half-size demo (200 steps at 32^3): the
    # method's erased frames 31.5 dB, (a) per-frame 2D inpainting 24.4, (b) skip render 13.8, (c) no
    # plane estimation 31.0, (d) principal-axes box 31.5; stage two 26.9 (27.8 on the whole image).
    # The full demo at 80 steps: 33.0, 24.9, 15.4, 30.9, 33.0 and stage two 27.7
    assert method["masked_psnr"] > 30.0, summary
    # the photos carried in beat painting each frame, and (even with a tiny stage one) the field's own colours
    assert method["masked_psnr"] > summary["per-frame 2D inpainting (a)"]["masked_psnr"] + 4, summary
    assert method["masked_psnr"] > summary["skip render, no inpainting (b)"]["masked_psnr"] + 10, summary
    # (c) and (d) come close on this tiny scene: all three reproject the photos that saw the floor (60%
    # of the masked pixels). (d) carries the never-seen area by the plane as the method does, and
    # here its box changes neither the hole nor where it lands: the same score. (c) paints it in
    # every frame. The margins from three runs of this test's config (seeds 0, 1, 2): the method
    # 31.540 / 31.540 / 31.546 dB, (c) 30.962 / 31.325 / 30.640 (its lead 0.58, 0.22, 0.91), (d) equal
    # to the method in each
    assert method["masked_psnr"] > summary["no plane estimation (c)"]["masked_psnr"] + 0.1, summary
    assert method["masked_psnr"] >= summary["box on principal axes (d)"]["masked_psnr"] - 0.01, summary
    # flicker through the true plane, measured: the method 0.0074, per-frame painting 0.0213 (2.9x;
    # the full demo: 0.0032 against 0.0163)
    # (steadier, and at least as accurate: flicker alone rewards a steady wrong fill)
    assert steadier_and_as_accurate(method, summary["per-frame 2D inpainting (a)"], factor=0.5), summary
    assert stage2["psnr"] > 25.0, summary  # measured 27.8 (an untrained field: 13.8)
    assert all(stage2["splits"][s]["masked_psnr"] > 25.0 for s in ("train", "eval")), stage2["splits"]
    rows = (res / "demo" / "removal" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 30 + 5 * 27
    # the novel path, with and without the object, as PNG frames and MP4s
    for which in ("with_object", "without_object"):
        rep = json.loads((res / "demo" / "path" / f"{which}.json").read_text())
        assert rep["frames"] == 8 and (rep["consistency"].get("region_mean_abs_diff") is not None) == (which == "without_object")
        assert len(list((res / "demo" / "path" / which / "rgb").glob("*.png"))) == 8
        for video in ("rgb", "depth"):
            info = probe(res / "demo" / "path" / which / f"{video}.mp4")
            assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p" and info["frames"] == 8, info
            assert (res / "demo" / "path" / which / f"{video}.html").stat().st_size > 1000
    meta = json.loads((res / "demo" / "scene" / "cameras.json").read_text())
    assert meta["format"] == "rgbd" and meta["has_depth"] and meta["has_masks"]
    assert len(meta["frames"]) == 30 and meta["frames"][0]["width"] == 128
    assert (res / "sim" / "demo" / "gt" / "scene.json").is_file()
    assert "train:" in (res / "logs" / "train_stage1" / "demo.log").read_text()  # the progress bar is logged
    masks = json.loads((res / "demo" / "masks_report.json").read_text())
    assert masks["source"] == "prompt (depth)" and masks["frames"] == 27  # one click, propagated
    assert (res / "demo" / "mask_sheet.png").is_file() and len(list((res / "demo" / "masks").glob("*.png"))) == 27
    geo = res / "demo" / "geometry"
    for name in ("plane.json", "box.json", "nsa.json", "box_pca.json", "nsa_pca.json", "occupancy.ply", "geometry.png"):
        assert (geo / name).is_file()
    box = json.loads((geo / "box.json").read_text())["world"]
    truth = json.loads((res / "sim" / "demo" / "gt" / "scene.json").read_text())["objects"][0]["box"]
    # measured: half extents within 1.2 mm of the truth (the 2 px mask dilation grows them), the centre
    # within 0.3 mm, the axes within 0.1 degree
    assert np.allclose(box["half_extents"], truth["half_extents"], atol=0.005), (box, truth)
    assert np.allclose(box["center"], truth["center"], atol=0.005), (box, truth)
    assert np.allclose(np.abs(np.asarray(box["axes"]) @ np.asarray(truth["axes"]).T), np.eye(3), atol=0.01), (box, truth)
    # the accumulation maps of every render set, measured per view and summarized
    for renders, views in (("stage1", 30), ("stage2.method", 30), ("path.with_object", 8), ("path.without_object", 8)):
        rows = (res / "demo" / "accumulation" / f"{renders}.csv").read_text().splitlines()
        assert rows[0] == "view,split,ratio,mean,threshold" and len(rows) == 1 + views, renders
        acc = json.loads((res / "demo" / "accumulation" / f"{renders}.json").read_text())
        assert acc["splits"]["all"]["views"] == views and acc["threshold"] == 0.5
        assert 0.0 <= acc["splits"]["all"]["ratio_min"] <= acc["splits"]["all"]["ratio_mean"] <= 1.0
        assert set(acc["splits"]) == ({"all", "train", "eval"} if renders.startswith("stage") else {"all", "path"})
    # the demo's room is closed: every view of the trained field accumulates (measured 1.0)
    assert json.loads((res / "demo" / "accumulation" / "stage1.json").read_text())["splits"]["all"]["ratio_min"] > 0.95
    for rule in ("simulate", "import_scene", "object_masks", "removal_geometry", "train_stage1", "render_stage1"):
        assert (res / "logs" / rule / "demo.log").is_file()
        assert (res / "benchmarks" / rule / "demo.tsv").is_file()
    assert "accumulation ratio" in (res / "logs" / "accumulation" / "demo.stage1.log").read_text()
    # boosting (scene option boost): both runs, their checkpoint tables and the walked views' accumulation
    b = res / "demo" / "boost"
    for name in ("field.pt", "control.pt", "cameras.json", "cameras.png", "sheet.png", "checkpoints.csv",
                 "heldout.csv", "checkpoints.png", "report.json"):
        assert (b / name).is_file(), name
    rep = json.loads((b / "report.json").read_text())
    assert rep["runs"]["boosted"]["steps"] == rep["runs"]["control"]["steps"] == 10 and rep["heldout_views"] == 3
    for run in ("boosted", "control"):
        acc = json.loads((res / "demo" / "accumulation" / f"boost.{run}.json").read_text())
        assert 1 <= acc["splits"]["all"]["views"] <= 2 and set(acc["splits"]) == {"all", "walked"}
    assert (res / "benchmarks" / "boost" / "demo.tsv").is_file() and (res / "logs" / "boost" / "demo.log").is_file()
    # the stage-one field's mesh (on for the demo), in the capture's world units (the tiny field's
    # surfaces are soft: a lower level than the default's 0.1 per march step)
    mesh = json.loads((res / "demo" / "mesh" / "mesh_report.json").read_text())
    assert mesh["faces"] > 1000 and mesh["points"] > 1000 and mesh["units"] == "the capture's world units"
    for name in ("mesh.ply", "points.ply", "mesh.png"):
        assert (res / "demo" / "mesh" / name).stat().st_size > 1000, name
    # the box isolated from 3 views' masks (the tiny field's surface level as the mesh's)
    iso = json.loads((res / "demo" / "isolate" / "object_box.json").read_text())
    assert len(iso["views"]) == 3 and iso["isolated"] > 0 and (res / "demo" / "isolate" / "object.ply").is_file()
    # on the box's footprint; its height needs a trained field: this 200-step 32^3 one's box is soft
    # (measured centre (0.006, 0.020, 0.018) against (0, 0, 0.075); the pipeline's 240 s field is within
    # 2 mm of the truth, README)
    assert np.allclose(iso["world"]["center"][:2], truth["center"][:2], atol=0.03), (iso["world"], truth)
    # the demo's edit (the box moved in the field): every view, the path's video, the mesh, and the
    # scores against the simulator's truth of the move, beside the 2D cut-and-paste baseline
    e = res / "demo" / "edit" / "move"
    rec = json.loads((e / "edit.json").read_text())
    assert rec["edit"]["kind"] == "move" and rec["pasted"][0]["object_vertices"] > 0 and rec["carved_vertices"] > 0
    assert len(list((e / "renders" / "rgb").glob("*.png"))) == 30 and probe(e / "path" / "rgb.mp4")["codec"] == "h264"
    assert (e / "mesh" / "mesh.ply").is_file() and (e / "field.pt").is_file()
    assert len(list((res / "demo" / "edit_baseline" / "move" / "images").glob("*.png"))) == 27
    assert len(list((res / "sim" / "demo" / "edit" / "move" / "new").glob("*.png"))) == 30
    scores = json.loads((res / "demo" / "edit" / "metrics.json").read_text())["edits"]["move"]
    assert scores["field"]["train"]["frames"] == 27 and scores["field"]["eval"]["frames"] == 3
    assert scores["cut_paste"]["train"]["frames"] == 27 and "eval" not in scores["cut_paste"]
    assert all(np.isfinite(v) for v in scores["field"]["train"].values())
    assert (res / "benchmarks" / "edit" / "demo.move.tsv").is_file()
    assert (res / "benchmarks" / "accumulation" / "demo.path.without_object.tsv").is_file()
    # the render sheet, the results folder gathered and the report over it
    assert (res / "demo" / "render_sheet.png").stat().st_size > 10000
    summary_dir = res / "summary"
    bench = pd.read_csv(summary_dir / "benchmarks.csv")
    tsvs = sorted((res / "benchmarks").glob("*/*.tsv"))
    assert len(bench) == len(tsvs) - 1  # every job's but the summary's own (written after it)
    erase = bench[bench["rule"] == "erase_frames"]
    assert sorted(erase["variant"]) == sorted(["method", "skip", "per_frame", "unrectified", "pca_box"])
    assert (bench["seconds"] > 0).all() and bench.loc[bench["rule"] == "train_stage1", "preset"].tolist() == ["fast"]
    curves = pd.read_csv(summary_dir / "curves.csv")
    assert set(curves["run"]) == {"stage1", "stage2.method"} and set(curves["preset"]) == {"fast"}
    assert np.isclose(curves.loc[curves["run"] == "stage1", "psnr"].iloc[-1], report["curve"][-1]["psnr"])
    tidy = pd.read_csv(summary_dir / "metrics.csv")
    row = tidy[(tidy["source"] == "removal") & (tidy["item"] == "nerase (erased frames)") & (tidy["metric"] == "masked_psnr")]
    assert np.isclose(row["value"].item(), method["masked_psnr"])
    budget = pd.read_csv(summary_dir / "removal.csv").set_index("method")
    assert np.isclose(budget.loc["nerase (stage two)", "budget_s"], report["train_time_s"] + s2["train_time_s"])
    assert budget.loc["nerase (erased frames)", "stage2_s"] == 0.0
    prov = json.loads((summary_dir / "provenance.json").read_text())
    assert prov["packages"]["torch"] and prov["machine"]["cores"] >= 1 and prov["seed"] == 0
    assert prov["config"]["field"]["max_steps"] == 200 and prov["results"]["jobs"] == len(bench)
    for name in ("accuracy_time.png", "removal_budget.png", "time_memory.png"):
        assert (summary_dir / name).stat().st_size > 10000, name
    html = tmp_path / "report.html"
    snakemake(tmp_path, cfg, "--report", str(html))
    text = html.read_text()
    for name in ("mask_sheet.png", "geometry.png", "render_sheet.png", "rgb.html", "accuracy_time.png", "removal.csv"):
        assert name in text, name
    # the videos play in a browser: the app's and the report's (H.264; the report shows each path's page);
    # without one (not root) the rest above still counts, with a warning
    why = browser_missing()
    if why:
        warnings.warn(why, stacklevel=1)
        return
    driver = browser()
    try:
        shots = os.environ.get("NERASE_SCREENSHOTS")
        state = assert_report_video_plays(driver, html, "demo", "novel path", "without_object", toggles=("rgb",),
                                          screenshot=Path(shots) / "report_video.png" if shots else None)
        assert state["width"] == 128 and state["height"] == 96, state
        assert_report_video_plays(driver, html, "demo", "edits", "edit/move/path/rgb.html")
    finally:
        driver.quit()


def test_a_click_outside_the_image_fails_before_the_field_trains(tmp_path: Path) -> None:
    """The mask step runs first after the import (its priority), so a bad prompt is an error in
    seconds, not after minutes of stage one; what the import made stays."""
    spec = tmp_path / "tiny.yaml"
    spec.write_text(yaml.safe_dump(red_box_spec("tiny", frames=6, size=(64, 48))))
    prompt = {"frame": "frame-000000", "points": [[999, 20]], "object": "box"}
    scenes = {"demo": {"enabled": False}, "tiny": {"simulate": str(spec), "prompt": prompt}}
    proc = snakemake(tmp_path, {"field": FAST_FIELD, "scenes": scenes}, check=False)
    assert proc.returncode != 0
    log = (tmp_path / "results" / "logs" / "object_masks" / "tiny.log").read_text()
    assert "points[0] = [999, 20] is outside the image of frame frame-000000" in log
    assert not (tmp_path / "results" / "logs" / "train_stage1" / "tiny.log").exists()
    assert (tmp_path / "results" / "tiny" / "scene" / "cameras.json").is_file()


def test_jobs_run_the_repository_s_code_under_a_python_without_the_package(tmp_path: Path) -> None:
    """envs/nerase.yaml holds the dependencies, not the package (Snakemake copies the file away
    before it builds the environment, so a relative ``pip -e`` cannot reach the repository): a job's
    script finds the package through the sys.path Snakemake hands it. A Python that sees the
    dependencies (this one's site-packages, added by a .pth, whose own .pth files are then not
    read) but cannot import nerase runs the simulator and the import."""
    import site
    venv = tmp_path / "deps_only"
    subprocess.run([str(Path(sys.base_prefix) / "bin" / "python3"), "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    own = subprocess.run([str(py), "-c", "import site; print(site.getsitepackages()[0])"], capture_output=True,
                         text=True, check=True).stdout.strip()
    Path(own, "deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    assert subprocess.run([str(py), "-c", "import numpy, snakemake"]).returncode == 0
    assert subprocess.run([str(py), "-c", "import nerase"], capture_output=True).returncode != 0
    spec = tmp_path / "tiny.yaml"
    spec.write_text(yaml.safe_dump(red_box_spec("tiny", frames=4, size=(48, 36))))
    scenes = {"demo": {"enabled": False}, "tiny": {"simulate": str(spec)}}
    snakemake(tmp_path, {"scenes": scenes}, "results/tiny/scene", python=py)
    assert (tmp_path / "results" / "tiny" / "scene" / "cameras.json").is_file()


def test_bad_simulator_spec_fails_at_start(tmp_path: Path) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text("name: bad\nframes: -3\n")
    proc = snakemake(tmp_path, {"scenes": {"demo": {"enabled": False}, "bad": {"simulate": str(spec)}}}, "-n", check=False)
    assert proc.returncode != 0
    assert str(spec) in proc.stdout + proc.stderr


def spin_layout(root: Path, free: int = 6) -> Path:
    """A real-benchmark layout made by the simulator (SPIn-NeRF's: views photographed WITHOUT the
    object, sorted first, next to the capture with it): a 12-frame capture of a box, and ``free``
    object-free views of the same room from other cameras (the box shrunk to 2 mm, invisible)."""
    path = orbit(height_jitter=0.01, jitter=0.003, arc_deg=150)
    simulate(red_box_spec(frames=12, path=path), root / "with", root / "gt_with", progress=False)
    speck = box(size=[0.002, 0.002, 0.002], yaw_deg=None, texture=None, color=list(GREY))
    simulate(red_box_spec(frames=free, objects=[speck], path={**path, "start_deg": 9.0, "arc_deg": 130, "height": 0.45}),
             root / "without", root / "gt_without", progress=False)
    out = root / "bench"
    shutil.copytree(root / "with", out)
    for p in sorted((root / "without").iterdir()):
        if p.name.endswith((".color.png", ".depth.png", ".pose.txt")):  # no masks: the object is gone
            shutil.copy2(p, out / p.name.replace("frame-", "a-free-"))
    for p in (root / "with").iterdir():
        if not p.name.startswith("frame-"):
            shutil.copy2(p, out / p.name)
    return out


def poison_held_out(bench: Path, out: Path) -> None:
    """A copy of the layout whose object-free (held-out) photos and depth maps are noise: any step
    upstream of the scoring that read one would change its outputs."""
    shutil.copytree(bench, out)
    rng = np.random.default_rng(1)
    for p in sorted(out.glob("a-free-*.color.png")):
        shape = np.asarray(Image.open(p)).shape
        Image.fromarray(rng.integers(0, 256, shape, dtype=np.uint8)).save(p)
    for p in sorted(out.glob("a-free-*.depth.png")):
        shape = np.asarray(Image.open(p)).shape
        cv2.imwrite(str(p), rng.integers(1, 60000, shape[:2], dtype=np.uint16))


def upstream_of_scoring(res: Path, held: set[str]) -> dict[str, object]:
    """Everything the workflow made before the scoring, as comparable values: the normalization and
    cameras, the masks, the geometry records, every erase variant's training frames (images and
    masks) and every field's weights. Held-out frames' own copies (their photo in the imported
    and the erased scenes) are the truth, not an upstream result, and are left out."""
    out: dict[str, object] = {}
    meta = json.loads((res / "scene" / "cameras.json").read_text())
    out["normalization"] = meta["normalization"]
    out["cameras"] = [(f["name"], f["split"], f["c2w"], f["fx"], f["cx"]) for f in meta["frames"]]
    for folder in ("masks", "geometry"):
        for p in sorted((res / folder).iterdir()):
            out[f"{folder}/{p.name}"] = json.loads(p.read_text()) if p.suffix == ".json" else p.read_bytes()
    for variant in sorted((res / "erased").iterdir()):
        for sub in ("images", "masks", "depth"):
            for p in sorted((variant / sub).glob("*")) if (variant / sub).is_dir() else []:
                if p.stem not in held:
                    out[f"erased/{variant.name}/{sub}/{p.name}"] = p.read_bytes()
    for ckpt in sorted(res.glob("stage*/**/field.pt")):
        out[str(ckpt.relative_to(res))] = tensors(torch.load(ckpt, map_location="cpu", weights_only=False))
    return out


def tensors(obj, prefix: str = "") -> dict[str, bytes]:
    """Every tensor (and numpy array) in a checkpoint's nested dicts and lists, by its path."""
    if torch.is_tensor(obj):
        return {prefix: obj.numpy().tobytes()}
    if isinstance(obj, np.ndarray):
        return {prefix: obj.tobytes()}
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list | tuple) else []
    return {k: v for key, val in items for k, v in tensors(val, f"{prefix}/{key}").items()}


def test_held_out_object_free_photos_reach_nothing_but_the_scoring(tmp_path: Path) -> None:
    """removal_truth: held_out on a SPIn-NeRF-like layout: the object-free views (holdout first N)
    are the truth. Poisoned (their photos and depth replaced by noise), every output upstream of
    the scoring is unchanged: normalization, masks, geometry, erased frames, both stages' fields.
    The box is the truth's; every method's stage-two field is scored at the held-out cameras,
    inside the projected occupancy (this layout ships no test masks)."""
    bench = spin_layout(tmp_path / "data")
    poison_held_out(bench, tmp_path / "data" / "poisoned")
    field = {**FAST_FIELD, "max_time_s": 100000}  # steps, not seconds: the same training on both runs
    runs = {}
    for name, path in (("clean", bench), ("poisoned", tmp_path / "data" / "poisoned")):
        cfg = {
            "scenes": {"demo": {"enabled": False},
                       "bench": {"path": str(path), "holdout": {"first": 6}, "removal_truth": "held_out", "remove": True}},
            "field": field,
            # the baselines furthest from the method: no field at all (a), another box (d); skip's
            # renders are the method's input, so its erased frames are compared too
            "removal": {"path": {"frames": 4}, "baselines": ["per_frame", "pca_box"],
                        "stage2": {"max_steps": 60, "max_time_s": 100000}},
        }
        (tmp_path / name).mkdir()
        snakemake(tmp_path / name, cfg)
        runs[name] = tmp_path / name / "results" / "bench"
    res = runs["clean"]
    meta = json.loads((res / "scene" / "cameras.json").read_text())
    free = [f["name"] for f in meta["frames"] if f["split"] == "eval"]
    assert free == [f"a-free-{i:06d}" for i in range(6)]
    clean, poisoned = upstream_of_scoring(res, set(free)), upstream_of_scoring(runs["poisoned"], set(free))
    assert sum(k.endswith("field.pt") for k in clean) == 1 + 3 and any(k.startswith("erased/pca_box") for k in clean)
    assert any(k.startswith("erased/skip/images") for k in clean)
    assert clean.keys() == poisoned.keys()
    changed = sorted(k for k in clean if clean[k] != poisoned[k])
    assert not changed, changed
    # the held-out frames get no mask and are not erased: their photos go through untouched
    assert sorted(p.stem for p in (res / "masks").glob("*.png")) == sorted(f["name"] for f in meta["frames"]
                                                                           if f["split"] == "train")
    for kind in ("method", "per_frame"):
        rep = json.loads((res / "erased" / kind / "inpaint_report.json").read_text())
        assert rep["held_out_frames_copied"] == 6
        for n in free:
            a = np.asarray(Image.open(res / "erased" / kind / "images" / f"{n}.png"))
            b = np.asarray(Image.open(res / "scene" / "images" / f"{n}.png"))
            assert np.array_equal(a, b), (kind, n)
    # the box from the training frames alone: measured within 2 mm of the truth
    box = json.loads((res / "geometry" / "box.json").read_text())["world"]
    truth = json.loads((tmp_path / "data" / "gt_with" / "scene.json").read_text())["objects"][0]["box"]
    assert np.allclose(box["half_extents"], truth["half_extents"], atol=0.005), (box, truth)
    assert np.allclose(box["center"], truth["center"], atol=0.005), (box, truth)
    summary = json.loads((res / "removal" / "metrics.json").read_text())
    assert summary["protocol"] == "held-out object-free photos" and summary["frames"] == free
    assert "occupancy" in summary["mask_source"]
    assert set(summary["methods"]) == {"nerase (stage two)", "per-frame 2D inpainting (a), stage two",
                                       "box on principal axes (d), stage two"}
    assert all(np.isfinite(v["masked_psnr"]) and v["frames"] == 6 and set(v["splits"]) == {"eval"}
               and "real benchmark" in v["flicker_reason"] for v in summary["methods"].values())
    # no ranking: at this field budget every stage two learns about the mean colours; what holds is
    # that each learned that much (an untrained field scores 14.1; measured 16.5-17.1 on the whole
    # image), and inside the occupancy so did each whose frames had the hole filled (measured 17.0-17.1).
    assert all(v["psnr"] > 16.0 for v in summary["methods"].values()), summary
    assert all(v["masked_psnr"] > 16.0 for v in summary["methods"].values()), summary
    rows = (res / "removal" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 6


def _psnr_where_the_object_went(res: Path, edit: str, truth_edit: str) -> float:
    """Mean PSNR over the training frames of edit ``edit``'s renders against edit ``truth_edit``'s
    simulated truth, inside the pixels the object covers after ``truth_edit`` and not before."""
    truth = res / "sim" / "demo" / "edit" / truth_edit
    out = []
    for f in Scene(res / "demo" / "scene").frames:
        if f.split != "train":
            continue
        sel = read_mask(truth / "new" / f"{f.name}.png") & ~read_mask(truth / "old" / f"{f.name}.png")
        if sel.sum() >= 20:
            pred, gt = (load_images(d, [f.name])[0] for d in (res / "demo" / "edit" / edit / "renders" / "rgb",
                                                              truth / "images"))
            out.append(psnr(pred, gt, sel))
    assert out, f"no training frame where {truth_edit} moves the object's pixels"
    return float(np.mean(out))


def test_isolation_and_a_turned_edit_through_the_pipeline(tmp_path: Path) -> None:
    """One click on the half-size demo, through the pipeline (masks, geometry, stage one of 600 steps
    up to 64^3, isolation from 3 views' masks and the edits at their defaults, stage two as stage
    one). The isolated box's IoU against the simulator's box, every axis counted: measured 0.693
    (the footprint within 4 mm of the truth's centre, the top 2.3 cm low: a 0.127 m box of 0.15;
    the pipeline's 240 s field gives 0.935-0.985, docs/editing.md); a box off the object in any
    axis, or flat, falls below 0.6. The box turned 60 degrees lands where the truth has it: where
    the object goes and was not before, its renders score 11.89 dB against the truth, the same
    edit by 1 degree (the object left where it was; a rotate of 0 is refused as a whole turn)
    11.19; with the placement ignored the two are equal. (Inside the union of old and new pixels
    the field beats the 2D cut-and-paste, 14.42 against 12.95 dB, but by as much with the placement
    ignored, 14.32: that comparison shows the paste's weakness, not the edit's accuracy, at this
    field.)"""
    field = {"preset": "fast", "max_steps": 600, "max_time_s": 3600, "resolution_schedule": [[0, 32], [200, 64]],
             "batch_rays": 4096}
    edits = [{"name": "rotate", "kind": "rotate", "angle_deg": 60.0}, {"name": "still", "kind": "rotate", "angle_deg": 1.0}]
    cfg = {"field": field, "scenes": {"demo": {**half_size_demo(tmp_path), "edits": edits}}}
    snakemake(tmp_path, cfg, "results/demo/isolate", "results/demo/edit/metrics.json")
    res = tmp_path / "results"
    iso = json.loads((res / "demo" / "isolate" / "object_box.json").read_text())["world"]
    truth = json.loads((res / "sim" / "demo" / "gt" / "scene.json").read_text())["objects"][0]["box"]
    ours, true_box = Box.from_dict(iso), Box.from_dict(truth)
    assert box_iou(ours, true_box) > 0.6, (box_iou(ours, true_box), iso, truth)
    turned, still = (_psnr_where_the_object_went(res, e, "rotate") for e in ("rotate", "still"))
    assert turned > still + 0.35, (turned, still)  # half the measured lead
