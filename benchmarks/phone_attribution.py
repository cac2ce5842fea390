"""Which phone-capture effect costs the removal what: the phone_box layout with one noise at a time.

    .venv/bin/python benchmarks/phone_attribution.py            # build, run the erase steps, score
    .venv/bin/python benchmarks/phone_attribution.py --build-only

From ``config/sim/phone_box.yaml``: ``pb_base`` keeps the highlights, cast shadows and mild motion
blur but drops the three noises; ``pb_exposure``, ``pb_pose`` and ``pb_depth`` add back exposure
drift, pose noise or depth noise alone. Each is removed from the same click with the removal
sims' budgets (120 s stage one); only the erase variants run (no stage two), and their erased
training frames are scored against the simulator's truth (masked PSNR inside the true mask,
flicker through the true plane). Outputs under ``benchmarks/out/phone_attribution/``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.steps.removal_metrics import score_removal  # noqa: E402
from nerase.steps.variants import VARIANTS  # noqa: E402

OUT = ROOT / "benchmarks" / "out" / "phone_attribution"
NOISES = ("exposure", "pose_noise", "depth_noise")
RUNS = {"pb_base": (), "pb_exposure": ("exposure",), "pb_pose": ("pose_noise",), "pb_depth": ("depth_noise",)}


def build(out: Path) -> Path:
    base = yaml.safe_load((ROOT / "config" / "sim" / "phone_box.yaml").read_text())
    kept = {k: v for k, v in base["effects"].items() if k not in NOISES}
    cfg = {"results": str(out / "results"), "scenes": {"demo": {"enabled": False}},
           "field": {"preset": "balanced", "max_time_s": 120}}
    for name, extra in RUNS.items():
        spec = {**base, "name": name, "effects": {**kept, **{k: base["effects"][k] for k in extra}}}
        (out / f"{name}.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
        cfg["scenes"][name] = {"simulate": str(out / f"{name}.yaml"), "masks": {"dilation_px": 2},
                               "prompt": {"frame": "frame-000000", "points": [[140, 80]], "object": "box"},
                               "holdout": {"every": 10, "offset": 5}}
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    return out / "config.yaml"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-only", action="store_true")
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    config = build(OUT)
    if args.build_only:
        return 0
    res = OUT / "results"
    targets = [str(res / s / "erased" / v) for s in RUNS for v in VARIANTS]
    rc = subprocess.call([sys.executable, "-m", "snakemake", *targets, "--cores", str(args.cores), "-s",
                          str(ROOT / "Snakefile"), "-d", str(OUT), "--configfile", str(config)])
    if rc:
        return rc
    print("| run | " + " | ".join(VARIANTS[v].label("erased") for v in VARIANTS) + " |")
    for s in RUNS:
        summ = score_removal(res / s / "scene", res / s / "geometry", res / "sim" / s / "gt", "removed/box", ["box"],
                             list(VARIANTS), [res / s / "erased" / v / "images" for v in VARIANTS],
                             ["erased"] * len(VARIANTS), "simulator", {}, OUT / f"{s}.csv", OUT / f"{s}.json")
        print(f"| {s} | " + " | ".join(f"{summ[v]['masked_psnr']:.2f} / {summ[v]['flicker']:.4f}" for v in VARIANTS)
              + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
