"""The removal tables as markdown, from the workflow's ``removal/metrics.json`` files.

    .venv/bin/python benchmarks/removal_tables.py RESULTS [RESULTS ...] [--scenes a b ...]

One row per scene and method: the frames scored (erased frames: the training frames; stage two:
every frame, its masked PSNR also on the training and the held-out views apart), PSNR, SSIM,
masked PSNR (inside the truth's masks: ``mask_source``), flicker through the true plane (the
truth's own frame-to-frame change in brackets) and which of the pipeline's inputs were perfect.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def fmt(x, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def rows(results: Path, scenes: list[str] | None) -> list[str]:
    out = []
    for p in sorted(results.glob("*/removal/metrics.json")):
        scene = p.parent.parent.name
        if scenes and scene not in scenes:
            continue
        data = json.loads(p.read_text())
        perfect = ", ".join(data.get("inputs", {}).get("perfect", [])) or "none"
        first = True
        for name, v in data["methods"].items():
            sp = v.get("splits", {})
            split = " / ".join(f"{fmt(sp[s]['masked_psnr'])}" for s in ("train", "eval") if s in sp)
            fl = f"{fmt(v.get('flicker'), 4)} ({fmt(v.get('flicker_truth'), 4)})" if "flicker" in v else "-"
            label = f"{scene} (perfect: {perfect})" if first else ""
            out.append(f"| {label} | {name} | {v['frames']} | {fmt(v['psnr'])} | {fmt(v['ssim'], 3)} | "
                       f"{fmt(v['masked_psnr'])} | {split} | {fl} |")
            first = False
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="+", type=Path)
    ap.add_argument("--scenes", nargs="*")
    args = ap.parse_args()
    print("| scene (perfect inputs) | method | frames | PSNR | SSIM | masked PSNR | train / held-out | flicker (truth) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in args.results:
        for line in rows(r, args.scenes):
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
