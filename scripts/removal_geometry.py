"""Snakemake entry point: plane.json, occupancy.ply, box.json, nsa.json and a picture for a scene."""

from nerase.io import logged_step, read_json, write_json
from nerase.steps.geometry import removal_geometry

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    report = removal_geometry(
        sm.input.scene, sm.input.masks, sm.output.geometry, checkpoint=sm.input.get("checkpoint"), tau=sm.params.tau,
        plane_mode=sm.params.plane, depth=sm.params.depth, depth_dir=sm.input.get("depth"),
        mask_dilation_px=read_json(sm.input.masks_report)["dilation_px"],
    )
    write_json(sm.output.report, report)
    log.info("geometry: %s", report)
