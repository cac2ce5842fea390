"""Snakemake entry point: removal metrics of every method against the true object-free views."""

from nerase.io import logged_step
from nerase.steps.removal_metrics import score_removal

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]):
    truth = sm.params.truth
    score_removal(
        sm.input.scene, sm.input.geometry, sm.input.get("truth", ""), truth["folder"], truth["removed"],
        sm.params.labels, sm.params.folders, sm.params.outputs, truth["protocol"], sm.params.inputs,
        sm.output.csv, sm.output.summary,
    )
