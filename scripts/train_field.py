"""Snakemake entry point: train a radiance field on a normalized scene (stage two: skipping the box)."""

from nerase.field.train import make_config, train
from nerase.io import logged_step, write_json
from nerase.scene import Scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    opts = dict(sm.params.field)
    preset = opts.pop("preset", "balanced")
    cfg = make_config(preset, seed=sm.params.seed, threads=sm.threads, device=sm.params.device, **opts)
    boxes = None
    if sm.input.get("geometry"):
        from nerase.geometry.pipeline import load_boxes

        boxes = load_boxes(f"{sm.input.geometry}/box.json")  # every object's
    fld, report = train(
        Scene(sm.input.scene), cfg, checkpoint=sm.output.checkpoint, curve_csv=sm.output.curve, skip_boxes=boxes
    )
    write_json(sm.output.report, report)
    log.info("trained %d steps in %.1f s; final curve point %s", report["steps"], report["train_time_s"], report["curve"][-1:])
