"""Snakemake entry point: the stage-one field's coloured mesh and point cloud."""

from nerase.io import logged_step
from nerase.steps.mesh import mesh_scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]):
    mesh_scene(sm.input.scene, sm.input.checkpoint, sm.output.folder, sm.params.mesh, threads=sm.threads)
