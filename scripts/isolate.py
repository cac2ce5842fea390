"""Snakemake entry point: the masked object isolated in 3D from a few views."""

from pathlib import Path

from nerase.io import logged_step, read_json
from nerase.steps.isolate import isolate_object

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    rec = isolate_object(sm.input.scene, sm.input.checkpoint, sm.input.masks, Path(sm.input.geometry) / "plane.json",
                         sm.output.folder, sm.params.isolate, read_json(sm.input.masks_report)["dilation_px"],
                         threads=sm.threads)
    log.info("isolated from %s: %d vertices, box half extents %s (normalized)", rec["views"], rec["isolated"],
             rec["half_extents"])
