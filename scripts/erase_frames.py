"""Snakemake entry point: every frame with the object erased, as a scene folder (one method)."""

from nerase.geometry.occupancy import load_masks
from nerase.inpaint import OnnxInpainter
from nerase.inpaint.pipeline import (
    carry_nsa,
    inpaint_rest,
    per_frame_inpaint,
    skip_box_for,
    skip_render_frames,
    write_erased_scene,
)
from nerase.io import logged_step, read_json
from nerase.rays import Box
from nerase.scene import Scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    scene = Scene(sm.input.scene)
    masks = load_masks(scene, sm.input.masks, strict=True)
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
        from nerase.geometry.pipeline import load_plane

        geo = sm.input.geometry
        plane = load_plane(f"{geo}/plane.json")  # None with geometry.plane: none
        fld, extra = load_checkpoint(sm.input.checkpoint, threads=sm.threads)
        box, margin = skip_box_for(Box.from_dict(read_json(f"{geo}/box.json")), plane, fld, opts["box_margin"])
        if kind == "unrectified":  # baseline (c): the occupancy's principal-axes box, not on the plane
            from nerase.geometry.box import principal_axes_box
            from nerase.geometry.occupancy import read_ply_points

            box = principal_axes_box(scene.to_normalized(read_ply_points(f"{geo}/occupancy.ply")), margin)
        report.update(skip_box={**box.as_dict(), "margin": margin})
        if kind in ("skip", "unrectified"):
            near, far = extra["train_config"]["near"], extra["train_config"]["far"]
            renders = {}

            def render(i, b):
                renders[scene.names[i]] = render_view(fld, scene, i, near, far, b, pixels=masks[i])
                return renders[scene.names[i]]
        else:  # the skip baseline's renders of the same field and box
            import numpy as np

            def render(i, b):
                with np.load(f"{sm.input.skipped}/field/{scene.names[i]}.npz") as z:
                    return {k: z[k] for k in ("rgb", "depth", "acc")}

        # (c) knows no plane before the NSA step: its reprojection is not bounded by the support
        bound = plane if kind == "nsa" else None
        skipped, rep, filled = skip_render_frames(scene, masks, render, box, reproject=kind != "skip", plane=bound)
        report.update(rep)
        if kind == "skip":
            images = skipped
        elif plane is None:  # no plane, no never-seen area to carry: inpaint what no photo saw
            images, n = inpaint_rest(skipped, masks, filled, method, model, opts["radius"])
            report.update(inpainted_rest_px=n)
        else:
            images, rep = carry_nsa(
                scene, skipped, masks, plane, read_json(f"{geo}/nsa.json"), box.center, method, model, opts["radius"],
                grow=margin, filled=filled if opts.get("rest", "inpaint") == "inpaint" else None,
            )
            report.update(rep)
    write_erased_scene(scene, images, masks, sm.output.scene, report, extra=renders if kind == "skip" else None)
    log.info("erased %d frames (%s): %s", len(images), kind, {k: v for k, v in report.items() if k != "carried_px"})
