"""Snakemake entry point: the simulator's truth of an edit at every capture camera."""

from nerase.io import logged_step
from nerase.steps.edit import simulate_edit

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    rep = simulate_edit(sm.input.spec, sm.input.gt, sm.params.objects, sm.params.edit, sm.output.folder)
    log.info("edited truth of %s: %d frames in %.1f s", rep["object"], rep["frames"], rep["seconds"])
