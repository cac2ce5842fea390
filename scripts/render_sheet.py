"""Snakemake entry point: a scene's render sheet (photos beside stage one, erased frames, stage two)."""

from nerase.io import logged_step
from nerase.steps.summary import render_sheet

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    shown = render_sheet(sm.input.scene, sm.input.stage1, sm.output.sheet, sm.params.views,
                         erased=sm.input.get("erased"), stage2=sm.input.get("stage2"))
    log.info("render sheet of %d views: %s", len(shown), ", ".join(shown))
