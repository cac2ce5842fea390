"""Steps ``edit``, ``edit_baseline``, ``simulate_edit`` and ``edit_metrics``: an edit of the masked
object (:class:`nerase.placement.Edit`) applied to the field, its naive 2D counterpart, the
simulator's truth of it, and both scored against that truth.

``edit`` writes into one folder (whole or not at all):

* ``field.pt``: the edited field (stage two with its skip box emptied and stage one's object pasted
  at every placement, :func:`nerase.edit.place.apply_edit`); it renders with no skip box;
* ``renders/`` every frame's ``rgb``, ``depth`` and ``acc`` (as ``render_stage1``);
* ``path/`` the novel path's frames, ``rgb.mp4`` / ``depth.mp4`` and their pages (as ``render_path``);
* ``mesh/`` the edited field's coloured mesh (as ``mesh``);
* ``edit.json``: the edit, its placements (world and normalized), the counts and the timings.
"""

from __future__ import annotations

import csv
import logging
import time
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.edit.cutpaste import paste_frame
from nerase.edit.place import EditConfig, apply_edit
from nerase.field.grid import load_checkpoint, save_checkpoint
from nerase.geometry.box import box_corners
from nerase.geometry.records import load_plane
from nerase.io import InputError, atomic_dir, atomic_file, read_json, write_json
from nerase.metrics import SSIM_WIN, psnr, ssim
from nerase.placement import Edit, conjugate, similarity
from nerase.rays import Box
from nerase.scene import Scene, load_masks, read_mask
from nerase.sim.edit import edit_truth
from nerase.sim.spec import load_spec
from nerase.steps.mesh import mesh_scene
from nerase.steps.novel_path import novel_path
from nerase.steps.removal_metrics import load_images
from nerase.steps.render import render_scene_views, to_u8

log = logging.getLogger("nerase.edit")


def object_box(isolate_dir: str | Path) -> Box:
    """The isolated object's box (normalized) of the ``isolate`` step's folder."""
    return Box.from_dict(read_json(Path(isolate_dir) / "object_box.json"))


def placements(scene: Scene, edit: Edit, box: Box, up) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """The edit's placements about the isolated box's centre on the support (normal ``up``): in the
    capture's world and in the scene's normalized frame, and what the edit kept of its vectors."""
    to_norm = similarity(scene.scale, scene.center)
    center_w = scene.to_world(np.asarray(box.center)[None])[0]
    world, info = edit.matrices(center_w, up, where=f"{scene.root}: ")
    return world, [conjugate(m, to_norm) for m in world], info


def edit_field(scene_dir, stage1: str | Path, stage2: str | Path, plane_json: str | Path, isolate_dir: str | Path,
               out_dir: str | Path, edit: dict, options: dict | None, path: dict, mesh: dict | None,
               threads: int | None = None) -> dict:
    """The ``edit`` step (module docstring)."""
    e = Edit.from_dict(edit)
    try:
        cfg = EditConfig(**(options or {}))
    except (TypeError, ValueError) as exc:
        raise InputError(f"config edit: {exc}") from None
    scene = Scene(scene_dir)
    plane = load_plane(plane_json)
    if plane is None:
        raise InputError(f"{plane_json}: the scene has no support plane; an edit moves the object on it")
    box = object_box(isolate_dir)
    world, norm, kept = placements(scene, e, box, plane.normal)
    t0 = time.perf_counter()
    source, _ = load_checkpoint(stage1, threads=threads)
    base, extra = load_checkpoint(stage2, threads=threads)
    skip = [Box.from_dict(b) for b in extra.pop("skip_boxes", None) or []]
    fld, info = apply_edit(base, source, box, plane, norm, skip, cfg, e.name)
    seconds_edit = time.perf_counter() - t0
    record = {"edit": {"name": e.name, "kind": e.kind, "offset": e.offset, "angle_deg": e.angle_deg,
                       "normal": e.normal}, "kept": kept, "config": vars(cfg),
              "matrices_world": [m.tolist() for m in world], "matrices": [m.tolist() for m in norm],
              "object_box": box.as_dict(), "skip_boxes": [b.as_dict() for b in skip], **info,
              "stage1": str(stage1), "stage2": str(stage2), "seconds_edit": seconds_edit}
    log.info("edit %s (%s): %d placements, %s object vertices pasted, %d skip-box vertices emptied in %.1f s",
             e.name, e.kind, len(norm), [p["object_vertices"] for p in info["pasted"]], info["carved_vertices"],
             seconds_edit)
    with atomic_dir(out_dir) as tmp:
        ckpt = tmp / "field.pt"
        save_checkpoint(ckpt, fld, {**extra, "edit": record["edit"]})
        t1 = time.perf_counter()
        # the photos show the unedited scene: nothing to score the renders against here (edit_metrics does)
        views = render_scene_views(scene_dir, ckpt, tmp / "renders", threads=threads, score=False)
        record["seconds_render"] = time.perf_counter() - t1
        record["seconds_per_view"] = float(np.mean([v["seconds"] for v in views["views"]])) if views["views"] else 0.0
        record["path"] = novel_path(scene_dir, ckpt, tmp / "path", tmp / "path.json", path["frames"], path["smooth"],
                                    path["fps"], threads=threads, title=f"edit {e.name} ({e.kind}), novel path")
        record["mesh"] = {k: v for k, v in mesh_scene(scene_dir, ckpt, tmp / "mesh", mesh, threads=threads).items()
                          if k in ("faces", "vertices", "seconds_total")}
        write_json(tmp / "edit.json", record)
    return record


def edit_baseline(scene_dir, masks_dir: str | Path, erased_dir: str | Path, edit_json: str | Path,
                  out_dir: str | Path) -> dict:
    """The ``edit_baseline`` step: every training frame's object cut from its photo (the mask
    step's mask) and pasted onto the erased frame at the edit's placements
    (:func:`nerase.edit.cutpaste.paste_frame`); ``images/`` and ``report.json``."""
    scene = Scene(scene_dir).training()
    record = read_json(edit_json)
    box = Box.from_dict(record["object_box"])
    norm = [np.asarray(m, np.float64) for m in record["matrices"]]
    masks = load_masks(scene, masks_dir, strict=True)
    erased = Scene(erased_dir)
    erased_names = set(erased.names)
    corners = box_corners(box)
    skipped = 0
    with atomic_dir(out_dir) as tmp:
        (tmp / "images").mkdir()
        for i, f in enumerate(scene.frames):
            if f.name not in erased_names:
                raise InputError(f"{erased_dir}: no erased frame {f.name}")
            bg = erased.image(erased.names.index(f.name)) / 255.0  # Scene.image: 8-bit RGB
            if bg.shape[:2] != (f.height, f.width):
                raise InputError(f"{erased_dir}: erased frame {f.name} is {bg.shape[1]}x{bg.shape[0]}, the scene's "
                                 f"{f.width}x{f.height}")
            img, _, s = paste_frame(scene.image(i) / 255.0, masks[i], bg, f.K, f.c2w, corners, norm)
            skipped += s
            Image.fromarray(to_u8(img)).save(tmp / "images" / f"{f.name}.png")
        report = {"frames": len(scene.frames), "placements": len(norm), "skipped": skipped,
                  "method": "2D cut-and-paste: the mask's pixels warped by the homography of the box's projected corners"}
        write_json(tmp / "report.json", report)
    return report


def simulate_edit(spec_path: str | Path, gt_dir: str | Path, objects: list[str], edit: dict,
                  out_dir: str | Path) -> dict:
    """The ``simulate_edit`` step: the simulator's truth of ``edit`` applied to its object (the one
    the removal takes away) at every capture camera of the truth folder ``gt_dir``: ``images/``,
    ``old/`` and ``new/`` (the object's pixels before, the capture's truth masks, and after, 0/255)
    and ``truth.json``."""
    if len(objects) != 1:
        raise InputError(f"edit {edit.get('name')}: a simulated edit's truth moves one object, the scene removes "
                         f"{', '.join(objects) or 'none'}")
    e = Edit.from_dict(edit)
    spec = load_spec(spec_path)
    frames = read_json(Path(gt_dir) / "cameras.json")["frames"]
    old = [read_mask(Path(gt_dir) / "masks" / objects[0] / f"{f['name']}.png", what="truth mask") for f in frames]
    t0 = time.perf_counter()
    views = edit_truth(spec, objects[0], e, [np.asarray(f["c2w"], np.float64) for f in frames], old)
    with atomic_dir(out_dir) as tmp:
        for sub in ("images", "old", "new"):
            (tmp / sub).mkdir()
        for f, v in zip(frames, views, strict=True):
            Image.fromarray(v["rgb"]).save(tmp / "images" / f"{f['name']}.png")
            Image.fromarray(v["old"].astype(np.uint8) * 255).save(tmp / "old" / f"{f['name']}.png")
            Image.fromarray(v["new"].astype(np.uint8) * 255).save(tmp / "new" / f"{f['name']}.png")
        report = {"edit": edit, "object": objects[0], "frames": len(frames), "seconds": time.perf_counter() - t0}
        write_json(tmp / "truth.json", report)
    return report


def box_crop(mask: np.ndarray, pad: int = 4, min_size: int = SSIM_WIN) -> tuple[slice, slice]:
    """The bounding box of ``mask``'s pixels grown by ``pad`` (and to at least ``min_size`` a side,
    SSIM's window), clipped to the image: where an object's SSIM is measured."""
    h, w = mask.shape
    rows, cols = np.nonzero(mask)
    out = []
    for lo, hi, size in ((rows.min(), rows.max(), h), (cols.min(), cols.max(), w)):
        lo, hi = lo - pad, hi + 1 + pad
        short = max(0, min_size - (hi - lo))
        lo, hi = lo - short // 2, hi + short - short // 2
        lo, hi = max(0, min(lo, size - min_size)), min(size, max(hi, min_size))
        out.append(slice(int(lo), int(hi)))
    return out[0], out[1]


def score_edits(scene_dir, edits: list[dict]) -> tuple[list[dict], dict]:
    """The ``edit_metrics`` step's rows and summary: per edit (``name``, ``field``: the edit step's
    folder, ``baseline``: the baseline's, ``truth``: the truth's), frame and method, PSNR and SSIM
    of the whole image, PSNR inside the union of the object's true old and new pixels and SSIM
    over that union's bounding box (:func:`box_crop`). The
    field is scored on every frame (split train / eval); the baseline, which cuts from the photos,
    on the training frames alone (a held-out photo reaches nothing but the scoring)."""
    scene = Scene(scene_dir)
    rows = []
    for ed in edits:
        truth = Path(ed["truth"])
        for f in scene.frames:
            gt = load_images(truth / "images", [f.name])[0]
            union = read_mask(truth / "old" / f"{f.name}.png", what="truth mask") | read_mask(
                truth / "new" / f"{f.name}.png", what="truth mask")
            preds = {"field": Path(ed["field"]) / "renders" / "rgb"}
            if f.split == "train":
                preds["cut_paste"] = Path(ed["baseline"]) / "images"
            if gt.shape[:2] != (f.height, f.width) or union.shape != (f.height, f.width):
                raise InputError(f"{truth}: the truth of frame {f.name} is {gt.shape[1]}x{gt.shape[0]}, the scene's "
                                 f"{f.width}x{f.height}")
            for method, folder in preds.items():
                pred = load_images(folder, [f.name])[0]
                if pred.shape != gt.shape:
                    raise InputError(f"{folder}/{f.name}.png is {pred.shape[1]}x{pred.shape[0]}, its truth "
                                     f"{gt.shape[1]}x{gt.shape[0]}")
                crop = box_crop(union) if union.any() else None
                rows.append({"edit": ed["name"], "method": method, "frame": f.name, "split": f.split,
                             "psnr": psnr(pred, gt), "ssim": ssim(pred, gt),
                             "masked_psnr": psnr(pred, gt, union) if union.any() else float("nan"),
                             "masked_ssim": ssim(pred[crop], gt[crop]) if crop else float("nan"),
                             "masked_px": int(union.sum())})
    summary: dict = {}
    for ed in edits:
        for method in ("field", "cut_paste"):
            for split in ("train", "eval"):
                rs = [r for r in rows if r["edit"] == ed["name"] and r["method"] == method and r["split"] == split]
                if not rs:
                    continue
                summary.setdefault(ed["name"], {}).setdefault(method, {})[split] = {
                    "frames": len(rs), **{k: float(np.nanmean([r[k] for r in rs])) for k in ("psnr", "ssim", "masked_psnr", "masked_ssim")}}
    return rows, summary


def edit_metrics(scene_dir, edits: list[dict], inputs: dict, csv_path: str | Path, json_path: str | Path) -> dict:
    """The ``edit_metrics`` step: :func:`score_edits` into ``csv_path`` (one row per edit, method
    and frame) and ``json_path`` (the summary and how perfect the inputs were)."""
    rows, summary = score_edits(scene_dir, edits)
    with atomic_file(csv_path) as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["edit"])
        writer.writeheader()
        writer.writerows(rows)
    write_json(json_path, {"edits": summary, "inputs": inputs,
                           "masked": "PSNR inside the union of the object's true pixels before and after the edit, SSIM over that union's bounding box"})
    return summary
