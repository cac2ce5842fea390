"""Snakemake entry point: train a radiance field on a normalized scene (stage two: skipping the box)."""

from nerase.io import logged_step
from nerase.steps.train import train_field

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    report = train_field(
        sm.input.scene, sm.params.field, sm.params.seed, sm.params.device, sm.output.checkpoint, sm.output.curve,
        sm.output.report, geometry_dir=sm.input.get("geometry"), threads=sm.threads,
        depth=sm.params.get("depth", "sensor"), depth_dir=sm.input.get("depth"),
    )
    log.info("trained %d steps in %.1f s; final curve point %s", report["steps"], report["train_time_s"], report["curve"][-1:])
