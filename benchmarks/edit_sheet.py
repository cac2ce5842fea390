"""The edit pictures and table from a pipeline run with edits on a simulated scene:
per edit one frame's truth, the edited field's render and the 2D cut-and-paste baseline, side by
side, and the scores of ``results/{scene}/edit/metrics.json`` as a Markdown table.

    .venv/bin/python benchmarks/edit_sheet.py --scene demo [--results results] [--frame NAME]

Writes benchmarks/out/edit_sheet_{scene}.jpg and prints the table.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="demo")
    ap.add_argument("--results", default="results")
    ap.add_argument("--frame", default=None, help="a training frame (default: the scene's third)")
    args = ap.parse_args()
    res = Path(args.results)
    metrics = json.loads((res / args.scene / "edit" / "metrics.json").read_text())
    cams = json.loads((res / args.scene / "scene" / "cameras.json").read_text())["frames"]
    frame = args.frame or [f["name"] for f in cams if f.get("split", "train") == "train"][2]
    rows, labels = [], []
    for name in metrics["edits"]:
        tiles = [res / "sim" / args.scene / "edit" / name / "images" / f"{frame}.png",
                 res / args.scene / "edit" / name / "renders" / "rgb" / f"{frame}.png",
                 res / args.scene / "edit_baseline" / name / "images" / f"{frame}.png"]
        rows.append(np.concatenate([np.asarray(Image.open(t).convert("RGB")) for t in tiles], axis=1))
        labels.append(name)
    sheet = Image.fromarray(np.concatenate(rows, axis=0))
    draw = ImageDraw.Draw(sheet)
    h, w = rows[0].shape[0], rows[0].shape[1] // 3
    for r, name in enumerate(labels):
        for c, what in enumerate(("truth", "edited field", "2D cut-and-paste")):
            draw.text((c * w + 4, r * h + 4), f"{name}: {what}", fill=(255, 255, 0))
    out = ROOT / "benchmarks" / "out" / f"edit_sheet_{args.scene}.jpg"
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, quality=90)
    print(f"frame {frame}; sheet {out}\n")
    print("| edit | method | split | frames | PSNR | SSIM | PSNR in the object's old + new pixels | SSIM of their box |")
    print("|---|---|---|---|---|---|---|---|")
    for name, methods in metrics["edits"].items():
        for method, splits in methods.items():
            for split, v in splits.items():
                print(f"| {name} | {method} | {split} | {v['frames']} | {v['psnr']:.2f} | {v['ssim']:.3f} | "
                      f"{v['masked_psnr']:.2f} | {v['masked_ssim']:.3f} |")


if __name__ == "__main__":
    main()
