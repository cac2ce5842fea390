"""Snakemake entry point: removal metrics of every method against the true object-free views."""

from nerase.io import logged_step
from nerase.steps.removal_metrics import score_removal

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]):
    score_removal(
        sm.input.scene, sm.input.masks, sm.input.geometry, f"{sm.input.truth}/{sm.params.truth}",
        sm.params.labels, sm.params.folders, sm.params.held_out, sm.output.csv, sm.output.summary,
    )
