"""The mask step: the scene's own masks, or masks from the prompt, grown by ``dilation_px`` and written to disk."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.geometry.occupancy import vote_occupancy
from nerase.io import InputError, atomic_dir
from nerase.masks import OnnxSegmenter, contact_sheet, object_masks
from nerase.masks.reanchor import TAU, hull_masks
from nerase.morphology import dilate
from nerase.scene import Scene


def scene_masks(
    scene_dir: str | Path,
    out_dir: str | Path,
    sheet: str | Path,
    prompt: dict | None,
    method: str = "auto",
    dilation_px: int = 0,
    segmenter: str | None = None,
    base_dir: str | Path | None = None,
    held_out_object_free: bool = False,
) -> dict:
    """Write ``out_dir/NAME.png`` (0/255) for every frame and a contact sheet; return a report.

    Source: the prompt when given (one click, box or mask, propagated to every frame; a list of
    prompts: one object each, their masks united), else the scene's imported masks when every
    frame has one; neither is an error. Every mask is grown by a disk of ``dilation_px`` (here
    alone: removal wants the object and its soft edge). ``held_out_object_free`` (scene option
    ``removal_truth: held_out``): the held-out frames show the scene without the object; see
    :func:`_object_free_masks`.
    """
    if dilation_px < 0:
        raise ValueError(f"dilation_px must be >= 0, got {dilation_px}")
    t0 = time.perf_counter()
    full = Scene(scene_dir)
    # a real benchmark's held-out frames were photographed without the object: the masks come from
    # the capture frames alone, and those frames get where the object stood (provided or projected)
    free = full.indices("eval") if held_out_object_free else []
    scene = full.subset([i for i in range(len(full)) if i not in set(free)]) if free else full
    if prompt:
        masks, source, described = _prompted_masks(scene, prompt, method, segmenter, base_dir)
    else:
        masks, source, described = _provided_masks(scene)
    masks = [_grow(m, dilation_px) for m in masks]
    extra = {}
    if free:
        masks, extra = _object_free_masks(full, scene, masks, free, dilation_px)
        scene = full
    with atomic_dir(out_dir) as tmp:
        for f, m in zip(scene.frames, masks, strict=True):
            Image.fromarray(m.astype(np.uint8) * 255).save(tmp / f"{f.name}.png")
    contact_sheet([scene.image(i) for i in range(len(scene))], masks, scene.names, sheet)
    seconds = time.perf_counter() - t0
    return {
        **extra,
        "source": source,
        "prompt": described,
        "dilation_px": dilation_px,
        "frames": len(masks),
        "objects": len(prompt) if isinstance(prompt, list) else 1,
        "coverage": [float(m.mean()) for m in masks],
        "seconds": seconds,
        "seconds_per_frame": seconds / max(len(masks), 1),
    }


def _grow(mask: np.ndarray, dilation_px: int) -> np.ndarray:
    """The mask grown by a disk of ``dilation_px`` (the step's one dilation of a mask)."""
    return dilate(mask, dilation_px) if dilation_px else mask


def _prompted_masks(scene: Scene, prompt: dict | list[dict], method: str, segmenter: str | None,
                    base_dir: str | Path | None) -> tuple[list[np.ndarray], str, str]:
    """Every frame's mask from the prompt (a list: one object each, united per frame), ungrown;
    with the source and the prompt described for the report."""
    seg = OnnxSegmenter(segmenter) if segmenter else None
    prompts = prompt if isinstance(prompt, list) else [prompt]
    results = [object_masks(scene, p, method=method, segmenter=seg, base_dir=base_dir) for p in prompts]
    # several objects removed together: one mask per frame covering all of them
    masks = [np.logical_or.reduce(ms) for ms in zip(*(r.masks for r in results), strict=True)]
    source = f"prompt ({', '.join(sorted({r.method for r in results}))})"
    described = "; ".join(r.prompt.describe() for r in results)
    return masks, source, described


def _provided_masks(scene: Scene) -> tuple[list[np.ndarray], str, str]:
    """The scene's own imported masks, ungrown; an error unless every frame has one."""
    given = [scene.mask(i) for i in range(len(scene))]
    if any(m is None for m in given):
        raise InputError(f"{scene.root}: the scene has no mask in every frame and its config gives no prompt")
    return given, "provided", "the scene's own masks"


def _object_free_masks(full: Scene, capture: Scene, masks: list[np.ndarray], free: list[int],
                       dilation_px: int) -> tuple[list[np.ndarray], dict]:
    """All frames' masks: the capture frames' ``masks`` (grown already), and for the object-free
    frames ``free`` where the object stood, grown: their own provided mask, or the projection of
    the 3D hull the (grown) capture masks vote (every object in them,
    :func:`~nerase.masks.reanchor.hull_masks`), which scores the removal where it happened
    (SPIn-NeRF's masked metrics)."""
    provided = {i: full.mask(i) for i in free}
    need = [i for i in free if provided[i] is None]
    hull = {}
    if need:
        depth = "sensor" if all(f.depth is not None for f in capture.frames) else None
        grid = vote_occupancy(capture, masks, tau=TAU, min_views=3, depth=depth)
        if not grid.occupied.any():
            raise InputError(f"{full.root}: the capture frames' masks share no 3D hull; cannot place the object "
                             "in the object-free frames (give them masks)")
        pts = np.concatenate([g.occupied_points for g in grid.components()])
        hull = dict(zip(need, hull_masks(full.subset(need), pts, grid.voxel), strict=True))
    by_name = dict(zip(capture.names, masks, strict=True))
    out = []
    for i, f in enumerate(full.frames):
        if i in provided:
            out.append(_grow(provided[i] if provided[i] is not None else hull[i], dilation_px))
        else:
            out.append(by_name[f.name])
    return out, {"object_free_frames": [full.names[i] for i in free],
                 "object_free_masks": "projected hull" if need else "provided",
                 "object_free_projected": [full.names[i] for i in need]}
