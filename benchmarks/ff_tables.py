"""The forward-facing removal sims' geometry and removal, against the simulator's truth, for one or
more results folders (e.g. before and after a change), and their publication.

    .venv/bin/python benchmarks/ff_tables.py results_ff_before:before results_ff:after \\
        [--publish ff_removal --made-by "snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml"]

Per scene of ``config/removal_sims_ff.yaml`` (``RESULTS/NAME`` with its truth ``RESULTS/sim/NAME/gt``):

* **plane**: the angle between ``geometry/plane.json``'s world normal and the true one (degrees),
  and how the plane was found (``search``); a scene whose geometry step failed says so;
* **box**: 3D IoU of ``box.json``'s box (the geometry step's, before the skip margin) with the
  removed object's true oriented box, the share of the true box inside it, and what it was
  fitted to (``box.json``'s ``fit``);
* **skip render on the object**: the share of the object's true pixels (the truth's masks at the
  training frames) where the skip render's depth (``erased/skip/field/NAME.npz``, the field with
  the boxes skipped) is within 2 % of the truth's depth of the object there: where the skip render
  still shows the object;
* **reprojected share**: of the masked pixels, those the method (and baseline d) filled from other
  photos (``erased/*/inpaint_report.json``);
* **removal**: masked PSNR of every method's erased frames and stage two, training and held-out
  (the free sweep's object-free views) apart (``removal/metrics.json``).

Publishes ``docs/results/ID.json`` with ``--publish``; the commit and machine are the first
results folder's run's (its ``summary/provenance.json``), each folder's own commit in its rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "src"))

from depth_tables import box_ious, plane_error, world_boxes  # noqa: E402
from geometry_bench import true_box  # noqa: E402

from nerase.geometry.box import box_volume, intersection_volume  # noqa: E402
from nerase.publish import make_record, rounded, run_provenance, table, write_record  # noqa: E402
from nerase.scene import Scene, load_masks  # noqa: E402
from nerase.steps.variants import METHOD  # noqa: E402

SCENES = ("ff_bench", "ff_bench_rgb", "ff_bench_b_rgb", "ff_bench_phone_rgb", "ff_bench_b_own", "ff_bench_phone_own")
#: Which scenes the forward-facing geometry is tuned on (the rest are reported only).
TUNED = {"ff_bench", "ff_bench_rgb"}
METHODS = ("nerase (erased frames)", "nerase (stage two)", "per-frame 2D inpainting (a)",
           "skip render, no inpainting (b)", "no plane estimation (c)", "box on principal axes (d)")
#: A skip-render depth within this share of the truth's object depth still lands on the object.
ON_OBJECT_REL = 0.02


def true_box_inside(geometry: Path, truth: dict, removed: list[str]) -> list[float]:
    """Per removed object, the share of its true box's volume inside the geometry step's box (the
    best of its boxes): 1 where the box contains the object, whatever it holds besides."""
    boxes = world_boxes(geometry)
    out = []
    for obj in (o for o in truth["objects"] if o["name"] in removed):
        tb = true_box(obj)
        out.append(max(intersection_volume(b, tb) for b in boxes) / box_volume(tb))
    return out


def skip_on_object(base: Path, gt: Path, removed: list[str]) -> float | None:
    """The share of the removed objects' true pixels, at the training frames, where the skip
    render's depth still lands on the object's surface."""
    field = base / "erased" / "skip" / "field"
    if not field.is_dir():
        return None
    scene = Scene(base / "scene").training()
    truths = [load_masks(scene, gt / "masks" / o) for o in removed]
    hit = total = 0
    for k, f in enumerate(scene.frames):
        m = np.logical_or.reduce([t[k] for t in truths if t[k] is not None])
        p = field / f"{f.name}.npz"
        if not m.any() or not p.is_file():
            continue
        with np.load(p) as z:
            zs = z["depth"] / scene.scale
        zt = np.load(gt / "depth" / f"{f.name}.npy")
        sel = m & (zt > 0)
        hit += int((np.abs(zs[sel] - zt[sel]) <= ON_OBJECT_REL * zt[sel]).sum())
        total += int(sel.sum())
    return hit / total if total else None


def _report(base: Path, variant: str, key: str):
    p = base / "erased" / variant / "inpaint_report.json"
    return json.loads(p.read_text()).get(key) if p.is_file() else None


def scene_rows(results: Path, label: str, name: str) -> tuple[list, list[list]]:
    """The geometry row and the removal rows of one scene of one results folder."""
    base, gt = results / name, results / "sim" / name / "gt"
    if not (gt / "scene.json").is_file():
        return [], []
    truth = json.loads((gt / "scene.json").read_text())
    plane_path = base / "geometry" / "plane.json"
    tuned = "tuned on" if name in TUNED else "reported"
    if not plane_path.is_file():
        log = results / "logs" / "removal_geometry" / f"{name}.log"
        why = next((ln.split("bad input: ", 1)[-1].split(": ", 1)[-1][:120] for ln in
                    (log.read_text().splitlines() if log.is_file() else []) if "bad input: " in ln), "no geometry")
        return [name, label, tuned, None, f"failed: {why}", None, None, None, None, None, None], []
    metrics_path = base / "removal" / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
    removed = metrics.get("removed") or [o["name"] for o in truth["objects"]]
    plane = json.loads(plane_path.read_text())
    iou = box_ious(base / "geometry", truth, removed)
    held = true_box_inside(base / "geometry", truth, removed)
    fit = json.loads((base / "geometry" / "box.json").read_text()).get("fit", {}).get("fit", "occupancy")
    geo = [name, label, tuned, rounded(plane_error(base / "geometry", truth), 2), plane.get("search", "side regions"),
           rounded(min(iou) if iou else None, 3), rounded(min(held) if held else None, 3), fit, rounded(skip_on_object(base, gt, removed), 4),
           rounded(_report(base, METHOD, "reprojected_share"), 4), rounded(_report(base, "pca_box", "reprojected_share"), 4)]
    rows = []
    for m in METHODS:
        v = metrics.get("methods", {}).get(m)
        if v is None:
            continue
        sp = v.get("splits", {})
        rows.append([name, label, m, rounded(v["masked_psnr"], 2), rounded(sp.get("train", {}).get("masked_psnr"), 2),
                     rounded(sp.get("eval", {}).get("masked_psnr"), 2), rounded(v.get("box_ssim"), 3),
                     rounded(v.get("texture_distance"), 3), rounded(v.get("flicker"), 4)])
    return geo, rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="+", help="RESULTS[:LABEL]")
    ap.add_argument("--publish", metavar="ID")
    ap.add_argument("--made-by", default="snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml")
    ap.add_argument("--note", action="append", default=[], help="a note on the runs (repeatable)")
    ap.add_argument("--title", default="Forward-facing removal: a box on the end of a bench")
    ap.add_argument("--order", type=int, default=15, help="the record's place on the results page")
    args = ap.parse_args()
    runs = [(Path(r.split(":")[0]), r.split(":")[1] if ":" in r else Path(r).name) for r in args.results]
    geo, rem, commits = [], [], {}
    for name in SCENES:
        for results, label in runs:
            g, r = scene_rows(results, label, name)
            if g:
                geo.append(g)
            rem += r
    for results, label in runs:
        commits[label] = (run_provenance(results, checkout=True)[0].get("commit") or "?")[:7]
    geo_cols = ["scene", "run", "layout", "plane normal error (deg)", "plane found by", "box IoU",
                "true box inside", "box fitted to",
                "skip render on the object", "reprojected share (method)", "reprojected share (d)"]
    rem_cols = ["scene", "run", "method", "masked PSNR", "train", "held out (free sweep)", "box SSIM",
                "texture distance", "flicker"]
    for cols, rows in ((geo_cols, geo), (rem_cols, rem)):
        print("| " + " | ".join(cols) + " |")
        for r in rows:
            print("| " + " | ".join("-" if c is None else str(c) for c in r) + " |")
        print()
    if not args.publish:
        return 0
    code, date, host = run_provenance(runs[-1][0], checkout=True)
    rec = make_record(
        args.publish, args.title,
        "The forward-facing sims (`config/removal_sims_ff.yaml`): 60 photos on a 30-40 degree sweep, a "
        "free sweep of 40 object-free photos held out, scored against the simulator's truth. Runs: "
        + ", ".join(f"{label} (commit {c})" for label, c in commits.items()) + ". The plane normal error is "
        "against the true support (the bench top); the box IoU is the geometry step's box, before the skip "
        "margin, against the true box; the skip render on the object is the share of the object's true "
        "pixels where the field with the box skipped still ends on the object. Masked PSNR is inside the "
        "truth's masks: the erased frames at the training frames, stage two at both sweeps. ff_bench and "
        "ff_bench_rgb are the layout the geometry was tuned on; ff_bench_b_* and ff_bench_phone_* are "
        "reported, not tuned on. The *_own scenes take the capture's own masks (the simulator's, exact), "
        "as the issue's capture did; the others one click.",
        [args.made_by, " ".join(["benchmarks/ff_tables.py", *sys.argv[1:]])],
        [table("Geometry", geo_cols, geo, digits={"plane normal error (deg)": 2, "box IoU": 3, "true box inside": 3,
                                                 "skip render on the object": 4, "reprojected share (method)": 4,
                                                 "reprojected share (d)": 4}),
         table("Removal: masked PSNR (dB), box SSIM, texture distance, flicker", rem_cols, rem,
               digits={"masked PSNR": 2, "train": 2, "held out (free sweep)": 2, "box SSIM": 3,
                       "texture distance": 3, "flicker": 4})],
        inputs={"perfect": ["poses (not ff_bench_phone_*'s)", "depth (ff_bench only)", "masks (*_own only)"],
                "estimated": ["depth (all but ff_bench: from the photos)",
                              "masks (from one click; the *_own scenes: the capture's own, exact)",
                              "poses (ff_bench_phone_rgb: simulated tracking noise)"],
                "note": "ff_bench has the simulator's exact sensor depth; the others estimate depth from the "
                        "photos; ff_bench_phone_* have phone effects (pose noise, exposure, blur, shadows); the "
                        "*_own scenes have the capture's own (exact) masks."},
        notes=args.note, order=args.order, base=ROOT, code=code, date=date, host=host)
    print(f"wrote {write_record(ROOT / 'docs' / 'results', rec)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
