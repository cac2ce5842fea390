"""The removal tables, from the workflow's ``removal/metrics.json`` files: printed as markdown, and
with ``--publish ID`` written as the published record ``docs/results/ID.json``.

    .venv/bin/python benchmarks/removal_tables.py RESULTS [RESULTS ...] [--scenes a b ...]
        [--publish demo_removal --made-by "make demo"]

One row per scene and method: the frames scored (erased frames: the training frames; stage two:
every frame, its masked PSNR also on the training and the held-out views apart), PSNR, SSIM,
masked PSNR (inside the truth's masks: ``mask_source``), flicker through the true plane (the
truth's own frame-to-frame change beside it), the training seconds the method had (stage one,
plus its own stage two) and which of the pipeline's inputs were perfect. The record takes the
commit and date of the run from the results' ``summary/provenance.json`` where there is one.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.publish import make_record, rounded, run_provenance, table, write_record  # noqa: E402
from nerase.steps.summary import removal_budget_table  # noqa: E402

COLUMNS = ["scene", "method", "frames", "PSNR", "SSIM", "masked PSNR", "masked PSNR train / held out",
           "box SSIM", "texture distance", "flicker", "flicker of the truth", "training s"]


def scene_rows(results: Path, scenes: list[str] | None) -> tuple[list[list], dict[str, dict]]:
    """The table's rows, and each scene's metrics.json header (inputs, mask source, protocol)."""
    out, heads = [], {}
    for p in sorted(results.glob("*/removal/metrics.json")):
        scene = p.parent.parent.name
        if scenes and scene not in scenes:
            continue
        data = json.loads(p.read_text())
        heads[scene] = {k: data.get(k) for k in ("inputs", "mask_source", "protocol")}
        budget = removal_budget_table(results, [scene]).set_index("method")["budget_s"].to_dict()
        first = True
        for name, v in data["methods"].items():
            sp = v.get("splits", {})
            split = " / ".join("-" if rounded(sp[s].get("masked_psnr"), 2) is None else f"{sp[s]['masked_psnr']:.2f}"
                               for s in ("train", "eval") if s in sp) or None
            out.append([scene if first else "", name, v["frames"], rounded(v["psnr"], 2), rounded(v["ssim"], 3),
                        rounded(v["masked_psnr"], 2), split, rounded(v.get("box_ssim"), 3),
                        rounded(v.get("texture_distance"), 3), rounded(v.get("flicker"), 4), rounded(v.get("flicker_truth"), 4),
                        rounded(budget.get(name), 0)])
            first = False
    return out, heads


def markdown(rows: list[list]) -> list[str]:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    return lines + ["| " + " | ".join("-" if c is None else str(c) for c in r) + " |" for r in rows]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="+", type=Path)
    ap.add_argument("--scenes", nargs="*")
    ap.add_argument("--publish", metavar="ID", help="write docs/results/ID.json")
    ap.add_argument("--made-by", default="make demo", help="the command that made the results folder(s)")
    ap.add_argument("--title", default="The demo's removal: the method against its baselines")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results")
    args = ap.parse_args()
    rows, heads = [], {}
    for r in args.results:
        got, h = scene_rows(r, args.scenes)
        rows += got
        heads.update(h)
    print("\n".join(markdown(rows)))
    if not args.publish:
        return 0
    if not rows:
        print("no removal/metrics.json found", file=sys.stderr)
        return 2
    code, date, host = run_provenance(args.results[0])
    perfect = sorted({k for h in heads.values() for k in (h.get("inputs") or {}).get("perfect", [])})
    estimated = sorted({k for h in heads.values() for k in ("masks", "depth", "poses") if k not in
                        (h.get("inputs") or {}).get("perfect", [])})
    described = " ".join(f"{s}: masks {h['inputs']['masks']}; depth {h['inputs']['depth']}; poses "
                         f"{h['inputs']['poses']}; scored inside {h['mask_source']}." for s, h in heads.items()
                         if h.get("inputs"))
    here = "benchmarks/removal_tables.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    rec = make_record(
        args.publish, args.title,
        "Each method's frames scored against the object-free truth: the method's erased frames at the "
        "training frames, every stage-two field at every frame (training and held-out views apart). "
        "Masked PSNR is inside the truth's object masks, never the pipeline's dilated ones; flicker is "
        "the change between consecutive frames warped through the true support plane, against the "
        "truth's own change (lower is steadier). (a) paints every frame in 2D, (b) is the skip render "
        "alone, (c) has no plane estimation, (d) only changes the box to the occupancy's principal axes. "
        "Training seconds: stage one's, plus the method's own stage two where it is one. PSNR rewards "
        "blur: look at the pictures too (the render sheet, `results/demo/render_sheet.png`).",
        [args.made_by, here], [table("Removal, per method", COLUMNS, rows,
                                     best={"PSNR": "max", "SSIM": "max", "masked PSNR": "max", "flicker": "min"},
                                     group="scene", digits={"PSNR": 2, "SSIM": 3, "masked PSNR": 2, "flicker": 4,
                                                            "flicker of the truth": 4, "training s": 0})],
        inputs={"perfect": perfect, "estimated": estimated, "note": described}, order=10, base=ROOT,
        code=code, date=date, host=host)
    print(f"wrote {write_record(args.out, rec)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
