"""Stage-one field benchmark: accuracy against training time, throughput, render speed.

    .venv/bin/python benchmarks/field_bench.py fox          # 10 min: PSNR/SSIM at 1, 2.5, 5, 10 min
    .venv/bin/python benchmarks/field_bench.py lego         # white background, every 8th held out
    .venv/bin/python benchmarks/field_bench.py labelfusion  # with vs without depth supervision
    .venv/bin/python benchmarks/field_bench.py statue --set pose_refinement=off   # LLFF (COLMAP) poses
    .venv/bin/python benchmarks/field_bench.py ff_free_b --scene-dir results_ff_field/ff_free_b/scene \
        --depth-dir results_ff_field/ff_free_b/depth --time 300   # a pipeline's scene, its estimated depth

Fox: ../shared/data/fox, images /8 (135x240, PIL bicubic), the 50 frames with images sorted by
name, every 8th held out (0001, 0012, 0027, 0042, 0073, 0089, 0110), 43 train; held-out PSNR and
SSIM against the downscaled photos; time counted from the first training step (evaluation time
excluded). Results go to benchmarks/out/field_NAME.json.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.camera import FAR_T, NEAR_T, camera_rays  # noqa: E402
from nerase.field.config import make_config  # noqa: E402
from nerase.field.evaluate import evaluate  # noqa: E402
from nerase.field.render import render_view  # noqa: E402
from nerase.field.train import train  # noqa: E402
from nerase.importers import import_scene  # noqa: E402
from nerase.io import describe_machine  # noqa: E402
from nerase.scene import Scene, open_scene  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"
NERFACTO_FOX = {"5min": 13.2, "10min": 16.2, "24min": 17.55, "ssim_24min": 0.50, "s_per_step_4096": 5.96}

SCENES = {
    "fox": {"options": {"downscale": 8, "skip_missing_images": True, "holdout": {"every": 8}},
            "train": {"max_time_s": 600.0, "eval_at_s": [60, 150, 300, 600]}},
    "lego": {"options": {"downscale": 4, "holdout": {"every": 8}},
             "train": {"max_time_s": 300.0, "eval_at_s": [60, 150, 300], "eval_max_views": 1000}},
    "statue": {"options": {"downscale": 2, "holdout": {"every": 8}},
               "train": {"max_time_s": 150.0, "eval_at_s": [60, 150], "eval_max_views": 1000}},
    "labelfusion": {"options": {"sequence": "masks", "depth": {"scale": 1e-4, "shift": 3}, "holdout": {"every": 5}},
                    "train": {"max_time_s": 120.0, "eval_at_s": [60, 120]}},
}


def prepare(name: str, work: Path) -> Scene:
    out = work / name / "scene"
    if not (out / "cameras.json").is_file():
        import_scene(SHARED / name, out, name, SCENES[name]["options"])
    return Scene(out)


def render_speed(fld, scene: Scene, width: int = 256, height: int = 192, repeats: int = 3) -> dict:
    """Seconds to render one width x height frame from the first camera's pose (intrinsics rescaled)."""
    f = scene.frames[0]
    K = f.K.copy()
    K[0] *= width / f.width
    K[1] *= height / f.height
    o, d, _ = camera_rays(K, f.c2w, width, height)
    fld.render(o, d, NEAR_T, FAR_T)  # warm-up (kernels compiled)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fld.render(o, d, NEAR_T, FAR_T)
        times.append(time.perf_counter() - t0)
    return {"size": [width, height], "seconds": float(np.median(times))}


def depth_error(fld, scene: Scene, cfg) -> dict:
    """Median |rendered z-depth - sensor depth| on held-out frames, in source units (metres)."""
    errs = []
    for i in scene.indices("eval"):
        sensor = scene.depth(i)
        out = render_view(fld, scene, i, cfg.near, cfg.far)
        valid = sensor > 0
        errs.append(np.abs(out["depth"][valid] / scene.scale - sensor[valid]))
    e = np.concatenate(errs)
    return {"median_m": float(np.median(e)), "mean_m": float(np.mean(e)), "p90_m": float(np.percentile(e, 90))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", help=f"{', '.join(sorted(SCENES))}, or a name for --scene-dir")
    ap.add_argument("--scene-dir", type=Path, default=None,
                    help="an imported scene folder (a pipeline's results/SCENE/scene) to train on instead")
    ap.add_argument("--depth-dir", type=Path, default=None,
                    help="with --scene-dir: the depth step's folder (results/SCENE/depth): its estimated depth")
    ap.add_argument("--steps", type=int, default=None,
                    help="train this many steps (no time budget: runs beside others compare)")

    ap.add_argument("--preset", default="balanced")
    ap.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "out" / "scenes")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--time", type=float, default=None, help="override the training time budget (s)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a training option (YAML value), e.g. --set content=field --set prune_weight=1e-3")
    ap.add_argument("--variant", default=None, help="labelfusion: run only this variant (depth, no_depth)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if args.scene_dir is not None:
        scene = open_scene(args.scene_dir, "estimated" if args.depth_dir else "sensor", args.depth_dir)
        targs = {"max_time_s": 300.0, "eval_at_s": [60, 150, 300], "eval_max_views": 1000}
    elif args.scene not in SCENES:
        sys.exit(f"unknown scene {args.scene!r}: one of {', '.join(sorted(SCENES))}, or give --scene-dir")
    elif not (SHARED / args.scene).is_dir():
        sys.exit(f"{SHARED / args.scene} not present")
    else:
        scene = prepare(args.scene, args.work)
        targs = dict(SCENES[args.scene]["train"])
    for kv in args.set:
        k, _, v = kv.partition("=")
        v = yaml.safe_load(v)
        try:
            v = float(v) if isinstance(v, str) else v  # YAML 1.1 reads 1e-3 as a string
        except ValueError:
            pass
        targs[k] = v
    if args.time:
        targs["max_time_s"] = args.time
        targs["eval_at_s"] = [t for t in targs["eval_at_s"] if t < args.time] + [args.time]
    if args.steps:
        targs.update(max_steps=args.steps, max_time_s=1e9, eval_at_s=[1e9])
    result = {"scene": args.scene, "preset": args.preset, "machine": describe_machine(), "runs": []}
    variants = [("depth", {}), ("no_depth", {"depth_weight": 0.0})] if args.scene == "labelfusion" else [("", {})]
    if args.variant:
        variants = [v for v in variants if v[0] == args.variant]
    for label, extra in variants:
        cfg = make_config(args.preset, **targs, **extra)
        fld, rep = train(scene, cfg)
        run = {"variant": label or "default", "curve": rep["curve"], "steps": rep["steps"],
               "train_time_s": rep["train_time_s"], "samples_per_s": rep["samples_per_s"],
               "rays_per_s": rep["rays_per_s"], "resolution": rep["resolution"], "grid_frame": rep["grid_frame"],
               "pruned_cells": rep["pruned_cells"], "samples_per_ray_last": rep["samples_per_ray_last"],
               "pose_refinement": rep["pose_refinement"] and {k: v for k, v in rep["pose_refinement"].items()
                                                              if k != "frames"},
               "occupancy": rep["occupancy"],
               "render": render_speed(fld, scene), "config": rep["config"],
               # the field's fit: every 6th training view (the held-out aim: within 3 dB of these)
               "train_views": evaluate(fld, scene, scene.indices("train")[::6], cfg)}
        if scene.meta["has_depth"]:
            run["heldout_depth_error"] = depth_error(fld, scene, cfg)
        result["runs"].append(run)
        print(json.dumps({k: v for k, v in run.items() if k != "config"}, indent=1))
    if args.scene == "fox":
        result["nerfacto_reference"] = NERFACTO_FOX
    out = args.out or ROOT / "benchmarks" / "out" / f"field_{args.scene}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
