#!/usr/bin/env python
"""Accuracy and speed of the COLMAP fallback (``nerase.colmap.sfm.run_sfm``) on the fox capture.

COLMAP sees only the images (no poses, no intrinsics).  The estimated camera-to-world poses
are aligned to the reference poses of fox's ``transforms.json`` with a similarity (Umeyama on
the camera centres) and compared per frame:

* rotation error: angle of ``R_ref^T R_est`` in degrees;
* position error: distance between camera centres as a fraction of the reference path extent
  (largest distance between two reference camera centres).

The reference poses are themselves COLMAP estimates (instant-ngp's ``colmap2nerf.py`` at full
resolution on 67 images), so the figures measure agreement with that reconstruction, not
errors against ground truth.  ``transforms.json`` is in OpenGL/nerfstudio camera axes (x right,
y up, z back); it is converted to OpenCV (x right, y down, z forward) by negating the 2nd and
3rd rotation columns.  It lists 67 frames of which 50 images exist; frames are matched to
images by file name.

Usage (from the repository root)::

    .venv/bin/python benchmarks/colmap_fox.py                     # downscale 4 (270x480)
    .venv/bin/python benchmarks/colmap_fox.py --downscale 4 2     # both, one JSON
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
from PIL import Image

from nerase.align import align_poses, pose_errors, rotation_angle_deg
from nerase.colmap.model import reconstruction_to_cameras
from nerase.colmap.sfm import run_sfm
from nerase.io import InputError, list_images, read_json, setup_logging, write_json

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "fox"
DEFAULT_OUT = REPO / "benchmarks" / "out" / "colmap_fox.json"

# OpenGL (x right, y up, z back) -> OpenCV (x right, y down, z forward) camera axes.
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    return {
        "nproc": os.cpu_count(),
        "nproc_available": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu_model": cpu_model(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "pycolmap": pycolmap.__version__,
    }


def load_reference(data: Path) -> tuple[dict[str, np.ndarray], dict[str, Any], list[str]]:
    """Reference OpenCV c2w per existing image name, the intrinsics, and the missing frame names."""
    meta = read_json(data / "transforms.json")
    present = {p.name for p in list_images(data / "images")}
    ref: dict[str, np.ndarray] = {}
    missing = []
    for frame in meta["frames"]:
        name = Path(frame["file_path"]).name
        if name not in present:
            missing.append(name)
            continue
        ref[name] = np.asarray(frame["transform_matrix"], dtype=np.float64) @ GL_TO_CV
    intrinsics = {k: meta[k] for k in ("fl_x", "fl_y", "cx", "cy", "w", "h", "k1", "k2", "p1", "p2") if k in meta}
    return ref, intrinsics, sorted(missing)


def downscale_images(src: Path, dst: Path, names: list[str], factor: int) -> tuple[int, int]:
    """Write ``names`` from ``src`` into ``dst`` shrunk by ``factor`` (PIL bicubic); return (w, h)."""
    dst.mkdir(parents=True, exist_ok=True)
    size = None
    for name in names:
        with Image.open(src / name) as im:
            im = im.convert("RGB")
            if factor != 1:
                im = im.resize((round(im.width / factor), round(im.height / factor)), Image.Resampling.BICUBIC)
            im.save(dst / name, quality=95)
            size = im.size
    assert size is not None
    return size


def constant_rotation_offset(est: np.ndarray, ref: np.ndarray) -> dict[str, Any]:
    """Split the rotation error into a constant camera-frame offset and the per-frame rest.

    With ``Q_i = R_ref_i^T R_est_i`` (after alignment), a constant ``Q`` is what a different
    principal point (or any fixed intrinsics bias) produces: every camera looks a little to the
    side.  ``Q`` is the chordal mean of the ``Q_i`` (their sum projected onto SO(3)).
    """
    aligned = align_poses(est, ref)
    Q = np.swapaxes(ref[:, :3, :3], 1, 2) @ aligned[:, :3, :3]
    U, _, Vt = np.linalg.svd(Q.sum(axis=0))
    Q_mean = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    rest = rotation_angle_deg(Q_mean.T @ Q)
    return {
        "offset_deg": float(rotation_angle_deg(Q_mean)),
        "residual_rotation_deg": {
            "mean": float(rest.mean()),
            "median": float(np.median(rest)),
            "max": float(rest.max()),
        },
    }


def run_one(data: Path, work: Path, factor: int, args: argparse.Namespace, logger: logging.Logger) -> dict[str, Any]:
    ref, ref_K, missing = load_reference(data)
    names = sorted(ref)
    if args.limit:
        names = names[: args.limit]
    t0 = time.perf_counter()
    image_dir = work / f"images_d{factor}"
    width, height = downscale_images(data / "images", image_dir, names, factor)
    prep_s = time.perf_counter() - t0
    logger.info("downscale %d: %d images at %dx%d (%.1f s)", factor, len(names), width, height, prep_s)

    result = run_sfm(
        image_dir,
        work / f"sfm_d{factor}",
        image_names=names,
        camera_model=args.camera_model,
        matcher=args.matcher,
        max_image_size=max(width, height),
        max_num_features=args.max_features,
        refine_principal_point=args.refine_principal_point,
        num_threads=args.threads,
        mapping_threads=args.mapping_threads,
        seed=args.seed,
        logger=logger,
    )
    cams = reconstruction_to_cameras(result.model_dir)
    est = np.stack([c["c2w"] for c in cams])
    refs = np.stack([ref[c["name"]] for c in cams])
    err = pose_errors(est, refs)
    offset = constant_rotation_offset(est, refs)

    K = cams[0]["K"]
    focal = {
        "estimated_fx_fullres": float(K[0, 0] * factor),
        "estimated_fy_fullres": float(K[1, 1] * factor),
        "reference_fl_x": ref_K.get("fl_x"),
        "reference_fl_y": ref_K.get("fl_y"),
    }
    if ref_K.get("fl_x"):
        focal["fx_rel_error"] = focal["estimated_fx_fullres"] / ref_K["fl_x"] - 1.0
    # Principal points at full resolution in COLMAP's pixel convention (as transforms.json).
    pp = {
        "estimated_cx_cy_fullres": [(K[0, 2] + 0.5) * factor, (K[1, 2] + 0.5) * factor],
        "reference_cx_cy": [ref_K.get("cx"), ref_K.get("cy")],
    }
    if ref_K.get("cx") is not None and ref_K.get("fl_x"):
        d = np.hypot(pp["estimated_cx_cy_fullres"][0] - ref_K["cx"], pp["estimated_cx_cy_fullres"][1] - ref_K["cy"])
        pp["offset_px_fullres"] = float(d)
        pp["offset_as_angle_deg"] = float(np.degrees(np.arctan2(d, ref_K["fl_x"])))
    return {
        "downscale": factor,
        "image_size": [width, height],
        "num_images": result.num_images,
        "num_registered": result.num_registered,
        "unregistered": result.unregistered,
        "num_points3d": result.num_points3d,
        "num_models": result.num_models,
        "mean_reprojection_error_px": result.mean_reprojection_error,
        "rotation_deg": err["rotation_deg"],
        "position_frac": err["position_frac"],
        "rotation_constant_offset": offset,
        "reference_path_extent": err["extent"],
        "timings_s": {"downscale_s": prep_s, **result.timings},
        "camera": {"model": cams[0]["model"], "params": cams[0]["params"], **focal, **pp},
        "per_frame": {
            c["name"]: {"rotation_deg": r, "position_frac": p}
            for c, r, p in zip(cams, err["per_frame"]["rotation_deg"], err["per_frame"]["position_frac"], strict=True)
        },
        "reference_frames_without_image": len(missing),
    }


def print_summary(run: dict[str, Any]) -> None:
    r, p, t = run["rotation_deg"], run["position_frac"], run["timings_s"]
    o, cam = run["rotation_constant_offset"], run["camera"]
    w, h = run["image_size"]
    print(
        f"downscale {run['downscale']} ({w}x{h}): registered {run['num_registered']}/{run['num_images']}, "
        f"{run['num_points3d']} points, reproj {run['mean_reprojection_error_px']:.3f} px\n"
        f"  rotation error deg  mean {r['mean']:.3f}  median {r['median']:.3f}  max {r['max']:.3f}\n"
        f"  position error/extent mean {p['mean']:.4f}  median {p['median']:.4f}  max {p['max']:.4f}\n"
        f"  constant camera-frame rotation offset {o['offset_deg']:.3f} deg; residual mean "
        f"{o['residual_rotation_deg']['mean']:.3f}  max {o['residual_rotation_deg']['max']:.3f}\n"
        f"  focal (full res) {cam['estimated_fx_fullres']:.1f} vs reference {cam['reference_fl_x']}; "
        f"principal point offset {cam.get('offset_px_fullres', float('nan')):.1f} px "
        f"(= {cam.get('offset_as_angle_deg', float('nan')):.3f} deg)\n"
        f"  time s: features {t['features_s']:.1f}  matching {t['matching_s']:.1f}  "
        f"mapping {t['mapping_s']:.1f}  total {t['total_s']:.1f} (+ downscale {t['downscale_s']:.1f})"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="fox folder (images/, transforms.json)")
    ap.add_argument("--downscale", type=int, nargs="+", default=[4], help="image downscale factor(s)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON results file")
    ap.add_argument("--work", type=Path, default=None, help="keep COLMAP work files here (default: temporary)")
    ap.add_argument("--matcher", choices=["exhaustive", "sequential"], default="exhaustive")
    ap.add_argument("--camera-model", default="OPENCV")
    ap.add_argument("--max-features", type=int, default=8192)
    ap.add_argument("--refine-principal-point", action="store_true", help="let bundle adjustment refine cx, cy")
    ap.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--mapping-threads", type=int, default=1, help="mapper threads (1: repeatable)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limit", type=int, default=0, help="use only the first N images (0: all)")
    args = ap.parse_args(argv)

    logger = setup_logging()
    data = args.data.resolve()
    if not (data / "transforms.json").is_file() or not (data / "images").is_dir():
        print(f"error: {data}: expected transforms.json and images/ (fox data set)", file=sys.stderr)
        return 2

    runs = []
    with tempfile.TemporaryDirectory(prefix="colmap_fox-") as tmp:
        work = args.work.resolve() if args.work else Path(tmp)
        for factor in args.downscale:
            try:
                run = run_one(data, work, factor, args, logger)
            except InputError as exc:
                print(f"error: downscale {factor}: {exc}", file=sys.stderr)
                return 1
            print_summary(run)
            runs.append(run)

    report = {
        "benchmark": "colmap_fox",
        "data": str(data),
        "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
        "settings": {
            "matcher": args.matcher,
            "camera_model": args.camera_model,
            "max_num_features": args.max_features,
            "num_threads": args.threads,
            "mapping_threads": args.mapping_threads,
            "seed": args.seed,
            "single_camera": True,
            "refine_principal_point": args.refine_principal_point,
        },
        "metric_definitions": {
            "rotation_deg": "angle of R_ref^T R_est after similarity alignment of camera centres",
            "position_frac": "|c_ref - c_est| after alignment / max pairwise distance of reference centres",
        },
        "machine": machine_info(),
        "runs": runs,
    }
    write_json(args.out, report)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
