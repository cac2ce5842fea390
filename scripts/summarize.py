"""Snakemake entry point: the results folder's benchmarks, training curves and metrics gathered
(tidy CSVs, plots, provenance)."""

from nerase.io import logged_step
from nerase.steps.summary import summarize

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    out = {k: sm.output[k] for k in ("benchmarks", "curves", "metrics", "removal", "accuracy_plot", "removal_plot",
                                    "time_plot", "provenance")}
    counts = summarize(sm.params.results, sm.params.scenes, out, dict(sm.params.config), sm.params.base_dir)
    log.info("summary of %d scenes: %s", len(sm.params.scenes), counts)
