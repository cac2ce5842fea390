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

from nerase.align import path_extent, umeyama
from nerase.colmap.points import ModelPoints, find_model_points, read_model_points
from nerase.depth import DepthEstimates, cameras_of, choose_neighbours, estimate_depths
from nerase.depth.model_points import model_point_depths
from nerase.depth.plane_sweep import N_DEPTHS, WINDOW
from nerase.depth.sparse import sparse_depths
from nerase.io import InputError, atomic_dir, list_images
from nerase.masks import contact_sheet
from nerase.scene import Scene

#: The options of the depth step (scene option ``depth_estimation``) and their defaults.
DEPTH_OPTIONS = {"method": "dense", "n_depths": N_DEPTHS, "window": WINDOW, "neighbours": 4, "refine_poses": "auto",
                 "model": None}

#: What each method is, for the report.
METHODS = {
    "dense": "plane-sweep stereo (coarse pass for the content's range, NCC against the best half of the neighbours, "
             "plane at infinity) + multi-view consistency",
    "sparse": "SIFT matches between neighbour views, epipolar test and triangulation with the poses held fixed",
    "colmap": "the 3D points of the COLMAP model the capture ships, at the pixels of the photos that saw them",
}

#: Method colmap: the model's camera centres must align to the scene's within this share of the
#: camera path's extent (RMS), and this share of the observations must project in front of and
#: inside the photos that made them (else the model is of another world or other photos).
MODEL_ALIGN_REL, MODEL_SEEN_SHARE = 0.01, 0.95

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
    elif opts["method"] == "sparse":
        est = _sparse(scene, int(opts["neighbours"]))
    else:
        est, model_report = _model_points(scene, opts["model"])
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
    extra = {"model": model_report} if opts["method"] == "colmap" else {}
    return extra | {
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


def _model_points(scene: Scene, model: str | None) -> tuple[DepthEstimates, dict]:
    """Method colmap: the capture's COLMAP model points (:mod:`nerase.colmap.points`) in the scene's
    normalized world, as sparse depth (:func:`nerase.depth.model_points.model_point_depths`).

    ``model`` (a model folder or a ``points3D.txt``; relative paths from the capture folder the
    scene was imported from) defaults to the one :func:`~nerase.colmap.points.find_model_points`
    finds in that folder. A full model is aligned to the scene by its camera centres (a
    similarity, :func:`~nerase.align.umeyama`, refused beyond :data:`MODEL_ALIGN_REL`); a bare
    points file is taken in the scene's source world with COLMAP's image numbering (ids in name
    order over all the capture's photos). Either way under :data:`MODEL_SEEN_SHARE` of the
    observations projecting into the photos that made them is an :class:`~nerase.io.InputError`.
    """
    source = Path(scene.meta.get("source") or scene.root)
    path = (source / model) if model else find_model_points(source)
    if path is None:
        raise InputError(f"{source}: depth_estimation method colmap: no COLMAP model there (sparse/0, sparse or "
                         "points3D.txt); give its path as depth_estimation: {model: PATH} or use method dense or sparse")
    pts = read_model_points(path)
    train = {f.name: i for i, f in enumerate(scene.frames)}
    if pts.named:
        s, R, t, rms = _align_model(pts, scene, path)
        xyz_world = s * pts.xyz @ R.T + t
        frame_of = {name: train.get(name, -1) for name in pts.image_size}
        obs_frame = np.array([frame_of[n] for n in pts.obs_image], np.int64)
        scale_uv = np.ones((len(obs_frame), 2))
        for n, (w, h) in pts.image_size.items():
            if train.get(n, -1) >= 0:
                f = scene.frames[train[n]]
                scale_uv[pts.obs_image == n] = (f.width / w, f.height / h)
        obs_uv = (pts.obs_uv + 0.5) * scale_uv - 0.5  # OpenCV pixel centres at the scene's size
        alignment = {"kind": "camera centres (similarity)", "scale": s, "rms_rel": rms}
    else:
        by_id = {f"#{k + 1}": train.get(n, -1) for k, n in enumerate(_colmap_numbering(scene, path))}
        obs_frame = np.array([by_id.get(n, -1) for n in pts.obs_image], np.int64)
        xyz_world, obs_uv = pts.xyz, pts.obs_uv
        alignment = {"kind": "none: the scene's source world, COLMAP's image numbering in name order"}
    xyz = scene.to_normalized(xyz_world)
    depths, confs, counts = model_point_depths(cameras_of(scene), xyz, pts.error, pts.obs_point, obs_frame, obs_uv)
    if counts["observations"] == 0:
        raise InputError(f"{path}: the model's points are observed by none of the scene's training photos (by name)")
    seen = 1.0 - counts["behind_or_outside"] / counts["observations"]
    if seen < MODEL_SEEN_SHARE:
        raise InputError(
            f"{path}: only {100 * seen:.0f}% of the model's {counts['observations']} observations of the training "
            f"photos project in front of and inside the photo that made them (need {100 * MODEL_SEEN_SHARE:.0f}%): "
            "a model of another world or of other photos" + ("" if pts.named else ", or images not numbered 1, 2, ... "
                                                              "in name order (give the full model with its images file)")
        )
    reports = [{"index": i, "name": f.name, "neighbours": [], "seconds": 0.0, "valid_share": float(np.mean(d > 0)),
                "reason": None if np.any(d > 0) else "no model point observed in this photo"}
               for i, (f, d) in enumerate(zip(scene.frames, depths, strict=True))]
    report = {"path": str(path), "points": len(pts.xyz), "alignment": alignment, "observations_seen_share": seen,
              **counts}
    return DepthEstimates(list(range(len(scene))), depths, confs, reports), report


def _colmap_numbering(scene: Scene, path: Path) -> list[str]:
    """The frame names COLMAP's image ids 1, 2, ... stand for in a bare points file: every photo of
    the capture's image folder in file-name order. Refused when the scene does not hold them all
    (a frame selection or skipped photos at import would shift the numbering)."""
    frames = scene.meta["frames"]  # every frame of the scene, held-out ones too
    folders = {Path(f["source_image"]).parent for f in frames if f.get("source_image")}
    if len(folders) != 1:
        raise InputError(f"{path}: a bare points file needs the scene's photos in one folder; give the full model")
    folder = folders.pop()
    files = sorted(p.name for p in list_images(folder))  # COLMAP's and LLFF's order: plain file names
    names = sorted(frames, key=lambda f: Path(f["source_image"]).name)
    if len(files) != len(frames) or files != [Path(f["source_image"]).name for f in names]:
        raise InputError(f"{path}: the scene holds {len(frames)} of the {len(files)} photos in {folder}; COLMAP's "
                         "numbering of a bare points file counts them all: import every photo or give the full model")
    return [f["name"] for f in names]


def _align_model(pts: ModelPoints, scene: Scene, path: Path) -> tuple[float, np.ndarray, np.ndarray, float]:
    """The similarity from the model's world to the scene's source world, by the camera centres of
    the photos both hold (name-matched), and its RMS residual relative to the path's extent."""
    frames = [f for f in scene.frames if f.name in pts.centres]
    if len(frames) < 3:
        raise InputError(f"{path}: the COLMAP model holds {len(frames)} of the scene's training photos by name; "
                         "at least 3 are needed to align it")
    src = np.array([pts.centres[f.name] for f in frames])
    dst = np.array([f.c2w_world[:3, 3] for f in frames])
    try:
        s, R, t = umeyama(src, dst)
    except ValueError as exc:
        raise InputError(f"{path}: cannot align the model's cameras to the scene's ({exc})") from None
    res = dst - (s * src @ R.T + t)
    rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))) / max(path_extent(dst), 1e-12))
    if rms > MODEL_ALIGN_REL:
        raise InputError(f"{path}: the model's camera centres align to the scene's only to {100 * rms:.1f}% of the path "
                         f"(need {100 * MODEL_ALIGN_REL:.0f}%): a model of other photos or other poses")
    return s, R, t, rms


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
