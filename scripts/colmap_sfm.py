"""Snakemake entry point: the COLMAP fallback (poses for captures without them)."""

from nerase.io import logged_step
from nerase.steps.colmap_sfm import colmap_fallback

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    colmap_fallback(sm.input.images, sm.params.fmt, sm.output.model, sm.output.timings, sm.params.colmap,
                    threads=sm.threads, seed=sm.params.seed, logger=log, scene_options=sm.params.options)
