"""Snakemake entry point: NeRF This! boosting of the stage-one field, with its control."""

from nerase.io import logged_step
from nerase.steps.boost import boost_scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    report = boost_scene(sm.input.scene, sm.input.checkpoint, sm.output.folder, sm.params.boost,
                         seed=sm.params.seed, device=sm.params.device, threads=sm.threads)
    for run, r in report["runs"].items():
        log.info("%s: walked views' accumulation ratio %.4f -> %.4f (min %.4f); %.1f s per step",
                 run, r["ratio_start_mean"], r["ratio_end_mean"], r["ratio_end_min"], r["seconds_per_step"])
