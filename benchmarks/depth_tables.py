"""Depth, geometry, mask and removal tables of simulated scenes run by the workflow.

    .venv/bin/python benchmarks/depth_tables.py RESULTS [RESULTS ...] [--scenes a b ...] [--json OUT]

For every simulated scene of a results folder (``RESULTS/sim/NAME/gt`` present) with removal
geometry, against the simulator's exact truth:

* **depth** (scenes whose depth was estimated: ``RESULTS/NAME/depth/``): per training frame, over
  the pixels where the truth has depth, the median relative error ``|z - z*| / z*`` of the
  estimated pixels, the share of estimated pixels within 5 %, and completeness (the share of the
  truth's pixels that have an estimate); the table gives the median over frames (relative errors:
  over all estimated pixels of all frames);
* **plane**: the angle between ``geometry/plane.json``'s world normal and the true one (degrees);
* **box**: 3D IoU of ``box.json``'s world box with the removed object's true box (round objects: the
  best over turns about the normal, as ``benchmarks/geometry_bench.py``);
* **masks**: IoU of the mask step's masks with the true masks of the removed object(s) (the
  dilation the scene asks for applied to the truth too), median and 10th percentile over the
  training frames with a non-empty truth;
* **removal**: masked PSNR of the method's stage two and erased frames and of the baselines'
  erased frames (``removal/metrics.json``).

The depth the pipeline used is ``removal/metrics.json``'s ``inputs.depth`` (and
``geometry/plane.json``'s ``depth_source``). Writes nothing unless ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from geometry_bench import ROUND, iou_about_normal, true_box  # noqa: E402

from nerase.geometry import box_iou  # noqa: E402
from nerase.morphology import dilate  # noqa: E402
from nerase.rays import Box  # noqa: E402
from nerase.scene import Scene, load_masks  # noqa: E402


def depth_errors(scene: Scene, est_dir: Path, gt_dir: Path) -> dict:
    rel_all, med, within, complete = [], [], [], []
    for f in scene.training().frames:
        p = est_dir / "depth" / f"{f.name}.npy"
        if not p.is_file():
            continue
        z = np.load(p)
        zt = np.load(gt_dir / "depth" / f"{f.name}.npy")
        has = zt > 0
        est = has & (z > 0)
        complete.append(est.sum() / max(has.sum(), 1))
        if est.any():
            rel = np.abs(z[est] - zt[est]) / zt[est]
            rel_all.append(rel)
            med.append(np.median(rel))
            within.append(np.mean(rel <= 0.05))
    rel = np.concatenate(rel_all) if rel_all else np.zeros(0)
    return {"median_rel_err": float(np.median(rel)) if rel.size else None,
            "within_5pct": float(np.mean(rel <= 0.05)) if rel.size else None,
            "completeness": float(np.median(complete)) if complete else None,
            "frames": len(complete)}


def plane_error(geometry: Path, truth: dict) -> float | None:
    plane = json.loads((geometry / "plane.json").read_text())
    if plane.get("normal") is None:
        return None
    n = np.asarray(plane["world"]["normal"], float)
    nt = np.asarray(truth["plane"]["normal"], float)
    c = abs(float(n @ nt)) / (np.linalg.norm(n) * np.linalg.norm(nt))
    return float(np.degrees(np.arccos(min(c, 1.0))))


def world_boxes(geometry: Path) -> list[Box]:
    """Every object's box of the geometry step's ``box.json``, in source-world coordinates."""
    rec = json.loads((geometry / "box.json").read_text())
    return [Box(*(np.asarray(b["world"][k]) for k in ("center", "axes", "half_extents"))) for b in rec.get("objects", [rec])]


def box_ious(geometry: Path, truth: dict, removed: list[str]) -> list[float]:
    boxes = world_boxes(geometry)
    out = []
    for obj in (o for o in truth["objects"] if o["name"] in removed):
        tb = true_box(obj)
        out.append(max(iou_about_normal(b, tb) if obj["shape"] in ROUND else box_iou(b, tb) for b in boxes))
    return out


def mask_ious(scene: Scene, masks_dir: Path, gt_dir: Path, removed: list[str], dilation: int) -> dict:
    train = scene.training()
    ours = load_masks(train, masks_dir)
    truths = [load_masks(train, gt_dir / "masks" / o) for o in removed]
    ious = []
    for k, m in enumerate(ours):
        t = np.logical_or.reduce([tr[k] for tr in truths if tr[k] is not None])
        if not t.any() or m is None:
            continue
        t = dilate(t, dilation) if dilation else t
        ious.append((m & t).sum() / max((m | t).sum(), 1))
    return {"median": float(np.median(ious)) if ious else None, "p10": float(np.percentile(ious, 10)) if ious else None,
            "frames": len(ious)}


def scene_row(results: Path, name: str) -> dict | None:
    base, gt = results / name, results / "sim" / name / "gt"
    if not (gt / "scene.json").is_file() or not (base / "geometry" / "plane.json").is_file():
        return None
    truth = json.loads((gt / "scene.json").read_text())
    scene = Scene(base / "scene")
    metrics_path = base / "removal" / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
    removed = metrics.get("removed") or [o["name"] for o in truth["objects"]]
    masks_report = json.loads((base / "masks_report.json").read_text())
    row = {"scene": name, "depth_source": json.loads((base / "geometry" / "plane.json").read_text()).get("depth_source"),
           "removed": removed}
    if (base / "depth").is_dir():
        row["depth"] = depth_errors(scene, base / "depth", gt)
        rep = base / "depth_report.json"
        if rep.is_file():
            row["depth"]["seconds_per_frame"] = json.loads(rep.read_text())["seconds_per_frame"]
    row["plane_normal_deg"] = plane_error(base / "geometry", truth)
    row["box_iou"] = box_ious(base / "geometry", truth, removed)
    row["masks"] = mask_ious(scene, base / "masks", gt, removed, int(masks_report.get("dilation_px", 0)))
    row["removal"] = {k: v["masked_psnr"] for k, v in metrics.get("methods", {}).items()}
    return row


def fmt(x, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="+", type=Path)
    ap.add_argument("--scenes", nargs="*")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = []
    for r in args.results:
        for d in sorted(p.parent.parent.name for p in r.glob("*/geometry/plane.json")):
            if args.scenes and d not in args.scenes:
                continue
            row = scene_row(r, d)
            if row:
                rows.append(row)
    print("| scene | depth | median rel. err | within 5 % | complete | s / frame | plane normal (deg) | box IoU | mask IoU median (p10) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        d = row.get("depth", {})
        print(f"| {row['scene']} | {row['depth_source']} | {fmt(d.get('median_rel_err') and 100 * d['median_rel_err'])} % | "
              f"{fmt(d.get('within_5pct') and 100 * d['within_5pct'], 1)} % | {fmt(d.get('completeness') and 100 * d['completeness'], 1)} % | "
              f"{fmt(d.get('seconds_per_frame'))} | {fmt(row['plane_normal_deg'])} | "
              f"{', '.join(fmt(x, 3) for x in row['box_iou'])} | {fmt(row['masks']['median'], 3)} ({fmt(row['masks']['p10'], 3)}) |")
    methods = sorted({k for row in rows for k in row["removal"]})
    if methods:
        print()
        print("| scene | " + " | ".join(methods) + " |")
        print("|---|" + "---|" * len(methods))
        for row in rows:
            print(f"| {row['scene']} | " + " | ".join(fmt(row["removal"].get(m)) for m in methods) + " |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
