"""Simulate a capture: render every frame of a scene spec and write the capture and its ground truth.

Layout written by :func:`simulate` (frame names are ``frame-%06d``):

``capture/`` (an "RGB-D frame folder", the format the project's importer reads)
    ``intrinsics.json``      width, height, fx, fy, cx, cy, depth_scale (m per unit), depth_shift = 0,
                             and k1 k2 p1 p2 k3 with the lens_distortion effect
    ``frame-*.color.png``    8-bit RGB
    ``frame-*.depth.png``    uint16 z-depth, metres = value * depth_scale, 0 = no depth
    ``frame-*.pose.txt``     4x4 camera-to-world (OpenCV axes), '%.17g'; noisy with pose_noise; the
                             depth camera's with colour_offset (the images are the colour camera's)
    ``frame-*.mask.png``     uint8 0/255, union of all objects
    ``frame-*.segm.png``     uint8 labels: 0 background, k = k-th object (1-based, spec order)
    ``objects.json``         [{"id": k, "name": ...}]

``gt/``
    ``cameras.json``         true poses and intrinsics per frame
    ``depth/frame-*.npy``    float32 clean z-depth (m) at the frame's time, 0 where a ray hits nothing
    ``masks/<obj>/frame-*.png``      0/255 object pixels (at the frame time or in any shutter sample)
    ``removed/<obj>/frame-*.png``    RGB of the same frame without that object (and its shadow)
    ``removed_all/frame-*.png``      RGB without any object
    ``shadow_masks/<obj>/frame-*.png``  0/255 pixels outside the mask whose shading the object's
                             shadow changes (only with the shadows effect)
    ``nsa/<obj>.png``        never-seen-area raster (0/255) on the plane grid given in scene.json
    ``scene.json``           spec echo, plane, object boxes, NSA, exposure factors, counters, timing

The removed images go through the same camera as the capture colour (blur, distortion, exposure), so
outside the object's mask and shadow mask they equal the capture colour exactly.

With ``free_sweep`` (a removal benchmark laid out as SPIn-NeRF's) a second camera path is rendered
WITHOUT the objects: its frames ``a-free-%06d`` (sorted before the ``frame-`` ones, so ``holdout:
{first: N}`` holds them out) go into ``capture/`` with colour, depth and pose but no mask, their
masks of where the objects stood into ``capture/test_label/a-free-*.png`` (``label_pad_px`` rows
taller than the image, as SPIn-NeRF's are), and into ``gt/`` like every frame: their colour is
their own ``removed_all`` and ``removed/<obj>``, their depth the object-free scene's, their
``masks/<obj>`` where each object stood; ``gt/cameras.json`` lists them first. The never-seen
area is the capture frames' alone.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from nerase.io import atomic_dir, write_json
from nerase.sim.camera import Intrinsics, OrbitPath
from nerase.sim.effects import (
    depth_camera_pose,
    exposure_factors,
    noisy_depth,
    perturb_pose,
    purpose_rng,
    shutter_offsets,
)
from nerase.sim.frame import FrameRender, FrameRenderer
from nerase.sim.nsa import true_never_seen_area
from nerase.sim.scene import BACKGROUND, SUPPORT, SimScene, build_scene
from nerase.sim.shading import Shader, to_srgb8

log = logging.getLogger("nerase.sim")

#: Below this maximum depth (m) of the object-free scene over all frames, the depth PNGs use
#: 0.1 mm units, else 1 mm.
FINE_DEPTH_LIMIT = 6.5


def frame_name(i: int) -> str:
    return f"frame-{i:06d}"


def free_name(i: int) -> str:
    """The name of the ``i``-th object-free view of a ``free_sweep`` (sorted before every frame)."""
    return f"a-free-{i:06d}"


def _png(path: Path, img: np.ndarray) -> None:
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"{path}: could not write image")


def _mask(b: np.ndarray) -> np.ndarray:
    return np.where(b, 255, 0).astype(np.uint8)


def write_pose(path: Path, c2w: np.ndarray) -> None:
    """A 4x4 pose as whitespace-separated text with full float64 precision."""
    np.savetxt(path, c2w, fmt="%.17g")


def look_at_center(spec: dict, scene: SimScene) -> np.ndarray:
    if spec["path"]["look_at"] is not None:
        return np.asarray(spec["path"]["look_at"], float)
    return np.mean([o.center for o in scene.objects], axis=0)


def _plane_json(scene: SimScene) -> dict:
    n = scene.frame.rot[:, 2]
    o = scene.frame.origin
    return {
        "normal": n,
        "offset": -float(n @ o),
        "origin": o,
        "u_axis": scene.frame.rot[:, 0],
        "v_axis": scene.frame.rot[:, 1],
        "support_half_size": scene.support_half,
        "equation": "normal . x + offset = 0 (world)",
    }


def _objects_json(scene: SimScene) -> list[dict]:
    out = []
    for k, obj in enumerate(scene.objects):
        axes = (scene.frame.rot @ obj.rot).T  # rows: world unit axes; the third is the plane normal
        out.append(
            {
                "id": k + 1,
                "name": obj.name,
                "shape": obj.shape,
                "box": {"center": scene.frame.point(obj.center), "axes": axes, "half_extents": obj.half},
                "footprint_area": obj.footprint_area,
            }
        )
    return out


def _nsa_json(scene: SimScene, k: int, res) -> dict:
    to_world = lambda xy: scene.frame.point(np.concatenate([xy, np.zeros((len(xy), 1))], axis=1))  # noqa: E731
    return {
        "name": scene.objects[k].name,
        "area_m2": res.area,
        "polygons_world": [to_world(p) for p in res.outers],
        "holes_world": [to_world(p) for p in res.holes],
        "truncated": res.truncated,
        "raster": f"nsa/{scene.objects[k].name}.png",
        "grid": {
            "origin": to_world(res.origin[None, :])[0],
            "u_axis": scene.frame.rot[:, 0],
            "v_axis": scene.frame.rot[:, 1],
            "cell_size": res.cell_size,
            "shape": list(res.raster.shape),
            "note": "cell (row r, col c) centre = origin + (c * u_axis + r * v_axis) * cell_size",
        },
    }


def _depth_units(depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """A capture depth map (m) as the uint16 PNG units of ``depth_scale`` (0: none, or out of range)."""
    q = np.round(depth / depth_scale)
    return np.where((q > 0) & (q <= 65535), q, 0).astype(np.uint16)


def _write_frame(i, fr: FrameRender, cap: Path, gt: Path, names, gain, depth_cap, depth_scale, pose_written, shadows):
    name = frame_name(i)
    _png(cap / f"{name}.color.png", to_srgb8(fr.color * gain))
    _png(cap / f"{name}.depth.png", _depth_units(depth_cap, depth_scale))
    write_pose(cap / f"{name}.pose.txt", pose_written)
    _png(cap / f"{name}.mask.png", _mask(fr.masks.any(axis=0)))
    _png(cap / f"{name}.segm.png", fr.segm)
    np.save(gt / "depth" / f"{name}.npy", fr.depth.astype(np.float32))
    for k, obj in enumerate(names):
        _png(gt / "masks" / obj / f"{name}.png", _mask(fr.masks[k]))
        _png(gt / "removed" / obj / f"{name}.png", to_srgb8(fr.removed[k] * gain))
        if shadows:
            _png(gt / "shadow_masks" / obj / f"{name}.png", _mask(fr.shadow[k]))
    _png(gt / "removed_all" / f"{name}.png", to_srgb8(fr.removed_all * gain))


@dataclass
class _Capture:
    """Everything the frames of one simulation share (see :func:`_prepare`)."""

    scene: SimScene
    intr: Intrinsics
    shader: Shader
    renderer: FrameRenderer
    path: OrbitPath
    offsets: np.ndarray  # shutter sample times relative to each frame's
    poses_local: list[np.ndarray]  # true camera-to-support-frame poses
    poses_world: list[np.ndarray]  # true camera-to-world poses
    depth_scale: float  # metres per unit of the capture's depth PNGs
    gains: np.ndarray  # exposure factor per frame
    names: list[str]  # object names
    free_path: OrbitPath | None = None  # the free sweep's cameras (object-free views), if any
    free_local: list[np.ndarray] | None = None
    free_world: list[np.ndarray] | None = None
    free_gains: np.ndarray | None = None


def _prepare(spec: dict) -> _Capture:
    """The scene, camera, shading and path of ``spec``, the true poses of every frame, the depth
    PNG units (fine when the object-free scene is shallow) and the exposure factors."""
    scene = build_scene(spec)
    intr = Intrinsics.from_spec(spec)
    effects = spec["effects"]
    shader = Shader(spec["light"], effects)
    renderer = FrameRenderer(scene, intr, shader)
    n_frames, seed = spec["frames"], spec["seed"]
    path = OrbitPath(spec["path"], n_frames, look_at_center(spec, scene), seed)
    offsets = shutter_offsets(effects)
    poses_local = [path.pose(float(i)) for i in range(n_frames)]
    poses_world = [scene.frame.pose(p) for p in poses_local]
    free = spec.get("free_sweep")
    free_path = free_local = free_world = free_gains = None
    if free:
        # the same look-at point as the capture's, its path with the sweep's own changes, its own jitter
        free_path = OrbitPath({**spec["path"], **free.get("path", {})}, free["frames"], look_at_center(spec, scene),
                              seed + 7919)
        free_local = [free_path.pose(float(i)) for i in range(free["frames"])]
        free_world = [scene.frame.pose(p) for p in free_local]
        free_gains = exposure_factors(free["frames"], effects.get("exposure"), purpose_rng(seed, "exposure_free"))
    # the farthest depth of the object-free scene (objects only bring depths closer)
    max_depth = max(renderer.max_depth(p, [BACKGROUND, SUPPORT]) for p in poses_local + (free_local or []))
    depth_scale = 1e-4 if max_depth < FINE_DEPTH_LIMIT else 1e-3
    gains = exposure_factors(n_frames, effects.get("exposure"), purpose_rng(seed, "exposure"))
    names = [o.name for o in scene.objects]
    return _Capture(scene, intr, shader, renderer, path, offsets, poses_local, poses_world, depth_scale, gains, names,
                    free_path, free_local, free_world, free_gains)


def _make_folders(cap: Path, gt: Path, c: _Capture) -> None:
    """The ground-truth sub-folders, ``intrinsics.json`` and ``objects.json``."""
    for sub in ["depth", "removed_all", "nsa"] + [f"{d}/{o}" for d in ("masks", "removed") for o in c.names]:
        (gt / sub).mkdir(parents=True, exist_ok=True)
    if c.shader.shadows:
        for o in c.names:
            (gt / "shadow_masks" / o).mkdir(parents=True, exist_ok=True)
    if c.free_path is not None:
        (cap / "test_label").mkdir()
    write_json(cap / "intrinsics.json", {**c.intr.to_json(), "depth_scale": c.depth_scale, "depth_shift": 0})
    write_json(cap / "objects.json", [{"id": k + 1, "name": n} for k, n in enumerate(c.names)])


def _given_pose(c2w: np.ndarray, effects: dict) -> np.ndarray:
    """The pose written for a photo taken at ``c2w``: the depth camera's under ``colour_offset``
    (the photo and its registered depth are the colour camera's), else ``c2w`` itself."""
    return depth_camera_pose(c2w, effects["colour_offset"]) if "colour_offset" in effects else c2w


def _render_frames(spec: dict, c: _Capture, cap: Path, gt: Path, progress: bool) -> tuple[float, float]:
    """Render and write every frame (noisy depth and pose when those effects are on); return the
    seconds spent rendering and writing."""
    effects, n_frames, seed = spec["effects"], spec["frames"], spec["seed"]
    t_render = t_write = 0.0
    frames = tqdm(range(n_frames), desc=f"simulate {spec['name']}", unit="frame", disable=not progress)
    for i in frames:
        t0 = time.perf_counter()
        samples = [c.path.pose(i + float(o)) for o in c.offsets]
        gens = [purpose_rng(seed, "shadows", i, j) for j in range(len(samples))] if c.shader.softness > 0 else None
        fr = c.renderer.render(samples, c.poses_local[i], gens)
        depth_cap = fr.depth
        if "depth_noise" in effects:
            depth_cap = noisy_depth(fr.depth, effects["depth_noise"], purpose_rng(seed, "depth_noise", i))
        pose_written = _given_pose(c.poses_world[i], effects)
        if "pose_noise" in effects:
            pose_written = perturb_pose(pose_written, effects["pose_noise"], purpose_rng(seed, "pose_noise", i))
        t1 = time.perf_counter()
        _write_frame(i, fr, cap, gt, c.names, c.gains[i], depth_cap, c.depth_scale, pose_written, c.shader.shadows)
        t_render += t1 - t0
        t_write += time.perf_counter() - t1
        if (i + 1) % max(1, n_frames // 10) == 0 or i + 1 == n_frames:
            log.info("simulate %s: frame %d/%d", spec["name"], i + 1, n_frames)
    return t_render, t_write


def _render_free(spec: dict, c: _Capture, cap: Path, gt: Path) -> float:
    """Render and write the free sweep's object-free views (see the module's docstring); return
    the seconds spent."""
    t0 = time.perf_counter()
    effects, seed, free = spec["effects"], spec["seed"], spec["free_sweep"]
    pad = free.get("label_pad_px", 0)
    n = free["frames"]
    for i in range(n):
        samples = [c.free_path.pose(i + float(o)) for o in c.offsets]
        gens = [purpose_rng(seed, "shadows_free", i, j) for j in range(len(samples))] if c.shader.softness > 0 else None
        fr = c.renderer.render(samples, c.free_local[i], gens)
        depth, _ = c.renderer.depth(c.free_local[i], [BACKGROUND, SUPPORT])
        depth_cap = depth
        if "depth_noise" in effects:
            depth_cap = noisy_depth(depth, effects["depth_noise"], purpose_rng(seed, "depth_noise_free", i))
        pose_written = _given_pose(c.free_world[i], effects)
        if "pose_noise" in effects:
            pose_written = perturb_pose(pose_written, effects["pose_noise"], purpose_rng(seed, "pose_noise_free", i))
        name = free_name(i)
        rgb = to_srgb8(fr.removed_all * c.free_gains[i])
        _png(cap / f"{name}.color.png", rgb)
        _png(cap / f"{name}.depth.png", _depth_units(depth_cap, c.depth_scale))
        write_pose(cap / f"{name}.pose.txt", pose_written)
        union = _mask(fr.masks.any(axis=0))
        h, w = union.shape
        _png(cap / "test_label" / f"{name}.png", cv2.resize(union, (w, h + pad), interpolation=cv2.INTER_NEAREST))
        np.save(gt / "depth" / f"{name}.npy", depth.astype(np.float32))
        for k, obj in enumerate(c.names):
            _png(gt / "masks" / obj / f"{name}.png", _mask(fr.masks[k]))
            _png(gt / "removed" / obj / f"{name}.png", rgb)
            if c.shader.shadows:
                _png(gt / "shadow_masks" / obj / f"{name}.png", _mask(np.zeros_like(fr.masks[k])))
        _png(gt / "removed_all" / f"{name}.png", rgb)
    log.info("simulate %s: %d object-free views of the free sweep", spec["name"], n)
    return time.perf_counter() - t0


def _write_nsa(spec: dict, c: _Capture, gt: Path) -> list[dict]:
    """Each object's true never-seen area: its raster ``nsa/<obj>.png``; returns the JSON records."""
    nsa = []
    for k, obj in enumerate(c.names):
        res = true_never_seen_area(c.scene, c.intr, c.poses_local, k, spec["nsa"]["cell_size"], spec["nsa"]["margin"])
        _png(gt / "nsa" / f"{obj}.png", _mask(res.raster))
        nsa.append(_nsa_json(c.scene, k, res))
    return nsa


def _scene_json(spec: dict, c: _Capture, nsa: list[dict], timing: dict) -> dict:
    return {
        "spec": spec,
        "world_from_support": c.scene.frame.matrix,
        "plane": _plane_json(c.scene),
        "objects": _objects_json(c.scene),
        "nsa": nsa,
        "depth": {
            "capture_depth_scale": c.depth_scale,
            "gt_no_hit_value": 0.0,
            "kind": "z-depth along camera z (m)",
        },
        "exposure_factors": c.gains,
        "timing": timing,
    }


def simulate(spec: dict, capture_dir: str | Path, gt_dir: str | Path, progress: bool = True) -> dict:
    """Render ``spec`` (validated, see :func:`nerase.sim.spec.load_spec`) into ``capture_dir`` and ``gt_dir``.

    Both folders are written atomically. Returns the timing / counter dict also stored in
    ``gt/scene.json``: seconds per stage and ``counters`` (primary_rays, shadow_rays, shutter_samples).
    """
    t_start = time.perf_counter()
    timing: dict = {}
    c = _prepare(spec)
    timing["setup_s"] = time.perf_counter() - t_start

    capture_dir, gt_dir = Path(capture_dir), Path(gt_dir)
    with atomic_dir(capture_dir) as cap, atomic_dir(gt_dir) as gt:
        _make_folders(cap, gt, c)
        timing["render_s"], timing["write_s"] = _render_frames(spec, c, cap, gt, progress)
        if c.free_path is not None:
            timing["free_sweep_s"] = _render_free(spec, c, cap, gt)
        t0 = time.perf_counter()
        nsa = _write_nsa(spec, c, gt)
        timing["nsa_s"] = time.perf_counter() - t0
        cams = [{"name": frame_name(i), "c2w": c.poses_world[i], **c.intr.to_json()} for i in range(spec["frames"])]
        if c.free_path is not None:
            cams = [{"name": free_name(i), "c2w": p, **c.intr.to_json()} for i, p in enumerate(c.free_world)] + cams
        write_json(gt / "cameras.json", {"frames": cams})
        timing["total_s"] = time.perf_counter() - t_start
        timing["counters"] = dict(c.renderer.counters)
        write_json(gt / "scene.json", _scene_json(spec, c, nsa, timing))
    log.info(
        "simulate %s: %d frames in %.2f s (render %.2f, write %.2f, nsa %.2f)",
        spec["name"],
        spec["frames"],
        timing["total_s"],
        timing["render_s"],
        timing["write_s"],
        timing["nsa_s"],
    )
    return timing


def render_views(spec: dict, poses_world: list[np.ndarray]) -> list[dict[str, np.ndarray]]:
    """The truth of ``spec`` seen from arbitrary camera-to-world poses (OpenCV axes, the capture's
    intrinsics and camera effects, exposure 1, no shutter motion): per pose ``rgb`` (8-bit, as the
    capture's colour PNGs) and ``depth`` (z-depth in metres, 0 where nothing is hit). At a capture
    frame's own pose this is that frame's colour when the spec has no exposure, motion or noise
    effects; elsewhere it scores a field's novel views (e.g. walked cameras) against the truth."""
    c = _prepare(spec)
    to_local = np.linalg.inv(np.asarray(c.scene.frame.matrix, np.float64))
    out = []
    for pose in poses_world:
        local = to_local @ np.asarray(pose, np.float64)
        fr = c.renderer.render([local], local)
        out.append({"rgb": to_srgb8(fr.color), "depth": fr.depth.astype(np.float32),
                    "masks": {name: fr.masks[k] for k, name in enumerate(c.names)}})
    return out
