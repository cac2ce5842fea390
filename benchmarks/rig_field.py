"""The field on RGB-D captures whose colour camera is offset from the camera the poses describe,
with and without the offset learned (nerase.field.rig): the training views' fit and the held-out
views (render_stage1's PSNR / SSIM), the learned offset, and on the simulated rig how far the
cameras put the surface points from where the true colour cameras see them (pixels).

    .venv/bin/snakemake results_rig_field/{room,room_rig,labelfusion}/stage1/render_metrics.json \\
        --cores 2 --configfile config/rig_field.yaml
    .venv/bin/snakemake results_rig_field_on/{room,room_rig,labelfusion}/stage1/render_metrics.json \\
        --cores 2 --configfile config/rig_field.yaml config/rig_field_on.yaml
    .venv/bin/snakemake results_rig_field_both/{room_rig,labelfusion}/stage1/render_metrics.json \\
        --cores 2 --configfile config/rig_field.yaml config/rig_field_both.yaml
    .venv/bin/python benchmarks/rig_field.py [--publish rig_field]

Publishes docs/results/ID.json and ID_SCENE.jpg (rows: training views; columns: the photo, then
each run's render).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from ff_field import sheet  # noqa: E402

from nerase.field.rig import reprojection_error  # noqa: E402
from nerase.publish import make_record, run_provenance, table, write_record  # noqa: E402
from nerase.scene import Scene  # noqa: E402
from nerase.sim.effects import colour_offset  # noqa: E402
from nerase.sim.spec import load_spec  # noqa: E402

SCENES = ("room", "room_rig", "labelfusion")
RUNS = (("results_rig_field", "offset off"), ("results_rig_field_on", "offset learned"),
        ("results_rig_field_both", "offset and per-frame corrections"))
WHAT = {"room": "the demo's room, exact poses (config/sim/demo.yaml)",
        "room_rig": "the same room by an RGB-D rig: poses of the depth camera, photos and registered depth "
                    "2.6 cm and 1 degree away (config/sim/demo_rig.yaml)",
        "labelfusion": "the shared labelfusion capture (real RGB-D, 30 frames at 640x480, every 4th held out)"}
SPECS = {"room": ROOT / "config" / "sim" / "demo.yaml", "room_rig": ROOT / "config" / "sim" / "demo_rig.yaml"}
OUT = ROOT / "docs" / "results"


def true_offset(scene: str) -> np.ndarray | None:
    """The simulated scene's colour-from-depth transform (identity without the effect); None: real."""
    if scene not in SPECS:
        return None
    params = load_spec(SPECS[scene])["effects"].get("colour_offset")
    return np.eye(4) if params is None else colour_offset(params)


def row(results: Path, scene: str) -> dict | None:
    stage = results / scene / "stage1"
    if not (stage / "render_metrics.json").is_file():
        return None
    summary = json.loads((stage / "render_metrics.json").read_text())["summary"]
    report = json.loads((stage / "train_report.json").read_text())
    rig = report.get("rig_offset")
    out = {"train": summary["train"], "eval": summary["eval"], "steps": report["steps"],
           "seconds": report["train_time_s"], "rig": rig, "pixels": None}
    T = true_offset(scene)
    if T is not None and report.get("pose_refinement") is None:  # the error counts no per-frame correction
        out["pixels"] = reprojection_error(Scene(results / scene / "scene"), T, rig)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--publish", default=None, metavar="ID")
    ap.add_argument("--note", action="append", default=[])
    ap.add_argument("--order", type=int, default=23)
    args = ap.parse_args()
    columns = ["scene", "run", "training views PSNR", "training views SSIM", "held-out PSNR", "held-out SSIM",
               "pixels off", "rotation (deg)", "translation (cm)", "focal scale", "steps", "seconds"]
    rows = []
    for s in SCENES:
        got = [(label, row(ROOT / res, s)) for res, label in RUNS]
        for k, (label, r) in enumerate([(lb, r) for lb, r in got if r is not None]):
            rig = r["rig"] or {}
            rows.append([s if k == 0 else "", label, r["train"]["psnr"], r["train"]["ssim"], r["eval"]["psnr"],
                         r["eval"]["ssim"], r["pixels"], rig.get("rotation_deg"),
                         None if not rig else 100 * float(np.linalg.norm(rig["translation_source_units"])),
                         rig.get("focal_scale"), r["steps"], r["seconds"]])
    for r in rows:
        print(" | ".join("" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v) for v in r))
    if not args.publish:
        return
    figures = []
    for s in SCENES:
        have = [(r, label) for r, label in RUNS if (ROOT / r / s / "stage1" / "renders").is_dir()]
        if have:
            name = f"{args.publish}_{s}.jpg"
            pick = sheet([(ROOT / r, label) for r, label in have], s, OUT / name, split="train")
            figures.append({"file": name, "caption": f"{s}: training views {', '.join(pick)} (rows); the photo, then "
                                                     + ", ".join(label for _, label in have) + " (columns)."})
    code, date, host = run_provenance(ROOT / RUNS[-1][0], checkout=True)
    summary = ("Stage one alone, 2000 steps of balanced for every run (the same work on a loaded machine), "
               "sensor depth supervising; the training views (render_stage1: the field's fit to its own photos) "
               "and every held-out view; pixels off: the mean distance, over the training frames' surface points, "
               "between where the true colour cameras see them and where the given poses (offset off) or the "
               "learned offset put them (simulated scenes only, and only without per-frame corrections); rotation, translation (capture units, cm) and "
               "focal scale: the learned offset. Scenes: " + "; ".join(f"{s}: {WHAT[s]}" for s in SCENES) + ".")
    rec = make_record(
        args.publish, "The colour camera's offset on RGB-D captures", summary,
        [" ".join(["benchmarks/rig_field.py", *sys.argv[1:]])],
        [table("Training and held-out views with and without the offset learned", columns, rows,
               best={"training views PSNR": "max", "held-out PSNR": "max", "pixels off": "min"}, group="scene",
               digits={"training views PSNR": 2, "training views SSIM": 3, "held-out PSNR": 2, "held-out SSIM": 3,
                       "pixels off": 2, "rotation (deg)": 2, "translation (cm)": 2, "focal scale": 4, "seconds": 0})],
        inputs={"perfect": ["room, room_rig: depth and the given poses (the simulator's; room_rig's are the depth "
                            "camera's, exact)"],
                "estimated": ["labelfusion: poses and depth (the capture's own)"]},
        figures=figures, notes=args.note, order=args.order, base=ROOT, code=code, date=date, host=host)
    print(f"wrote {write_record(OUT, rec)}")


if __name__ == "__main__":
    main()
