"""Snakemake entry point: the edits scored against the simulator's truth, beside the 2D baseline."""

from nerase.io import logged_step
from nerase.steps.edit import edit_metrics

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    edits = [{"name": n, "field": f, "baseline": b, "truth": t}
             for n, f, b, t in zip(sm.params.names, sm.input.fields, sm.input.baselines, sm.input.truths, strict=True)]
    summary = edit_metrics(sm.input.scene, edits, sm.params.inputs, sm.output.csv, sm.output.summary)
    for name, methods in summary.items():
        for method, splits in methods.items():
            log.info("%s %s: masked PSNR %s", name, method, {s: round(v["masked_psnr"], 2) for s, v in splits.items()})
