"""The shadows step: the removed objects' cast shadows found on the support plane and lifted from
every training photo (:mod:`nerase.inpaint.shadow`), before any variant erases.

Writes a folder: ``images/NAME.png`` for each training frame the relighting changed (the erase step
reads them in place of the photos, :meth:`~nerase.scene.Scene.with_images`, for the method and every
baseline alike: each baseline keeps changing one thing), ``shadows.json`` (per object whether a
shadow was found and why not, its gain, the light fitted, the pixels changed per frame) and
``shadow_sheet.png`` (per object the plane's mosaic, the shadow's matte and the mosaic relit).
With ``removal.shadows.remove`` off, or without a support plane, nothing is changed and the record
says so. Held-out frames are never read.
"""

from __future__ import annotations

import functools
import logging
import time
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from nerase.field.render import field_depth
from nerase.geometry.records import load_boxes, load_plane
from nerase.inpaint.shadow import Shadow, ShadowOptions, find_shadows, relight_frame
from nerase.io import atomic_dir, write_json
from nerase.scene import Scene, load_masks, open_scene

log = logging.getLogger("nerase.shadows")


def remove_shadows(scene_dir: str | Path, masks_dir: str | Path, geometry_dir: str | Path, out_dir: str | Path,
                   options: dict | None = None, checkpoint: str | Path | None = None, threads: int | None = None,
                   depth: str = "sensor", depth_dir: str | Path | None = None) -> dict:
    """Find and lift the cast shadows of the objects in ``geometry_dir/box.json`` (masks
    ``masks_dir``) on the plane ``geometry_dir/plane.json`` in the training frames of ``scene_dir``,
    into ``out_dir`` (see the module docstring). ``options``: the config's ``removal.shadows``.
    A frame without depth of its own is given the stage-one field's (``checkpoint``, loaded only
    then). Returns the record written as ``shadows.json``."""
    t0 = time.perf_counter()
    opts = ShadowOptions.from_dict(options)
    scene = open_scene(scene_dir, depth, depth_dir).training()
    masks = load_masks(scene, masks_dir, strict=True)
    plane = load_plane(f"{geometry_dir}/plane.json")
    record: dict = {"options": {"remove": opts.remove, "reach": opts.reach, "dark": opts.dark,
                                "other_dark": opts.other_dark}, "objects": [], "frames_changed": 0}
    shadows: list[Shadow] = []
    with atomic_dir(out_dir) as tmp:
        (tmp / "images").mkdir()
        if not opts.remove:
            record["reason"] = "removal.shadows.remove is off"
        elif plane is None:
            record["reason"] = "no support plane (geometry/plane.json): a shadow is looked for on the plane only"
        else:
            depth_of = _depth_source(scene, checkpoint, threads)
            images = [scene.image(i) for i in range(len(scene))]
            Ks, c2ws = [f.K for f in scene.frames], [f.c2w for f in scene.frames]
            boxes = load_boxes(f"{geometry_dir}/box.json")
            shadows = find_shadows(images, Ks, c2ws, depth_of, masks, plane.normal, plane.offset, boxes, opts)
            record["objects"] = [s.record() for s in shadows]
            for s in shadows:
                log.info("shadow: %s", s.record())
            changed = {}
            if any(s.found for s in shadows):
                for i in tqdm(range(len(scene)), desc="relight", mininterval=5.0):
                    out, n = relight_frame(images[i], Ks[i], c2ws[i], depth_of(i), masks[i], shadows)
                    if n:
                        Image.fromarray(out).save(tmp / "images" / f"{scene.names[i]}.png")
                        changed[scene.names[i]] = n
            no_depth = [scene.names[i] for i in range(len(scene))
                        if (d := depth_of(i)) is None or not (d > 0).any()]
            if no_depth:  # neither seen in the mosaic nor relit: their shadow stays
                log.warning("shadows: %d frame(s) without depth are left as they are: %s", len(no_depth),
                            ", ".join(no_depth))
            record.update(frames_changed=len(changed), pixels_changed=changed, frames_without_depth=no_depth,
                          reason="found" if changed else _why_none(shadows))
        record["seconds"] = round(time.perf_counter() - t0, 2)
        write_json(tmp / "shadows.json", record)
        _sheet(shadows).save(tmp / "shadow_sheet.png")
    return record


def _why_none(shadows: list[Shadow]) -> str:
    found = [s for s in shadows if s.found]
    if found:
        return "a shadow was found on the plane but no frame's pixels were changed"
    return "; ".join(sorted({s.reason for s in shadows})) or "no object box"


def _depth_source(scene: Scene, checkpoint, threads):
    """``depth(i)``: frame ``i``'s own normalized depth, or the stage-one field's where the frame has
    none at all (:func:`~nerase.field.render.field_depth`, the field loaded on first need); cached."""
    field = functools.cache(lambda: field_depth(scene, checkpoint, threads) if checkpoint is not None else None)

    @functools.cache
    def depth(i: int) -> np.ndarray | None:
        own = scene.depth(i, normalized=True)
        if own is not None and (own > 0).any():
            return own
        return own if field() is None else field()(i)

    return depth


def _sheet(shadows: list[Shadow]) -> Image.Image:
    """Per object one row: the plane's mosaic, the matte, the mosaic relit (each at most 240 px)."""
    rows = []
    for s in shadows:
        m = np.nan_to_num(s.mosaic, nan=0.0)
        a = np.repeat(s.alpha[..., None], 3, axis=2)
        relit = m * (1.0 + a * (s.gain - 1.0))
        tiles = [np.clip(x, 0, 255).astype(np.uint8) for x in (m, a * 255.0, relit)]
        row = np.concatenate([np.pad(t, ((2, 2), (2, 2), (0, 0)), constant_values=255) for t in tiles], axis=1)
        img = Image.fromarray(row)
        scale = min(1.0, 720.0 / img.width)
        rows.append(img.resize((max(1, int(img.width * scale)), max(1, int(img.height * scale)))))
    if not rows:
        return Image.new("RGB", (240, 80), (255, 255, 255))
    out = Image.new("RGB", (max(r.width for r in rows), sum(r.height for r in rows)), (255, 255, 255))
    y = 0
    for r in rows:
        out.paste(r, (0, y))
        y += r.height
    return out
