"""Snakemake entry point: object masks in every frame (from the prompt or the scene's own)."""

from nerase.io import logged_step, write_json
from nerase.steps.masks import scene_masks

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    opts = sm.params.masks
    report = scene_masks(
        sm.input.scene, sm.output.masks, sm.output.sheet, sm.params.prompt, method=opts.get("method", "auto"),
        dilation_px=int(opts.get("dilation_px", 0)), segmenter=opts.get("segmenter"), base_dir=sm.params.base_dir,
        depth=sm.params.depth, depth_dir=sm.input.get("depth"),
    )
    write_json(sm.output.report, report)
    log.info("masks from %s: %d frames in %.1f s", report["source"], report["frames"], report["seconds"])
