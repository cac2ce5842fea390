"""Snakemake entry point: a smooth novel camera path rendered from a field (PNG frames + MP4)."""

import numpy as np

from nerase.camera import FAR_T, NEAR_T
from nerase.field.grid import load_checkpoint
from nerase.field.path import render_path, smooth_path
from nerase.io import logged_step, write_json
from nerase.rays import Box
from nerase.scene import Scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    scene = Scene(sm.input.scene)
    fld, extra = load_checkpoint(sm.input.checkpoint, threads=sm.threads)
    cfg = extra.get("train_config", {})
    boxes = [Box.from_dict(b) for b in extra.get("skip_boxes") or []] or None
    poses = smooth_path(np.stack([f.c2w for f in scene.frames]), sm.params.frames, sm.params.smooth)
    report = render_path(fld, scene, poses, sm.output.path, cfg.get("near", NEAR_T), cfg.get("far", FAR_T), boxes,
                         fps=sm.params.fps)
    write_json(sm.output.report, {**report, "checkpoint": str(sm.input.checkpoint), "skip_boxes": bool(boxes),
                                  "poses": poses.tolist()})
    log.info("rendered a %d-frame path (%.2f s per frame)", report["frames"], report["seconds_per_frame"])
