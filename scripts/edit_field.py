"""Snakemake entry point: an edit of the masked object applied to the field (renders, path, mesh)."""

from pathlib import Path

from nerase.io import logged_step
from nerase.steps.edit import edit_field

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    rec = edit_field(sm.input.scene, sm.input.stage1, sm.input.stage2, Path(sm.input.geometry) / "plane.json",
                     sm.input.isolate, sm.output.folder, sm.params.edit, sm.params.options, sm.params.path,
                     sm.params.mesh, threads=sm.threads)
    log.info("edit %s: %.1f s to edit, %.2f s per rendered view", rec["edit"]["name"], rec["seconds_edit"],
             rec["seconds_per_view"])
