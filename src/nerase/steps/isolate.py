"""Step ``isolate``: the masked object isolated in 3D from a few views (:mod:`nerase.edit.isolate`),
on the stage-one field, boxed on the removal geometry's support plane.

Writes into one folder (whole or not at all), in the capture's world units:

* ``object.ply``: the isolated vertices, coloured by the field's diffuse colour;
* ``carve.ply``: the first isolation (the carve of the chosen views' masks), before the refinement;
* ``object_box.json``: the oriented box (normalized and world), the views it came from and the
  counts of the carve and the refinement.

The masks are the mask step's, shrunk back by the margin it grew them by (as the occupancy vote
of the removal geometry takes them); several prompted objects are isolated together (their union).
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from pathlib import Path

from nerase.edit.isolate import IsolateConfig, isolate, pick_views
from nerase.edit.mesh import diffuse_color
from nerase.field.grid import load_checkpoint
from nerase.field.render import field_depth
from nerase.geometry.ply import write_ply
from nerase.geometry.records import box_record, load_plane
from nerase.io import InputError, atomic_dir, write_json
from nerase.scene import Scene, load_masks
from nerase.steps.geometry import object_silhouettes

log = logging.getLogger("nerase.edit")


def isolate_object(scene_dir: str | Path, checkpoint: str | Path, masks_dir: str | Path, plane_json: str | Path,
                   out_dir: str | Path, options: dict | None, mask_dilation_px: int = 0,
                   threads: int | None = None) -> dict:
    """Isolate the masked object of ``scene_dir`` (config ``isolate`` ``options``); write ``out_dir``."""
    try:
        cfg = IsolateConfig(**(options or {}))
    except (TypeError, ValueError) as exc:
        raise InputError(f"config isolate: {exc}") from None
    scene = Scene(scene_dir).training()
    plane = load_plane(plane_json)
    if plane is None:
        raise InputError(f"{plane_json}: the scene has no support plane (geometry: {{plane: none}}); the isolated "
                         "object's box stands on it")
    sil = object_silhouettes(load_masks(scene, masks_dir), mask_dilation_px)
    masks = {i: m for i, m in enumerate(sil) if m is not None}
    views = pick_views(scene, masks, cfg.views)
    fld, _ = load_checkpoint(checkpoint, threads=threads)
    iso = isolate(fld, scene, masks, views, plane, field_depth(scene, checkpoint), cfg)
    record = {**box_record(scene, iso.box, iso.grid), **iso.info, "config": asdict(cfg),
              "method": "carve of the chosen views' masks, refined by the seed's optimisation (nerase.edit.isolate)"}
    record["occupied_vertices"] = iso.info["isolated"]
    with atomic_dir(out_dir) as tmp:
        write_ply(tmp / "object.ply", scene.to_world(iso.points), diffuse_color(fld, iso.points))
        write_ply(tmp / "carve.ply", scene.to_world(iso.carved), diffuse_color(fld, iso.carved))
        write_json(tmp / "object_box.json", record)
    return record

