"""Snakemake entry point: a smooth novel camera path rendered from a field (PNG frames + MP4)."""

from nerase.io import logged_step
from nerase.steps.novel_path import novel_path

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    report = novel_path(sm.input.scene, sm.input.checkpoint, sm.output.path, sm.output.report, sm.params.frames,
                        sm.params.smooth, sm.params.fps, threads=sm.threads)
    log.info("rendered a %d-frame path (%.2f s per frame)", report["frames"], report["seconds_per_frame"])
