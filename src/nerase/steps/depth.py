"""The depth step: multi-view depth for the training frames of a capture without (or withholding) depth.

Writes ``out_dir/depth/NAME.npy`` (float32 z-depth in the scene's SOURCE-WORLD units, like the
scene's own ``depth/``; 0 = no depth) and ``out_dir/confidence/NAME.npy`` (float32 in [0, 1], 0
where no depth) for every training frame, a contact sheet of the depth maps and a report. The
later steps open the scene with this depth in place of sensor depth
(:meth:`nerase.scene.Scene.with_depth`). Only the training frames' images and cameras are read:
never the scene's own depth maps, never a held-out frame.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from nerase.depth import DepthEstimates, cameras_of, choose_neighbours, estimate_depths
from nerase.depth.plane_sweep import N_DEPTHS, WINDOW
from nerase.depth.sparse import sparse_depths
from nerase.io import InputError, atomic_dir
from nerase.masks import contact_sheet
from nerase.scene import Scene

#: The options of the depth step (scene option ``depth_estimation``) and their defaults.
DEPTH_OPTIONS = {"method": "dense", "n_depths": N_DEPTHS, "window": WINDOW, "neighbours": 4, "refine_poses": "auto"}

#: What each method is, for the report.
METHODS = {
    "dense": "plane-sweep stereo (coarse pass for the content's range, NCC against the best half of the neighbours, "
             "plane at infinity) + multi-view consistency",
    "sparse": "SIFT matches between neighbour views, epipolar test and triangulation with the poses held fixed",
}

#: Share of a training frame's pixels with depth below which the report warns about the frame.
LOW_VALID_SHARE = 0.1


def estimate_scene_depth(scene_dir: str | Path, out_dir: str | Path, sheet: str | Path, options: dict | None = None) -> dict:
    """Estimate and write the depth of every training frame of ``scene_dir``; return the report.

    The report holds the method and its options, per frame the neighbours, the sweep range, the
    share of pixels with depth and the seconds, and the totals. A scene in which no frame gets any
    depth is an :class:`~nerase.io.InputError` (say why: no neighbours, no texture).
    """
    opts = {**DEPTH_OPTIONS, **(options or {})}
    bad = sorted(set(opts) - set(DEPTH_OPTIONS))
    if bad:
        raise InputError(f"depth_estimation: unknown option(s) {', '.join(bad)}; known: {', '.join(DEPTH_OPTIONS)}")
    t0 = time.perf_counter()
    scene = Scene(scene_dir).with_depth("none").training()
    if len(scene) < 2:
        raise InputError(f"{scene.root}: multi-view depth needs at least two training frames, the scene has {len(scene)}")
    if opts["method"] not in METHODS:
        raise InputError(f"depth_estimation: method must be one of {', '.join(METHODS)}, got {opts['method']!r}")
    if opts["method"] == "dense":
        est = estimate_depths(scene, n_depths=int(opts["n_depths"]), window=int(opts["window"]), k=int(opts["neighbours"]),
                              refine_poses={True: "on", False: "off"}.get(opts["refine_poses"], opts["refine_poses"]))
    else:
        est = _sparse(scene, int(opts["neighbours"]))
    seconds = time.perf_counter() - t0
    if not any(np.any(d > 0) for d in est.depths):
        reasons = sorted({r["reason"] for r in est.reports if r["reason"]})
        raise InputError(f"{scene.root}: multi-view depth found no pixel with depth in any frame: {'; '.join(reasons)}")
    with atomic_dir(out_dir) as tmp:
        (tmp / "depth").mkdir()
        (tmp / "confidence").mkdir()
        for i, d, c in zip(est.indices, est.depths, est.confidences, strict=True):
            name = scene.frames[i].name
            np.save(tmp / "depth" / f"{name}.npy", (d / scene.scale).astype(np.float32))
            np.save(tmp / "confidence" / f"{name}.npy", c.astype(np.float32))
    contact_sheet([depth_picture(d) for d in est.depths], [None] * len(est.depths), scene.names, sheet)
    shares = [r["valid_share"] for r in est.reports]
    return {
        "method": METHODS[opts["method"]],
        "options": opts,
        "frames": len(est.indices),
        "valid_share_mean": float(np.mean(shares)),
        "valid_share_min": float(np.min(shares)),
        "frames_low_valid_share": [r["name"] for r in est.reports if r["valid_share"] < LOW_VALID_SHARE],
        "seconds": seconds,
        "seconds_per_frame": seconds / len(est.indices),
        "pose_refinement": {k: v for k, v in est.pose_refinement.items() if k not in ("rotation_deg", "translation")}
        | ({"rotation_deg_max": max(est.pose_refinement["rotation_deg"]),
            "translation_max": max(est.pose_refinement["translation"])} if "rotation_deg" in est.pose_refinement else {}),
        "per_frame": [{k: v for k, v in r.items() if k != "index"} | {"neighbours": [scene.frames[j].name for j in r["neighbours"]]}
                      for r in est.reports],
    }


def _sparse(scene: Scene, k: int) -> DepthEstimates:
    """:func:`nerase.depth.sparse.sparse_depths` of every frame of ``scene``, as DepthEstimates."""
    cams = cameras_of(scene)
    idx = list(range(len(scene)))
    nb = [choose_neighbours(cams, i, k=k, candidates=idx) for i in idx]
    t0 = time.perf_counter()
    depths, confs, rep = sparse_depths([scene.image(i) for i in idx], cams, nb)
    per = (time.perf_counter() - t0) / max(len(idx), 1)
    reports = [{"index": i, "name": scene.frames[i].name, "neighbours": nb[i], "seconds": per,
                "valid_share": float(np.mean(d > 0)), "features": rep["features"][i],
                "reason": None if np.any(d > 0) else "no triangulated point seen in this frame"} for i, d in enumerate(depths)]
    return DepthEstimates(idx, depths, confs, reports)


def depth_picture(depth: np.ndarray) -> np.ndarray:
    """uint8 RGB picture of a z-depth map: inverse depth on a blue (far) to yellow (near) ramp over
    its 2nd-98th percentiles, black where there is no depth."""
    out = np.zeros((*depth.shape, 3), np.uint8)
    ok = depth > 0
    if not ok.any():
        return out
    inv = 1.0 / depth[ok]
    lo, hi = np.percentile(inv, [2, 98])
    t = np.clip((inv - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    out[ok] = np.stack([255 * t, 64 + 160 * t, 255 * (1 - t)], axis=1).astype(np.uint8)
    return out
