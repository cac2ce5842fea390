"""The training loop of the voxel field on a normalized scene (:func:`train`): batches of training
rays (:mod:`nerase.field.ray_bank`), the colour loss, the depth loss where ``depth_supervision``
lets depth in (``auto``: the capture's own sensor depth only; ``on``: estimated depth too, weighted
by its confidence; ``off``: none), mip-NeRF 360's distortion loss (``distortion_weight``), Adam
with the rates decayed by the steps to ``lr_final_ratio`` (over ``lr_decay_steps``, then held
while the time budget lasts), the occupancy grid, pruning
(``prune_weight``) and the resolution schedule, in the grid frame that ``content`` chooses
(:mod:`nerase.field.content`), and the checkpoints. With ``pose_refinement`` a small SE(3)
correction per training image is learned from the kernels' ray gradients (:mod:`nerase.field.poses`;
``auto``: on where COLMAP made the poses, the colmap and llff formats); the held-out views are
rendered from their own poses, the stage-one renders of the training views use the corrected ones.
With ``rig_offset`` the colour camera's offset from the given poses, one rigid transform and focal
scale for every frame, is learned the same way (:mod:`nerase.field.rig`), before the per-image
corrections; every view, held out too, is rendered through it.
Every ``eval_every_s`` training seconds (or at ``eval_at_s``) the held-out views are scored into
the accuracy-versus-time log (:mod:`nerase.field.evaluate`). The options: :mod:`nerase.field.config`;
the device and kernels: :mod:`nerase.field.device`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from nerase.camera import axis_spread_deg, faces_forward, in_image, project_points
from nerase.field.appearance import AppearanceCodes
from nerase.field.config import TrainConfig, fits_rig, refines_poses, scene_background, supervises
from nerase.field.content import content_cube, depth_points, field_points
from nerase.field.device import field_on_device, make_field
from nerase.field.evaluate import EvalClock, evaluate, write_curve
from nerase.field.grid import AdamConfig, FieldSpec, VoxelField, save_checkpoint
from nerase.field.losses import depth_huber_loss, rgb_loss
from nerase.field.poses import PoseCorrections
from nerase.field.ray_bank import RayBank
from nerase.field.rig import RigOffset
from nerase.field.torch_field import TorchVoxelField
from nerase.io import InputError
from nerase.rays import Box, skip_box_near
from nerase.scene import Scene

log = logging.getLogger("nerase.field")


def check_cameras_see_content(scene: Scene, indices: list[int]) -> None:
    """Raise when no training camera sees any part of the normalized scene box [-1, 1]^3."""
    g = np.linspace(-1.0, 1.0, 9)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    for i in indices:
        f = scene.frames[i]
        uv, z = project_points(pts, f.K, f.c2w)
        if np.any((z > 1e-6) & in_image(uv, f.width, f.height)):
            return
    raise InputError(f"{scene.root}: no training camera sees any part of the scene box; check the poses")


def lr_scale(cfg: TrainConfig, step: int) -> float:
    """The learning rates' factor at ``step``: exponential from 1 to ``lr_final_ratio`` over
    ``min(lr_decay_steps, max_steps)`` steps, then held (a run cut by its time budget before
    then ends at a higher rate; one with time left trains on at the final one)."""
    span = max(min(cfg.lr_decay_steps, cfg.max_steps), 1)
    return cfg.lr_final_ratio ** min(step / span, 1.0)


def _resolution_at(schedule: list[list[int]], step: int) -> int:
    res = schedule[0][1]
    for s, r in schedule:
        if step >= s:
            res = r
    return res


@dataclass
class _Setup:
    """What one training run works with (see :func:`_prepare`)."""

    train_idx: list[int]
    eval_idx: list[int]
    bank: RayBank
    use_depth: bool
    fld: VoxelField | TorchVoxelField  # its spec changes as the grid grows: read fld.spec
    adam: AdamConfig
    codes: AppearanceCodes | None
    ray_near: np.ndarray | None  # per training ray, past the skip boxes; None without boxes
    #: the grid's frame: {"source": depth / field / off, "center", "half"}; ``refit_pending`` while
    #: the coarse field is still to place it
    content: dict = field(default_factory=dict)
    refit_pending: bool = False
    since_weights: int = 0  # training steps whose sample weights the field holds for pruning
    pruned: int = 0
    poses: PoseCorrections | None = None
    #: the capture's own rays (``bank`` is this plus the hook's synthetic views, when it gives any)
    base_bank: RayBank | None = None
    skip_boxes: list | None = None
    #: per synthetic view (the hook's key), its rays and target colours
    views: dict = field(default_factory=dict)
    #: how the training cameras face: {"axis_spread_deg", "faces_forward"} (nerase.camera)
    cameras: dict = field(default_factory=dict)
    #: the colour camera's offset shared by every frame (nerase.field.rig), None when off
    rig: RigOffset | None = None


def _prepare(scene: Scene, cfg: TrainConfig, skip_boxes: list | None, init=None) -> _Setup:
    """Check the scene, gather its training rays and create the field (or take ``init``, a trained
    field training continues from), its optimiser settings and the appearance codes."""
    train_idx = scene.indices("train")
    eval_idx = scene.indices("eval")[: cfg.eval_max_views]
    if not train_idx:
        raise InputError(f"{scene.root}: the scene has no training frames")
    check_cameras_see_content(scene, train_idx)
    bank = RayBank.from_scene(scene, train_idx, exclude_mask=cfg.exclude_mask)
    c2ws = [scene.frames[i].c2w for i in train_idx]
    spread = axis_spread_deg(c2ws)
    cameras = {"axis_spread_deg": spread, "faces_forward": faces_forward(c2ws)}
    use_depth = supervises(cfg.depth_supervision, scene.depth_origin) and bank.depth is not None and cfg.depth_weight > 0
    spec = FieldSpec(
        resolution=cfg.resolution_schedule[0][1],
        sh_degree=cfg.sh_degree,
        density_shift=cfg.density_shift,
        step_ratio=cfg.step_ratio,
        tau_min=cfg.occupancy_tau,
        background=scene_background(scene, cfg.background),
    )
    if init is None:
        content, refit = _content_frame(scene, cfg, bank, spec)
        fld = make_field(spec, cfg)
    else:
        fld, refit = field_on_device(init, cfg), False
        content = {"source": "initial field", "center": list(map(float, fld.spec.center)), "half": float(fld.spec.half)}
        if _resolution_at(cfg.resolution_schedule, 0) != fld.n:
            raise ValueError(f"training continues from a {fld.n}^3 field but the resolution schedule starts at "
                             f"{_resolution_at(cfg.resolution_schedule, 0)}^3")
    log.info("field backend %s", type(fld).__name__)
    adam = AdamConfig(lr_density=cfg.lr_density, lr_color=cfg.lr_color, tv_density=cfg.tv_density, tv_color=cfg.tv_color)
    codes = AppearanceCodes(len(scene), lr=cfg.appearance_lr) if cfg.appearance else None
    ray_near = None
    if skip_boxes:
        ray_near = skip_box_near(cfg.near, cfg.far, bank.origins, bank.dirs, skip_boxes)
        log.info("skip rendering: %d of %d training rays start past the box", int(np.sum(ray_near > cfg.near)), len(bank))
    log.info(
        "training on %d rays from %d frames (%d held out), cameras %s (axes within %.1f deg of their mean), "
        "depth supervision %s, background %s",
        len(bank), len(train_idx), len(eval_idx), "facing forward" if cameras["faces_forward"] else "around the scene",
        spread, _supervision_note(use_depth, bank, cfg, scene.depth_origin), spec.background,
    )
    poses = PoseCorrections(len(scene), train_idx, lr=cfg.pose_lr) if refines_poses(cfg.pose_refinement, scene.meta.get("format")) else None
    if poses is not None:
        log.info("pose refinement on (scene format %s): per-image corrections from step %d, rate %g",
                 scene.meta.get("format"), cfg.pose_start, cfg.pose_lr)
    rig = None
    if fits_rig(cfg.rig_offset, scene.depth_origin if bank.depth is not None else None):
        rig = RigOffset(np.stack([f.c2w[:3, :3] for f in scene.frames]), lr=cfg.rig_lr)
        log.info("colour camera offset on (%s depth): one rigid offset and focal scale for every frame from "
                 "step %d, rate %g", scene.depth_origin, cfg.pose_start, cfg.rig_lr)
    return _Setup(train_idx, eval_idx, bank, use_depth, fld, adam, codes, ray_near, content, refit, poses=poses,
                  base_bank=bank, skip_boxes=skip_boxes, cameras=cameras, rig=rig)


def _place_views(run: _Setup, cfg: TrainConfig, views: dict) -> None:
    """Put the hook's synthetic views (key -> ``(origins, dirs, rgb)`` or ``(origins, dirs, rgb,
    weight)``, :meth:`RayBank.with_views`; a key again replaces that view's rays and targets, a key
    mapped to None removes it) into the training rays."""
    if run.codes is not None or run.poses is not None or run.rig is not None:
        raise ValueError("synthetic training views have no photo of their own: they cannot train with "
                         "appearance codes, pose refinement or the colour camera's offset")
    for key, view in views.items():
        if view is None:
            run.views.pop(key, None)
        else:
            run.views[key] = view
    run.bank = run.base_bank.with_views([run.views[k] for k in sorted(run.views)])
    if run.skip_boxes:
        run.ray_near = skip_box_near(cfg.near, cfg.far, run.bank.origins, run.bank.dirs, run.skip_boxes)


def _content_frame(scene: Scene, cfg: TrainConfig, bank: RayBank, spec: FieldSpec) -> tuple[dict, bool]:
    """Place the grid's frame from the depth now (``spec`` updated), or mark it for the coarse
    field (``refit`` True). Returns the frame's record and ``refit``."""
    choice = cfg.content
    if choice == "auto":
        choice = "depth" if bank.depth is not None else "field"
    if choice == "depth":
        if bank.depth is None:
            raise InputError(f"{scene.root}: field content 'depth' needs depth on every training frame")
        cube = content_cube(depth_points(bank.origins, bank.dirs, bank.depth, np.random.default_rng(cfg.seed)))
        if cube is None:
            raise InputError(f"{scene.root}: field content 'depth': too few pixels with depth to place the grid")
        spec.center, spec.half = [float(x) for x in cube[0]], cube[1]
        log.info("grid frame from the %s depth: centre %s, half edge %.3f", scene.depth_origin,
                 np.round(cube[0], 3).tolist(), cube[1])
        return {"source": f"{scene.depth_origin} depth", "center": spec.center, "half": spec.half}, False
    if choice == "field" and len(cfg.resolution_schedule) < 2:
        raise InputError("field content 'field' places the grid at the resolution schedule's second step; "
                         "the schedule has one")
    if choice == "field":
        return {"source": "coarse field"}, True
    return {"source": "off", "center": [0.0, 0.0, 0.0], "half": 1.0}, False


def _place_from_field(run: _Setup, cfg: TrainConfig, rng: np.random.Generator, resolution: int) -> None:
    """Refit the grid to where the coarse field's training rays end (or keep it, with few)."""
    fld, bank = run.fld, run.bank
    cube = content_cube(field_points(fld, bank.origins, bank.dirs, cfg.near, cfg.far, rng))
    run.refit_pending = False
    if cube is None:
        log.warning("grid frame: too few opaque rays in the coarse field; the normalization's cube is kept")
        run.content.update(center=[0.0, 0.0, 0.0], half=1.0, kept=True)
        fld.upsample(resolution)
        return
    fld.refit(resolution, cube[0], cube[1])
    run.content.update(center=[float(x) for x in cube[0]], half=cube[1])
    log.info("grid frame from the coarse field: centre %s, half edge %.3f", np.round(cube[0], 3).tolist(), cube[1])


def _supervision_note(use_depth: bool, bank: RayBank, cfg: TrainConfig, origin: str) -> str:
    if use_depth:
        return f"on ({origin} depth{', confidence-weighted' if bank.confidence is not None else ''})"
    if bank.depth is None:
        return "off (no depth)"
    return f"off ({origin} depth, depth_supervision {cfg.depth_supervision}, depth_weight {cfg.depth_weight})"


def _non_finite_loss(step: int, loss: float, fwd: dict, diff: np.ndarray, fld, last_good: str | None) -> FloatingPointError:
    """The error for a NaN/inf training loss: how many colours are bad, whether the field is, and
    the last good checkpoint when there is one."""
    bad = int(np.sum(~np.isfinite(fwd["rgb"]).all(axis=1)))
    params_ok = bool(np.isfinite(fld.params).all())
    cause = f"{bad} of {len(diff)} rendered colours are NaN/inf; field parameters {'finite' if params_ok else 'contain NaN/inf'}"
    kept = f"; last good checkpoint: {last_good}" if last_good and Path(last_good).exists() else ""
    return FloatingPointError(f"step {step}: training loss is {loss} ({cause}){kept}")


def _rig(run: _Setup) -> dict | None:
    return None if run.rig is None else run.rig.as_dict()


def _train_step(run: _Setup, cfg: TrainConfig, rng: np.random.Generator, near: np.ndarray, far: np.ndarray,
                step: int, last_good: str | None) -> tuple[float, np.ndarray, dict]:
    """One optimisation step on a random batch of rays (resolution schedule, ray starts jittered or
    past the skip boxes, losses, backward, Adam); returns (loss, colour residual, forward pass).
    ``near``: the batch's ray starts when neither jitter nor skip boxes change them."""
    fld, bank = run.fld, run.bank
    res = _resolution_at(cfg.resolution_schedule, step)
    if res != fld.n:
        if run.refit_pending:
            _place_from_field(run, cfg, rng, res)
        else:
            fld.upsample(res)
        run.since_weights = 0
    idx = rng.integers(0, len(bank), cfg.batch_rays)
    o, d, gt = bank.origins[idx], bank.dirs[idx], bank.rgb[idx]
    refine = (run.poses is not None or run.rig is not None) and step >= cfg.pose_start
    rig_cache = None
    if run.rig is not None:  # the colour camera first (in the given camera's axes), then each image's own
        o, d, rig_cache = run.rig.apply(o, d, bank.image[idx])
    if run.poses is not None:
        o, d = run.poses.apply(o, d, bank.image[idx])
    base = cfg.near if run.ray_near is None else run.ray_near[idx]
    if cfg.jitter:
        # every ray of a fixed-step march from one camera samples the same distances, so the field
        # can hide density between them (rings of depth around each camera); a random start per
        # ray and step samples every distance
        near = (base + rng.random(cfg.batch_rays) * fld.spec.step_length).astype(np.float32)
    elif run.ray_near is not None:
        near = base.astype(np.float32)
    distort = cfg.distortion_weight > 0
    fwd = fld.render_for_training(o, d, near, far, ray_grad=refine, distortion=distort)
    pred = run.codes.apply(fwd["rgb"], bank.image[idx]) if run.codes else fwd["rgb"]
    loss, diff, g_rgb = rgb_loss(pred, gt, None if bank.weight is None else bank.weight[idx])
    g_dist = None
    if distort:
        loss += cfg.distortion_weight * float(np.mean(fwd["distortion"]))
        g_dist = np.full(cfg.batch_rays, cfg.distortion_weight / cfg.batch_rays, np.float32)
    if not math.isfinite(loss):
        raise _non_finite_loss(step, loss, fwd, diff, fld, last_good)
    if run.codes:
        g_rgb = run.codes.backward(fwd["rgb"], bank.image[idx], g_rgb)
    g_depth = np.zeros(cfg.batch_rays, np.float32)
    if run.use_depth:
        depth_loss, g_depth = depth_huber_loss(fwd["depth"], bank.depth[idx], cfg.depth_weight, cfg.depth_sigma,
                                               None if bank.confidence is None else bank.confidence[idx])
        loss += depth_loss
    ray_grad = fld.backward(o, d, near, far, fwd, g_rgb, g_depth, np.zeros(cfg.batch_rays, np.float32), ray_grad=refine,
                            grad_dist=g_dist)
    scale = lr_scale(cfg, step)
    fld.adam(run.adam, scale)
    if refine and run.rig is not None:
        g_d = ray_grad[:, 3:]
        if run.poses is not None:  # back through each image's turn: dL/dd_rig = R_w^T dL/dd'
            g_d = np.einsum("nji,nj->ni", run.poses.rotations(bank.image[idx]), g_d.astype(np.float64))
        run.rig.step(ray_grad[:, :3], g_d, rig_cache, scale)
    if refine and run.poses is not None:
        run.poses.step(ray_grad, d, bank.image[idx], scale)
    run.since_weights += 1
    return loss, diff, fwd


def train(
    scene: Scene,
    cfg: TrainConfig,
    checkpoint: str | Path | None = None,
    curve_csv: str | Path | None = None,
    progress: bool = True,
    skip_boxes: list | None = None,
    init=None,
    hook=None,
) -> tuple[VoxelField, dict]:
    """Train a field on the scene's train split; log held-out PSNR/SSIM against training time.

    ``skip_boxes`` (normalized :class:`~nerase.rays.Box` es): every training ray starts past them
    (NeRaser's stage two), so nothing is learned inside and the images supervise what lies behind.
    ``init``: a trained field to continue from (trained further in place; the schedule must start
    at its resolution). ``hook(field, step)``: called before every step and once after the last
    (``step`` = steps done); it may return synthetic views to train on, ``{key: (origins, dirs,
    rgb)}`` or ``{key: (origins, dirs, rgb, weight)}`` with its rays' colour loss weight (a known
    key replaces that view, a key mapped to None removes it), or None. Its seconds are reported as
    ``hook_time_s``, off the training clock.
    """
    run = _prepare(scene, cfg, skip_boxes, init)
    fld, eval_idx = run.fld, run.eval_idx
    rng = np.random.default_rng(cfg.seed)
    near = np.full(cfg.batch_rays, cfg.near, np.float32)
    far = np.full(cfg.batch_rays, cfg.far, np.float32)
    curve: list[dict] = []
    last_good = f"{checkpoint}.last_good" if checkpoint else None
    extra = {"train_config": asdict(cfg), "normalization": scene.meta["normalization"], "scene": scene.meta.get("scene")}
    if skip_boxes:
        extra["skip_boxes"] = [Box(*b).as_dict() for b in skip_boxes]
    train_time = 0.0
    first_step_s = 0.0  # the first step compiles the CPU kernels (seconds, once per fresh checkout)
    clock = EvalClock(cfg)
    samples = 0
    step = 0
    last_loss = float("nan")
    spp_last = 0.0
    hook_time = 0.0
    bar = tqdm(total=cfg.max_steps, desc="train", mininterval=5.0, disable=not progress)
    while step < cfg.max_steps and train_time < cfg.max_time_s:
        if hook is not None:
            t0 = time.perf_counter()
            views = hook(fld, step)
            if views:
                _place_views(run, cfg, views)
            hook_time += time.perf_counter() - t0
        t0 = time.perf_counter()
        loss, diff, fwd = _train_step(run, cfg, rng, near, far, step, last_good)
        step += 1
        if step >= cfg.occupancy_warmup and step % cfg.occupancy_every == 0:
            fld.update_occupancy()
        if cfg.prune_weight > 0 and step >= cfg.prune_start and run.since_weights >= cfg.prune_every:
            run.pruned += fld.prune(cfg.prune_weight)
            run.since_weights = 0
        dt = time.perf_counter() - t0
        if step == 1:  # not on the clock: a fresh checkout compiles the kernels here, a warm one does not
            first_step_s = dt
        else:
            train_time += dt
        if step > 1:  # the rates count what the clock counts
            samples += int(fwd["samples"].sum())
        last_loss = loss
        spp_last = float(fwd["samples"].mean())
        bar.update(1)
        if step % 50 == 0:
            bar.set_postfix(loss=f"{loss:.4f}", psnr=f"{-10 * math.log10(max(np.mean(diff**2), 1e-10)):.2f}",
                            res=fld.n, occ=f"{fld.occ.mean():.3f}", spp=f"{fwd['samples'].mean():.1f}")
        if eval_idx and train_time >= clock.next:
            curve.append({"step": step, "train_time_s": train_time, **evaluate(fld, scene, eval_idx, cfg, skip_boxes, _rig(run)), "loss": loss})
            log.info("eval at %.0f s (step %d): PSNR %.2f dB, SSIM %.3f", train_time, step, curve[-1]["psnr"], curve[-1]["ssim"])
            clock.advance()
            if curve_csv:
                write_curve(curve_csv, curve)
            if last_good and np.isfinite(fld.params).all():
                save_checkpoint(last_good, fld, {**extra, "step": step})
    bar.close()
    if hook is not None:
        t0 = time.perf_counter()
        hook(fld, step)
        hook_time += time.perf_counter() - t0
    if eval_idx and (not curve or curve[-1]["step"] != step):
        curve.append({"step": step, "train_time_s": train_time, **evaluate(fld, scene, eval_idx, cfg, skip_boxes, _rig(run)), "loss": last_loss})
    if curve_csv:
        write_curve(curve_csv, curve)
    report = {
        "steps": step,
        "train_time_s": train_time,
        "first_step_s": first_step_s,
        "hook_time_s": hook_time,
        "rays": len(run.base_bank),
        "synthetic_rays": len(run.bank) - len(run.base_bank),
        "samples_per_s": samples / max(train_time, 1e-9),  # shaded ray samples, forward + backward
        "rays_per_s": max(step - 1, 0) * cfg.batch_rays / max(train_time, 1e-9),
        "final_loss": last_loss,
        "resolution": fld.n,
        "occupancy": float(fld.occ.mean()),
        "grid_frame": run.content,
        "pruned_cells": run.pruned,
        "samples_per_ray_last": spp_last,
        "depth_supervision": run.use_depth,
        "cameras": run.cameras,
        "pose_refinement": None if run.poses is None else run.poses.summary([f.name for f in scene.frames], scene.scale),
        "rig_offset": None if run.rig is None else run.rig.summary(scene.scale),
        "curve": curve,
        "config": asdict(cfg),
    }
    if checkpoint:
        if run.codes:
            extra["appearance"] = {scene.frames[i].name: run.codes.params[i].tolist() for i in run.train_idx}
        if run.rig:
            extra["rig_offset"] = run.rig.as_dict()
        if run.poses:
            extra["pose_corrections"] = {scene.frames[i].name: run.poses.params[i].tolist() for i in run.train_idx}
        save_checkpoint(checkpoint, fld, {**extra, "report": report})
        if last_good and Path(last_good).exists():
            Path(last_good).unlink()
    return fld, report


