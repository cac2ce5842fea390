"""Snakemake entry point: every frame with the object erased, as a scene folder (one method)."""

import numpy as np

from nerase.geometry.occupancy import load_masks, read_ply_points
from nerase.geometry.pipeline import load_boxes, load_nsas, load_plane
from nerase.inpaint import OnnxInpainter
from nerase.inpaint.pipeline import (
    carry_nsa,
    inpaint_rest,
    per_frame_inpaint,
    skip_box_for,
    skip_render_frames,
    unrectified_boxes,
    write_erased_scene,
)
from nerase.io import logged_step
from nerase.rays import Box
from nerase.scene import Scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    full = Scene(sm.input.scene)
    all_masks = load_masks(full, sm.input.masks, strict=True)
    # held-out photos without the object (removal_truth: held_out) are the truth, not the capture:
    # they are neither erased nor a source of what lies behind the object
    capture = [i for i, f in enumerate(full.frames) if not (sm.params.truth == "held_out" and f.split == "eval")]
    scene = full.subset(capture)
    masks = [all_masks[i] for i in capture]
    opts = dict(sm.params.inpaint)
    model = OnnxInpainter(opts["model"]) if opts.get("model") else None
    method = "onnx" if model else opts["method"]
    kind = sm.params.kind
    report = {"kind": kind}
    renders = None
    if kind == "per_frame":
        images = per_frame_inpaint(scene, masks, method, model, opts["radius"])
    else:
        from nerase.field.grid import load_checkpoint
        from nerase.field.render import render_view

        geo = sm.input.geometry
        plane = load_plane(f"{geo}/plane.json")  # None with geometry.plane: none
        fld, extra = load_checkpoint(sm.input.checkpoint, threads=sm.threads)
        tight = load_boxes(f"{geo}/box.json")
        grown = [skip_box_for(b, plane, fld, opts["box_margin"]) for b in tight]
        boxes, margin = [g[0] for g in grown], grown[0][1]
        nsas = load_nsas(f"{geo}/nsa.json")
        if kind == "unrectified":
            # baseline (c), no plane estimation (NeRaser's ablation): the occupancy's principal-axes
            # box grown on every side, no plane to bound the reprojection or carry a never-seen
            # area: what no photo saw is painted in each frame
            tight = unrectified_boxes(scene.to_normalized(read_ply_points(f"{geo}/occupancy.ply")), tight, 0.0)
            boxes = [Box(b.center, b.axes, np.asarray(b.half_extents) + margin) for b in tight]
            plane = None
        report.update(skip_boxes=[{**b.as_dict(), "margin": margin} for b in boxes])
        if kind in ("skip", "unrectified"):
            near, far = extra["train_config"]["near"], extra["train_config"]["far"]
            renders = {}

            def render(i, b):
                renders[scene.names[i]] = render_view(fld, scene, i, near, far, b, pixels=masks[i])
                return renders[scene.names[i]]
        else:  # the skip baseline's renders of the same field and boxes

            def render(i, b):
                with np.load(f"{sm.input.skipped}/field/{scene.names[i]}.npz") as z:
                    return {k: z[k] for k in ("rgb", "depth", "acc")}

        skipped, rep, filled = skip_render_frames(scene, masks, render, boxes, reproject=kind != "skip", plane=plane)
        report.update(rep)
        if kind == "skip":
            images = skipped
        elif plane is None:  # no plane, no never-seen area to carry: inpaint what no photo saw
            images, n = inpaint_rest(skipped, masks, filled, method, model, opts["radius"])
            report.update(inpainted_rest_px=n)
        else:
            images, rep = carry_nsa(
                scene, skipped, masks, plane, nsas, [b.center for b in boxes], method, model,
                opts["radius"], grow=margin, filled=filled if opts.get("rest", "inpaint") == "inpaint" else None,
            )
            report.update(rep)
    if len(capture) < len(full):
        done = dict(zip(capture, images, strict=True))
        images = [done[i] if i in done else full.image(i).astype(np.float32) / 255.0 for i in range(len(full))]
        masks = [all_masks[i] if i in done else np.zeros_like(all_masks[i]) for i in range(len(full))]
        report.update(object_free_frames_kept=len(full) - len(capture))
    write_erased_scene(full, images, masks, sm.output.scene, report, extra=renders if kind == "skip" else None)
    log.info("erased %d frames (%s): %s", len(images), kind, {k: v for k, v in report.items() if k != "areas"})
