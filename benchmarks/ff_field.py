"""The field alone on forward-facing captures, before and after a change of the field's options:
held-out PSNR / SSIM at 1, 2.5 and 5 training minutes (every held-out view scored), the held-out
PSNR with each view's colour transform fitted on its other half, the training views' PSNR
(render_stage1's), the steps, and pictures of second-sweep views.

    .venv/bin/snakemake results_ff_field/{ff_free_b,ff_free_phone,statue}/stage1/render_metrics.json \\
        --cores 2 --configfile config/ff_field.yaml
    .venv/bin/snakemake results_ff_field_depth/{ff_free_b,ff_free_phone,statue}/stage1/render_metrics.json \\
        --cores 2 --configfile config/ff_field.yaml config/ff_field_depth.yaml
    .venv/bin/python benchmarks/ff_field.py 'results_ff_field:no depth' \\
        'results_ff_field_depth:estimated depth' [--publish ff_field]

Each RESULTS:LABEL is one run of config/ff_field.yaml (with its overrides); the first is the
"before". ``--bench FILE:LABEL`` adds the rows of a benchmarks/field_bench.py output (its scene's,
evaluated the same way: every held-out view at each time, every 6th training view at the end,
no colour-fitted score). Publishes docs/results/ID.json and ID_SCENE.jpg (rows: held-out views;
columns: the photo, then each run's render).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.publish import make_record, run_provenance, table, write_record  # noqa: E402

SCENES = ("ff_free_b", "ff_free_phone", "statue")
WHAT = {"demo": "the demo (the simulator's 360-degree orbit, sensor depth)",
        "ff_free_b": "ff_bench_b without the box (40-degree sweep; second sweep 6 cm higher)",
        "ff_free_phone": "ff_bench_phone without the box (phone effects: exposure drift, pose noise, motion blur)",
        "statue": "the shared statue (LLFF photos; every 8th held out)"}
MINUTES = (1, 2.5, 5)
OUT = ROOT / "docs" / "results"


def reached(curve: list[dict], minutes: float) -> float | None:
    """The held-out PSNR of the last evaluation at or before ``minutes`` (a little slack: the
    clock's evaluations land just past their time)."""
    got = [r for r in curve if float(r["train_time_s"]) <= minutes * 60 + 5]
    return float(got[-1]["psnr"]) if got else None


def scene_row(results: Path, scene: str) -> dict | None:
    stage = results / scene / "stage1"
    if not (stage / "render_metrics.json").is_file():
        return None
    with open(stage / "curve.csv") as fh:
        curve = list(csv.DictReader(fh))
    summary = json.loads((stage / "render_metrics.json").read_text())["summary"]
    report = json.loads((stage / "train_report.json").read_text())
    return {"curve": curve, "train": summary["train"], "eval": summary["eval"], "steps": report["steps"],
            "seconds": report["train_time_s"], "depth": report["depth_supervision"],
            "spread": (report.get("cameras") or {}).get("axis_spread_deg")}


def bench_row(path: Path) -> tuple[str, dict]:
    """A benchmarks/field_bench.py output as a row: its scene and the same fields as :func:`scene_row`."""
    data = json.loads(path.read_text())
    run = data["runs"][0]
    last = run["curve"][-1]
    return data["scene"], {"curve": run["curve"], "train": run["train_views"],
                           "eval": {"psnr": last["psnr"], "ssim": last["ssim"]}, "steps": run["steps"],
                           "seconds": run["train_time_s"]}


def sheet(runs: list[tuple[Path, str]], scene: str, out: Path, views: int = 3, split: str = "eval") -> list[str]:
    """Views of ``split`` (held-out by default; evenly spread) of every run's stage one side by side
    with the photo; returns the names."""
    first = runs[0][0] / scene / "stage1" / "render_metrics.json"
    names = [v["name"] for v in json.loads(first.read_text())["views"] if v["split"] == split]
    spots = np.linspace(0, len(names) - 1, views + 2)[1:-1]
    pick = [names[k] for k in dict.fromkeys(int(np.floor(x + 0.5)) for x in spots)]  # evenly spread, no view twice
    rows = []
    for n in pick:
        photo = next((runs[0][0] / scene / "scene" / "images").glob(f"{n}.*"))
        cols = [np.asarray(Image.open(photo).convert("RGB"))]
        cols += [np.asarray(Image.open(r / scene / "stage1" / "renders" / "rgb" / f"{n}.png").convert("RGB")) for r, _ in runs]
        rows.append(np.concatenate(cols, 1))
    img = Image.fromarray(np.concatenate(rows, 0))
    if img.width > 1200:  # the statue's 504-px photos: half size keeps the page light
        img = img.resize((img.width // 2, img.height // 2), Image.LANCZOS)
    img.save(out, quality=88)
    return pick


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", help="RESULTS:LABEL, the first the before")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES))
    ap.add_argument("--bench", action="append", default=[], metavar="FILE:LABEL",
                    help="rows from a benchmarks/field_bench.py output (its scene's)")
    ap.add_argument("--publish", default=None, metavar="ID")
    ap.add_argument("--title", default="The field on forward-facing captures")
    ap.add_argument("--made-by", action="append", default=[])
    ap.add_argument("--note", action="append", default=[])
    ap.add_argument("--order", type=int, default=22)
    ap.add_argument("--summary", default=None, help="the record's summary (default: the forward-facing one)")
    ap.add_argument("--perfect", action="append", default=None, help="an input that was exact (default: the sims')")
    ap.add_argument("--estimated", action="append", default=None, help="an input that was estimated")
    args = ap.parse_args()
    runs = [(ROOT / r.partition(":")[0], r.partition(":")[2] or r) for r in args.runs]
    columns = ["scene", "run", *(f"{m:g} min" for m in MINUTES), "held-out PSNR", "held-out SSIM",
               "colour fitted PSNR", "training views PSNR", "gap (dB)", "steps", "seconds"]
    benches = [(bench_row(ROOT / b.partition(":")[0]), b.partition(":")[2]) for b in args.bench]
    rows = []
    for s in args.scenes:
        got = [(label, scene_row(res, s)) for res, label in runs] + [(label, r) for (bs, r), label in benches if bs == s]
        for k, (label, r) in enumerate([(lb, r) for lb, r in got if r is not None]):
            rows.append([s if k == 0 else "", label, *(reached(r["curve"], m) for m in MINUTES),
                         r["eval"]["psnr"], r["eval"]["ssim"], r["eval"].get("psnr_fitted"), r["train"]["psnr"],
                         r["train"]["psnr"] - r["eval"]["psnr"], r["steps"], r["seconds"]])
    digits = {f"{m:g} min": 2 for m in MINUTES} | {"held-out PSNR": 2, "held-out SSIM": 3, "colour fitted PSNR": 2,
                                                  "training views PSNR": 2,
                                                  "gap (dB)": 2, "seconds": 0}
    for row in rows:
        print(" | ".join("" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v) for v in row))
    if not args.publish:
        return
    figures = []
    for s in args.scenes:
        have = [(r, label) for r, label in runs if (r / s / "stage1" / "renders").is_dir()]
        if have:
            name = f"{args.publish}_{s}.jpg"
            pick = sheet(have, s, OUT / name)
            figures.append({"file": name, "caption": f"{s}: held-out views {', '.join(pick)} (rows); the photo, then "
                                                     + ", ".join(label for _, label in have) + " (columns)."})
    code, date, host = run_provenance(runs[-1][0] if runs else ROOT / "results", checkout=True)
    summary = args.summary or (
        "Stage one alone (no masks, no removal), balanced at 5 minutes on 2 cores, every held-out view "
        "scored at 1, 2.5 and 5 training minutes (the training log's evaluations); colour fitted: the "
        "held-out views' right halves through the colour transform fitted on their left halves "
        "(render_stage1's psnr_fitted: fair to appearance codes and to a photo's exposure drift); the "
        "training views (render_stage1; through their codes where trained with them) show the field's "
        "fit, the gap how far the held-out views fall short of it. "
        "Scenes: " + "; ".join(f"{s}: {WHAT[s]}" for s in args.scenes if s in WHAT) + ".")
    rec = make_record(
        args.publish, args.title, summary,
        args.made_by or [" ".join(["benchmarks/ff_field.py", *sys.argv[1:]])],
        [table("Held-out PSNR (dB) by training time, and the field's fit", columns, rows,
               best={f"{m:g} min": "max" for m in MINUTES} | {"held-out PSNR": "max", "held-out SSIM": "max",
                                                               "colour fitted PSNR": "max", "gap (dB)": "min"},
               group="scene", digits=digits)],
        inputs={"perfect": args.perfect or ["ff_free_b, ff_free_phone: poses (the simulator's; ff_free_phone's noisy as a phone's)"],
                "estimated": args.estimated or ["depth from the photos (every scene)",
                                                "statue: poses (COLMAP, shipped with the capture)"]},
        figures=figures, notes=args.note, order=args.order, base=ROOT, code=code, date=date, host=host)
    print(f"wrote {write_record(OUT, rec)}")


if __name__ == "__main__":
    main()
