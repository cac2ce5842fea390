"""A SPIn-NeRF-style removal benchmark made by the simulator, run through the real workflow.

    .venv/bin/python benchmarks/spin_layout.py              # build the scene, then run snakemake
    .venv/bin/python benchmarks/spin_layout.py --build-only

The layout of SPIn-NeRF's benchmark scenes: the training views WITH the object and, posed in the
same frame, views photographed WITHOUT it, sorted first, with masks of where the object stood in
them (SPIn-NeRF's ``test_label/``). Here: the demo scene's 60-frame orbit with its box
(``config/sim/demo.yaml``), and 40 views of the same room without the box (the box shrunk to
2 mm, invisible) from other cameras: the orbit started half a step later, 4 cm higher. Both are
RGB-D frame folders; the object-free ones are renamed ``a-free-NNNNNN`` and bring no masks of
their own. Their masks come from the simulator's truth: the object-free cameras simulated a third
time WITH the box at full size; its ground-truth masks (``masks/box/``) are saved, one pixel wider
and taller (nearest, like SPIn-NeRF's off-by-one labels), as ``test_label/a-free-NNNNNN.png``.
The scene is imported with ``holdout: {first: 40}``, ``test_mask_folder: test_label`` and
``removal_truth: held_out``, so the object-free photos are the truth: every method's stage-two
field (the method and the baselines (a), (b), (c)) is rendered at their cameras and scored there
(masked PSNR inside the test_label masks, where the object stood).

Outputs under ``benchmarks/out/spin_layout/``: the scene folder ``bench/``, the config
``config.yaml`` and the workflow's ``results/`` (``results/bench/removal/metrics.{csv,json}``).
Fields: 120 s stage one, 90 s stage two (as ``config/removal_sims.yaml``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.sim.render import look_at_center, simulate  # noqa: E402
from nerase.sim.scene import build_scene  # noqa: E402
from nerase.sim.spec import load_spec  # noqa: E402

OUT = ROOT / "benchmarks" / "out" / "spin_layout"
FREE = 40


def build(out: Path) -> Path:
    spec = load_spec(ROOT / "config" / "sim" / "demo.yaml")
    work = out / "sim"
    if work.exists():
        shutil.rmtree(work)
    simulate(spec, work / "with", work / "gt_with", progress=False)
    free = json.loads(json.dumps(spec))
    free["frames"] = FREE
    free["objects"][0]["size"] = [0.002, 0.002, 0.002]
    free["path"] = {**free["path"], "start_deg": 3.0, "height": free["path"]["height"] + 0.04}
    simulate(free, work / "without", work / "gt_without", progress=False)
    # the same object-free cameras with the box at full size: where it stood there (the test masks);
    # the orbit looks at the objects' centre, so pin it to the object-free run's (the 2 mm box's)
    free_with = json.loads(json.dumps(free))
    free_with["objects"][0]["size"] = list(spec["objects"][0]["size"])
    free_with["path"] = {**free["path"], "look_at": look_at_center(free, build_scene(free)).tolist()}
    simulate(free_with, work / "free_with", work / "gt_free_with", progress=False)
    bench = out / "bench"
    if bench.exists():
        shutil.rmtree(bench)
    shutil.copytree(work / "with", bench)
    for p in sorted((work / "without").iterdir()):
        if p.name.startswith("frame-") and p.name.endswith((".color.png", ".depth.png", ".pose.txt")):
            shutil.copy2(p, bench / p.name.replace("frame-", "a-free-"))
    labels = bench / "test_label"
    labels.mkdir()
    obj = spec["objects"][0]["name"]
    for p in sorted((work / "gt_free_with" / "masks" / obj).glob("frame-*.png")):
        m = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)  # 0/255
        h, w = m.shape
        m = cv2.resize(m, (w + 1, h + 1), interpolation=cv2.INTER_NEAREST)  # SPIn-NeRF's labels are off by one
        cv2.imwrite(str(labels / p.name.replace("frame-", "a-free-")), m)
    return bench


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-only", action="store_true")
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    bench = build(OUT)
    cfg = {
        "results": str(OUT / "results"),
        "scenes": {
            "demo": {"enabled": False},
            "bench": {"path": str(bench), "holdout": {"first": FREE}, "test_mask_folder": "test_label",
                      "removal_truth": "held_out", "remove": True,
                      "prompt": {"frame": "frame-000000", "points": [[128, 95]]}, "masks": {"dilation_px": 2}},
        },
        "field": {"preset": "balanced", "max_time_s": 120},
        "removal": {"stage2": {"max_time_s": 90}, "path": {"frames": 24}},
    }
    (OUT / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    print(f"scene: {bench}  config: {OUT / 'config.yaml'}")
    if args.build_only:
        return 0
    cmd = [sys.executable, "-m", "snakemake", "--cores", str(args.cores), "-s", str(ROOT / "Snakefile"),
           "-d", str(OUT), "--configfile", str(OUT / "config.yaml")]
    rc = subprocess.call(cmd)
    if rc:
        return rc
    summary = json.loads((OUT / "results" / "bench" / "removal" / "metrics.json").read_text())
    print(f"{'method':45s} {'PSNR':>6s} {'SSIM':>6s} {'masked':>7s} {'flicker':>8s}")
    for name, v in summary["methods"].items():
        print(f"{name:45s} {v['psnr']:6.2f} {v['ssim']:6.3f} {v['masked_psnr']:7.2f} {v.get('flicker', float('nan')):8.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
