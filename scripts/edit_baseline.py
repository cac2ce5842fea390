"""Snakemake entry point: the naive 2D cut-and-paste counterpart of an edit."""

from pathlib import Path

from nerase.io import logged_step
from nerase.steps.edit import edit_baseline

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    rep = edit_baseline(sm.input.scene, sm.input.masks, sm.input.erased, Path(sm.input.edit) / "edit.json",
                        sm.output.folder)
    log.info("cut and pasted %d frames (%d placements left out)", rep["frames"], rep["skipped"])
