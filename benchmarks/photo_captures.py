"""Captures without depth on the shared real data, from the workflow's results.

    .venv/bin/snakemake --cores 2 --keep-going --configfile config/photo_captures.yaml
    .venv/bin/python benchmarks/photo_captures.py results_photos [--json OUT]

Prints, from ``RESULTS`` (``config/photo_captures.yaml``'s scenes):

* the depth step of every ``*_est`` scene: seconds per frame, share of pixels with depth, whether
  the poses were refined;
* statue: the one-click masks (``statue_est/masks``, lifted and propagated with the estimated
  depth) against the capture's own masks (IoU per training frame: median, 10th percentile), next
  to the same click without depth (``flow``: the mask step run here on the same scene, colour and
  optical flow only, re-anchored on the poses);
* stage one with estimated-depth supervision (``*_est``) against without any depth (``*_none``):
  held-out PSNR / SSIM (``render_metrics.json``) and a picture of held-out views' rendered depth,
  both fields side by side (``RESULTS/stage1_depth_<scene>.png``; rows: photo, depth with, depth
  without);
* fox: the support plane (its normal's angle to the vertical of the capture's mean camera "up"),
  the box and the never-seen area, drawn on the photos by the geometry step (``geometry.png``);
  with the removal chain run (``fox_est/stage2/method/render_metrics.json``), its sheet
  ``RESULTS/fox_removal.png``: photos, erased frames (``erased/method``), stage-two renders.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import yaml
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.scene import Scene, load_masks  # noqa: E402
from nerase.steps.depth import depth_picture  # noqa: E402
from nerase.steps.masks import scene_masks  # noqa: E402


def ious(ours, truth) -> list[float]:
    out = []
    for m, t in zip(ours, truth, strict=True):
        if t is None or not t.any() or m is None:
            continue
        out.append(float((m & t).sum() / max((m | t).sum(), 1)))
    return out


def stats(v: list[float]) -> dict:
    return {"median": float(np.median(v)), "p10": float(np.percentile(v, 10)), "frames": len(v)} if v else {}


def field_metrics(base: Path) -> dict | None:
    p = base / "stage1" / "render_metrics.json"
    if not p.is_file():
        return None
    summary = json.loads(p.read_text())["summary"]
    rep = json.loads((base / "stage1" / "train_report.json").read_text())
    return {"summary": summary, "steps": rep["steps"], "depth_source": rep.get("depth_source"),
            "depth_supervision": rep.get("depth_supervision")}


def depth_strip(results: Path, name: str, out: Path, views: int = 4) -> Path | None:
    """Photo / depth with estimated-depth supervision / depth without, for held-out views."""
    a, b = results / f"{name}_est", results / f"{name}_none"
    if not (a / "stage1" / "renders").is_dir() or not (b / "stage1" / "renders").is_dir():
        return None
    scene = Scene(a / "scene")
    held = scene.indices("eval")[:views]
    rows = []
    for i in held:
        n = scene.frames[i].name
        da, db = (np.load(x / "stage1" / "renders" / "depth" / f"{n}.npy") for x in (a, b))
        rows.append(np.concatenate([scene.image(i), depth_picture(da), depth_picture(db)], axis=0))
    Image.fromarray(np.concatenate(rows, axis=1)).save(out)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    res, out = args.results, {}
    for name in ("statue_est", "fox_est"):
        rep = res / name / "depth_report.json"
        if rep.is_file():
            r = json.loads(rep.read_text())
            out[f"{name}_depth"] = {k: r[k] for k in ("seconds_per_frame", "valid_share_mean", "valid_share_min", "pose_refinement")}
            print(f"{name} depth: {r['seconds_per_frame']:.2f} s/frame, {100 * r['valid_share_mean']:.1f} % of the pixels "
                  f"(least {100 * r['valid_share_min']:.1f} %), poses refined: {r['pose_refinement'].get('refined')} "
                  f"(tracks reproject {r['pose_refinement'].get('reprojection_px_median_given', float('nan')):.2f} px)")
    st = res / "statue_est"
    if (st / "masks").is_dir():
        scene = Scene(st / "scene").training()
        truth = [scene.mask(i) for i in range(len(scene))]
        est = stats(ious(load_masks(scene, st / "masks"), truth))
        report = json.loads((st / "masks_report.json").read_text())
        with tempfile.TemporaryDirectory() as tmp:
            scene_masks(st / "scene", Path(tmp) / "m", Path(tmp) / "s.png", config_prompt("statue_est"), method="flow",
                        depth="none")
            flow = stats(ious(load_masks(scene, Path(tmp) / "m"), truth))
        out["statue_masks"] = {"estimated_depth": est, "flow_no_depth": flow, "depth_source": report.get("depth_source")}
        print(f"statue one-click masks vs the capture's: estimated depth median IoU {est['median']:.3f} "
              f"(p10 {est['p10']:.3f}, {est['frames']} frames); colour + flow only {flow['median']:.3f} (p10 {flow['p10']:.3f})")
    print("\n| scene | stage one | steps | held-out PSNR | SSIM |\n|---|---|---|---|---|")
    for name in ("statue", "fox"):
        for kind in ("est", "none"):
            m = field_metrics(res / f"{name}_{kind}")
            if m is None:
                continue
            s = m["summary"].get("eval", m["summary"])
            out[f"{name}_{kind}_field"] = m
            label = "estimated-depth supervision" if m["depth_supervision"] else "no depth"
            print(f"| {name} | {label} | {m['steps']} | {s.get('psnr', float('nan')):.2f} | {s.get('ssim', float('nan')):.3f} |")
        p = depth_strip(res, name, res / f"stage1_depth_{name}.png")
        if p:
            print(f"  depth picture: {p}")
    fox = res / "fox_est" / "geometry"
    if (fox / "plane.json").is_file():
        plane = json.loads((fox / "plane.json").read_text())
        box = json.loads((fox / "box.json").read_text())
        nsa = json.loads((fox / "nsa.json").read_text())
        out["fox_geometry"] = {"plane": plane, "box_half_extents": box["world"]["half_extents"], "nsa_area": nsa.get("area_world_m2")}
        if plane.get("normal") is not None:
            scene = Scene(res / "fox_est" / "scene")
            up = -np.mean([f.c2w_world[:3, 1] for f in scene.frames], axis=0)  # OpenCV y is down
            up /= np.linalg.norm(up)
            ang = float(np.degrees(np.arccos(abs(float(np.dot(plane["world"]["normal"], up))))))
            out["fox_geometry"]["normal_to_up_deg"] = ang
            from nerase.geometry.plot import draw_geometry
            from nerase.geometry.records import load_boxes, load_nsas, load_plane

            prompt = config_prompt("fox_est")
            i = scene.names.index(prompt["frame"])
            fr = scene.frames[i]
            rec = load_nsas(fox / "nsa.json")[0]
            poly = np.asarray(rec["polygon_3d"], dtype=np.float64).reshape(-1, 3)
            nsa_poly = SimpleNamespace(polygon_3d=poly, polygons_3d=[poly])  # the largest polygon, as stored
            draw_geometry(scene.image(i), fr.K, fr.c2w, load_plane(fox / "plane.json"), load_boxes(fox / "box.json")[0],
                          nsa_poly, path=res / "fox_geometry_prompt_frame.png")
            print(f"fox: plane from {plane['depth_source']} depth, normal {ang:.1f} deg from the cameras' mean up "
                  f"(90 = a vertical wall), confidence {plane['confidence']:.2f}; box half extents "
                  f"{np.round(box['world']['half_extents'], 3).tolist()}; NSA {nsa.get('area_world_m2', 0):.4f} (world units^2); "
                  f"pictures {fox / 'geometry.png'}, {res / 'fox_geometry_prompt_frame.png'}")
    sheet = removal_sheet(res / "fox_est", res / "fox_removal.png")
    if sheet:
        print(f"fox removal sheet: {sheet}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


def removal_sheet(base: Path, out: Path, views: int = 4) -> Path | None:
    """Rows: the photo, the erased frame, the stage-two render, for ``views`` training frames
    spread over the capture (the prompt frame first)."""
    renders = base / "stage2" / "method" / "renders" / "rgb"
    if not renders.is_dir():
        return None
    scene = Scene(base / "scene")
    train = scene.indices("train")
    first = scene.names.index(config_prompt(base.name)["frame"])
    picks = [first] + [train[k] for k in np.linspace(0, len(train) - 1, views + 1).astype(int)[1:views]]
    cols = []
    for i in picks:
        n = scene.frames[i].name
        erased = np.asarray(Image.open(base / "erased" / "method" / scene.frames[i].image).convert("RGB"))
        rend = np.asarray(Image.open(renders / f"{n}.png").convert("RGB"))
        cols.append(np.concatenate([scene.image(i), erased, rend], axis=0))
    Image.fromarray(np.concatenate(cols, axis=1)).save(out)
    return out


def config_prompt(scene: str) -> dict:
    """The scene's prompt in ``config/photo_captures.yaml`` (the config the results came from)."""
    cfg = yaml.safe_load((ROOT / "config" / "photo_captures.yaml").read_text())
    return cfg["scenes"][scene]["prompt"]


if __name__ == "__main__":
    raise SystemExit(main())
