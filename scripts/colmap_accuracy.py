"""Snakemake entry point: COLMAP fallback poses against the scene's own (reference) poses."""

from pathlib import Path

from nerase.io import logged_step, read_json, write_json
from nerase.steps.colmap_accuracy import evaluate_against_reference

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    report = evaluate_against_reference(
        Path(sm.input.source), sm.params.fmt, dict(sm.params.options), Path(sm.input.model), read_json(sm.input.timings)
    )
    write_json(sm.output.report, report)
    log.info(
        "%d/%d registered; rotation error median %.3f deg, position error median %.4f of the path extent",
        report["num_registered"],
        report["num_reference"],
        report["errors"]["rotation_deg"]["median"],
        report["errors"]["position_frac"]["median"],
    )
