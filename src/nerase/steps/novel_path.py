"""Step ``render_path``: a smooth novel camera path rendered from a field to PNG frames and MP4s.

The poses come from :func:`nerase.camera.smooth_path` (the capture's trajectory smoothed, so every
view is a novel one; it suits both object-centric orbits and forward-facing captures, where an
orbit around the object would leave the capture's coverage). :func:`render_path` renders them
with the scene's first camera's intrinsics, writes ``rgb/``, ``depth/``, ``acc/`` and the two MP4s, and
measures the path's temporal consistency (:func:`path_consistency`, inside the skip boxes'
pixels too: :func:`box_regions`).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from tqdm import tqdm

from nerase.camera import NEAR, camera_rays, in_image, lift_depth, project_points, sample_bilinear, smooth_path
from nerase.field.grid import checkpoint_bounds, load_checkpoint
from nerase.field.render import render_camera
from nerase.io import atomic_dir, write_json
from nerase.rays import Box, ray_box_intersect
from nerase.scene import Scene
from nerase.video import write_mp4, write_player


def depth_colormap(depth: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """uint8 RGB picture of a depth map: near bright, far dark (turbo), 0 = no depth -> black."""
    d = np.clip((depth - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    rgb = cv2.applyColorMap(np.round((1.0 - d) * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    rgb[depth <= 0] = 0
    return rgb


def path_consistency(rgbs: list[np.ndarray], depths: list[np.ndarray], poses: np.ndarray, K: np.ndarray,
                     regions: list[np.ndarray] | None = None) -> dict:
    """Temporal consistency along a rendered path: each frame k+1's pixels lifted with its depth
    (normalized z, 0 = none), projected into frame k and compared with frame k's colour there:
    mean absolute difference (0-1 scale) over all pixels, and inside ``regions[k+1]`` (the filled
    area, e.g. the removed object's box) when given. Lower is steadier."""
    h, w = depths[0].shape
    vv, uu = np.mgrid[0:h, 0:w]
    uu, vv = uu.reshape(-1), vv.reshape(-1)
    all_d, reg_d = [], []
    for k in range(len(rgbs) - 1):
        z = depths[k + 1].reshape(-1)
        ok = z > 0
        pts = lift_depth(z[ok], K, poses[k + 1], uu[ok], vv[ok])
        uv, zk = project_points(pts, K, poses[k])
        vis = (zk > NEAR) & in_image(uv, w, h)
        idx = np.flatnonzero(ok)[vis]
        prev = rgbs[k].astype(np.float64) / 255.0
        here = rgbs[k + 1].reshape(-1, 3)[idx].astype(np.float64) / 255.0
        warped = np.stack([sample_bilinear(prev[..., c], uv[vis]) for c in range(3)], axis=1)
        diff = np.abs(warped - here).mean(axis=1)
        all_d.append(float(diff.mean()) if diff.size else np.nan)
        if regions is not None:
            sel = regions[k + 1].reshape(-1)[idx]
            reg_d.append(float(diff[sel].mean()) if sel.sum() >= 10 else np.nan)
    out = {"mean_abs_diff": float(np.nanmean(all_d)) if all_d else float("nan")}
    if regions is not None:
        out["region_mean_abs_diff"] = float(np.nanmean(reg_d)) if np.isfinite(reg_d).any() else float("nan")
    return out


def box_regions(boxes, poses: np.ndarray, K: np.ndarray, width: int, height: int) -> list[np.ndarray]:
    """Pixels whose rays cross any of ``boxes`` in each pose (the area a skip box erases)."""
    out = []
    for pose in poses:
        o, d, _ = camera_rays(K, pose, width, height)
        hit = np.zeros(len(o), bool)
        for b in boxes:
            _, _, h = ray_box_intersect(o, d, *b, dtype=np.float64)
            hit |= h
        out.append(hit.reshape(height, width))
    return out


def render_path(fld, scene: Scene, poses: np.ndarray, out_dir: str | Path, near: float, far: float,
                boxes=None, fps: int = 24, depth_range: tuple[float, float] | None = None,
                title: str = "novel path") -> dict:
    """Render ``poses`` with the scene's first camera's intrinsics: ``rgb/NNNN.png``,
    ``depth/NNNN.png`` (coloured), ``depth/NNNN.npy`` (z-depth, source units), ``acc/NNNN.png``
    (opacity, 0-255), ``rgb.mp4``, ``depth.mp4`` (H.264) and ``rgb.html``, ``depth.html`` (each a page
    playing its MP4, titled ``title``). Returns timings and the depth range used for the colours."""
    f0 = scene.frames[0]
    rgbs, depths, accs, secs = [], [], [], []
    for pose in tqdm(poses, desc="path", mininterval=5.0):
        t0 = time.perf_counter()
        r = render_camera(fld, f0.K, pose, f0.width, f0.height, near, far, boxes)
        secs.append(time.perf_counter() - t0)
        rgbs.append(np.round(r["rgb"] * 255).astype(np.uint8))
        accs.append(np.round(np.clip(r["acc"], 0.0, 1.0) * 255).astype(np.uint8))
        depths.append(np.where(r["acc"] > 0.5, r["depth"] / np.maximum(r["acc"], 1e-6), 0.0))  # normalized
    regions = box_regions(boxes, poses, f0.K, f0.width, f0.height) if boxes else None
    consistency = path_consistency(rgbs, depths, poses, f0.K, regions)
    depths = [d / scene.scale for d in depths]  # source units from here on
    if depth_range is None:
        valid = np.concatenate([d[d > 0] for d in depths]) if any((d > 0).any() for d in depths) else np.ones(1)
        depth_range = (float(np.percentile(valid, 2)), float(np.percentile(valid, 98)))
    with atomic_dir(out_dir) as tmp:
        (tmp / "rgb").mkdir()
        (tmp / "depth").mkdir()
        (tmp / "acc").mkdir()
        dcol = []
        for k, (rgb, d, a) in enumerate(zip(rgbs, depths, accs, strict=True)):
            Image.fromarray(rgb).save(tmp / "rgb" / f"{k:04d}.png")
            Image.fromarray(a).save(tmp / "acc" / f"{k:04d}.png")
            np.save(tmp / "depth" / f"{k:04d}.npy", d.astype(np.float32))
            dcol.append(depth_colormap(d, *depth_range))
            Image.fromarray(dcol[-1]).save(tmp / "depth" / f"{k:04d}.png")
        for name, frames in (("rgb", rgbs), ("depth", dcol)):
            write_mp4(tmp / f"{name}.mp4", frames, fps)
            write_player(tmp / f"{name}.html", tmp / f"{name}.mp4", f"{title}: {name}, {len(poses)} frames at {fps} fps")
    return {"frames": len(poses), "seconds_per_frame": float(np.mean(secs)), "depth_range": list(depth_range),
            "fps": fps, "size": [f0.width, f0.height], "consistency": consistency}


def novel_path(scene_dir: str | Path, checkpoint: str | Path, out_dir: str | Path, report_json: str | Path,
               frames: int, smooth: float, fps: int, threads: int | None = None, title: str | None = None) -> dict:
    """The ``render_path`` step: the capture's trajectory smoothed into ``frames`` novel poses and
    rendered from the field in ``checkpoint`` (skipping its skip boxes, if it was trained with them)
    into ``out_dir``; the report (timings, consistency, poses) goes to ``report_json``. ``title``
    names the videos' pages (default: the novel path and ``out_dir``'s name)."""
    scene = Scene(scene_dir)
    fld, extra = load_checkpoint(checkpoint, threads=threads)
    near, far = checkpoint_bounds(extra)
    boxes = [Box.from_dict(b) for b in extra.get("skip_boxes") or []] or None
    poses = smooth_path(np.stack([f.c2w for f in scene.frames]), frames, smooth)
    title = title or "novel path, " + Path(out_dir).name.replace("_", " ")
    report = render_path(fld, scene, poses, out_dir, near, far, boxes, fps=fps, title=title)
    write_json(report_json, {**report, "checkpoint": str(checkpoint), "skip_boxes": bool(boxes),
                             "poses": poses.tolist()})
    return report
