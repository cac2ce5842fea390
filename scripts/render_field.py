"""Snakemake entry point: render a trained field at the scene's cameras, with metrics."""

from nerase.io import logged_step, write_json
from nerase.steps.render import render_scene_views

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    metrics = render_scene_views(sm.input.scene, sm.input.checkpoint, sm.output.renders, threads=sm.threads)
    write_json(sm.output.metrics, metrics)
    log.info("rendered %d views: %s", len(metrics["views"]), metrics["summary"])
