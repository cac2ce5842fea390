"""Snakemake entry point: every frame with the object erased, as a scene folder (one variant)."""

from nerase.io import logged_step
from nerase.steps.erase import erase_frames

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    variant = sm.wildcards.variant
    frames, report = erase_frames(
        variant,
        sm.input.scene,
        sm.input.masks,
        sm.output.scene,
        sm.params.inpaint,
        geometry_dir=sm.input.get("geometry"),
        checkpoint=sm.input.get("checkpoint"),
        renders_dir=sm.input.get("renders"),
        threads=sm.threads,
        depth=sm.params.depth,
        depth_dir=sm.input.get("depth"),
        shadows_dir=sm.input.get("shadows"),
    )
    log.info("erased %d frames (%s): %s", frames, variant, {k: v for k, v in report.items() if k != "areas"})
