"""Snakemake entry point: one render set's accumulation maps measured (CSV per view, JSON summary)."""

from pathlib import Path

from nerase.io import logged_step
from nerase.steps.accumulation import accumulation_table

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    acc_dir = Path(sm.input.renders) / sm.params.renders["folder"] / "acc"
    summary = accumulation_table(acc_dir, sm.output.csv, sm.output.summary, sm.params.threshold, sm.input.get("metrics"),
                                 label=sm.wildcards.renders, default_split=sm.params.renders["split"])
    s = summary["splits"]["all"]
    log.info("%s: %d views, accumulation ratio %.4f (min %.4f), mean opacity %.4f", sm.wildcards.renders,
             s["views"], s["ratio_mean"], s["ratio_min"], s["mean_opacity"])
