"""The erase step's fills side by side on finished runs: which 2D inpainter and which way of filling
what no photo saw, scored on the erased frames (no stage two).

    .venv/bin/python benchmarks/fill_sweep.py results_ff --scenes ff_bench ff_bench_rgb \\
        --fills method:telea:inpaint method:telea:carry method:patch:carry per_frame:telea per_frame:patch \\
        --out results_ff/fill_sweep/tuned.json

Each ``--fills`` entry is ``VARIANT:METHOD[:REST][:DEPTH_WEIGHT]`` (a variant of
:data:`nerase.steps.variants.VARIANTS`, a ``removal.inpaint.method``, ``removal.inpaint.rest`` and
``removal.inpaint.depth_weight``). Per scene the run's own inputs are reused (``RESULTS/SCENE``:
scene, masks, geometry, stage one and the ``skip`` variant's field renders, its estimated depth);
every fill is erased with :func:`nerase.steps.erase.erase_frames` into
``RESULTS/fill_sweep/SCENE/LABEL`` (kept: the pictures, ``benchmarks/fill_sheet.py``) and its
training frames scored against the simulator's truth in the removal table's protocol
(:func:`nerase.steps.removal_metrics.removal_table`: masked PSNR, box SSIM, texture ratio and its
distance from 1, flicker through the true plane). Writes one JSON: per scene and fill the summary,
the erase step's seconds and its report's counts. The run must be idle otherwise: the seconds are
wall-clock on this machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.io import atomic_file, read_json  # noqa: E402
from nerase.scene import Scene  # noqa: E402
from nerase.steps.erase import erase_frames  # noqa: E402
from nerase.steps.removal_metrics import load_images, removal_table, simulator_truth  # noqa: E402

KEEP = ("masked_psnr", "box_ssim", "texture_ratio", "texture_distance", "texture_px", "flicker", "flicker_truth",
        "psnr", "ssim", "frames")


def parse_fill(text: str) -> dict:
    """``VARIANT:METHOD[:REST][:DEPTH_WEIGHT]`` as a dict (label: the text with ``:`` as ``-``)."""
    parts = text.split(":")
    if not 2 <= len(parts) <= 4:
        raise SystemExit(f"--fills {text!r}: expected VARIANT:METHOD[:REST][:DEPTH_WEIGHT]")
    fill = {"label": "-".join(parts), "variant": parts[0], "method": parts[1]}
    if len(parts) > 2 and parts[2]:
        fill["rest"] = parts[2]
    if len(parts) > 3:
        fill["depth_weight"] = float(parts[3])
    return fill


def run_scene(results: Path, name: str, fills: list[dict], threads: int) -> dict:
    base = results / name
    metrics = read_json(base / "removal" / "metrics.json")  # the finished run's truth and inputs
    truth_dir = Path(metrics["truth"])
    folder = "removed_all" if (truth_dir / "removed_all").is_dir() and len(metrics["removed"]) != 1 \
        else f"removed/{metrics['removed'][0]}"
    if not (truth_dir / folder).is_dir():
        folder = "removed_all"
    depth = "estimated" if (base / "depth").is_dir() else "sensor"
    scene = Scene(base / "scene")
    truth = simulator_truth(scene, truth_dir, folder, metrics["removed"])
    training = set(scene.training().names)
    names = [n for n in truth.names if n in training]
    out = {"truth_folder": folder, "depth": depth, "inputs": metrics["inputs"], "fills": {}}
    for fill in fills:
        dest = results / "fill_sweep" / name / fill["label"]
        opts = {"method": fill["method"], "radius": 5, "box_margin": "auto", "rest": fill.get("rest", "inpaint")}
        if "depth_weight" in fill:
            opts["depth_weight"] = fill["depth_weight"]
        t0 = time.perf_counter()
        n, report = erase_frames(fill["variant"], base / "scene", base / "masks", dest, opts,
                                 geometry_dir=base / "geometry", checkpoint=base / "stage1" / "field.pt",
                                 renders_dir=base / "erased" / "skip", threads=threads, depth=depth,
                                 depth_dir=base / "depth" if depth == "estimated" else None)
        seconds = time.perf_counter() - t0
        print(f"{name:22s} {fill['label']:28s} erased in {seconds:6.1f} s", flush=True)
        out["fills"][fill["label"]] = {
            "seconds": round(seconds, 2), "seconds_per_frame": round(seconds / max(n, 1), 3), "options": opts,
            "report": {k: v for k, v in report.items() if isinstance(v, (int, float, str))}}
    # scored together: the truth's warps through the plane (flicker) are made once per frame pair
    _, summary = removal_table(truth, {f["label"]: (names, load_images(results / "fill_sweep" / name / f["label"]
                                                                        / "images", names)) for f in fills})
    for fill in fills:
        s = summary[fill["label"]]
        row = out["fills"][fill["label"]]
        row.update({k: s.get(k) for k in KEEP})
        print(f"{name:22s} {fill['label']:28s} masked PSNR {row['masked_psnr']:6.2f}  box SSIM {row['box_ssim']:.3f}  "
              f"texture {row['texture_ratio']:.2f}  flicker {row.get('flicker') or float('nan'):.4f}  "
              f"{row['seconds']:6.1f} s", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--scenes", nargs="+", required=True)
    ap.add_argument("--fills", nargs="+", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    fills = [parse_fill(f) for f in args.fills]
    record = {"command": " ".join(["benchmarks/fill_sweep.py", *(argv if argv is not None else sys.argv[1:])]),
              "machine": f"{os.cpu_count()} cores", "scenes": {}}
    for name in args.scenes:
        record["scenes"][name] = run_scene(args.results, name, fills, args.threads)
        with atomic_file(args.out) as fh:  # each scene as it lands
            json.dump(record, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
