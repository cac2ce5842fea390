"""Steps ``train_stage1`` and ``train_stage2``: a radiance field trained on a normalized scene.

Stage two trains on the erased scene with the rays skipping every object's box of ``box.json``
(so the object is gone in 3D). The options are a preset plus any knob of
:class:`nerase.field.config.TrainConfig` (``config/schemas/field.schema.yaml``).
"""

from __future__ import annotations

from pathlib import Path

from nerase.field.config import make_config
from nerase.field.train import train
from nerase.geometry.records import load_boxes
from nerase.io import write_json
from nerase.scene import open_scene


def train_field(scene_dir: str | Path, options: dict, seed: int, device: str, checkpoint: str | Path,
                curve_csv: str | Path, report_json: str | Path, geometry_dir: str | Path | None = None,
                threads: int | None = None, depth: str = "sensor", depth_dir: str | Path | None = None) -> dict:
    """Train on ``scene_dir`` with ``options`` (``preset`` + overrides), write the checkpoint, the
    accuracy-versus-time curve and the report; ``geometry_dir``: skip its boxes (stage two);
    ``depth`` / ``depth_dir``: the depth that supervises it (:func:`~nerase.scene.open_scene`;
    estimated depth weighted by its confidence). The report says which (``depth_source``)."""
    opts = dict(options)
    preset = opts.pop("preset", "balanced")
    cfg = make_config(preset, seed=seed, threads=threads, device=device, **opts)
    boxes = None
    if geometry_dir:
        boxes = load_boxes(f"{geometry_dir}/box.json")  # every object's
    scene = open_scene(scene_dir, depth, depth_dir)
    _, report = train(scene, cfg, checkpoint=checkpoint, curve_csv=curve_csv, skip_boxes=boxes)
    report["depth_source"] = scene.depth_origin
    report["preset"] = preset  # the preset the options start from (the summary's curves are labelled by it)
    write_json(report_json, report)
    return report
