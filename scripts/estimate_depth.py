"""Snakemake entry point: multi-view depth and its confidence for every training frame of a scene."""

from nerase.io import logged_step, write_json
from nerase.steps.depth import estimate_scene_depth

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    report = estimate_scene_depth(sm.input.scene, sm.output.depth, sm.output.sheet, sm.params.options)
    write_json(sm.output.report, report)
    log.info("depth of %d frames in %.1f s (%.2f s per frame), %.0f %% of the pixels on average",
             report["frames"], report["seconds"], report["seconds_per_frame"], 100 * report["valid_share_mean"])
