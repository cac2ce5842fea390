"""Snakemake entry point: the removed objects' cast shadows found and lifted from the photos."""

from nerase.io import logged_step
from nerase.steps.shadows import remove_shadows

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    record = remove_shadows(
        sm.input.scene,
        sm.input.masks,
        sm.input.geometry,
        sm.output.shadows,
        sm.params.shadows,
        checkpoint=sm.input.get("checkpoint"),
        threads=sm.threads,
        depth=sm.params.depth,
        depth_dir=sm.input.get("depth"),
    )
    log.info("shadows: %d frames relit (%s)", record["frames_changed"], record.get("reason"))
