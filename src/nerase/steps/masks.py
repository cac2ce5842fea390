"""The mask step: the scene's own masks, or masks from the prompt, grown by ``dilation_px`` and written to disk."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.io import InputError, atomic_dir
from nerase.masks import OnnxSegmenter, contact_sheet, object_masks
from nerase.morphology import dilate
from nerase.scene import Scene, open_scene


def scene_masks(
    scene_dir: str | Path,
    out_dir: str | Path,
    sheet: str | Path,
    prompt: dict | list[dict] | None,
    method: str = "auto",
    dilation_px: int = 0,
    segmenter: str | None = None,
    base_dir: str | Path | None = None,
    depth: str = "sensor",
    depth_dir: str | Path | None = None,
) -> dict:
    """Write ``out_dir/NAME.png`` (0/255) for every TRAINING frame and a contact sheet; return a report.

    Source: the prompt when given (one click, box or mask, propagated to every training frame; a
    list of prompts: one object each, their masks united), else the scene's imported masks when
    every training frame has one; neither is an error. Every mask is grown by a disk of
    ``dilation_px`` (here alone: removal wants the object and its soft edge). Held-out frames
    (split ``eval``) get no mask and are never read (:meth:`~nerase.scene.Scene.training`): what
    they are scored inside is the scoring step's (the truth's own masks); a prompt on a held-out
    frame is an :class:`~nerase.io.InputError`. ``depth`` / ``depth_dir``: the depth a prompt's
    mask is lifted and propagated with (:func:`~nerase.scene.open_scene`); the report says which.
    """
    if dilation_px < 0:
        raise ValueError(f"dilation_px must be >= 0, got {dilation_px}")
    t0 = time.perf_counter()
    full = open_scene(scene_dir, depth, depth_dir)
    scene = full.training()
    if prompt:
        _check_prompt_frames(full, scene, prompt)
        masks, source, described = _prompted_masks(scene, prompt, method, segmenter, base_dir)
    else:
        masks, source, described = _provided_masks(scene)
    masks = [_grow(m, dilation_px) for m in masks]
    with atomic_dir(out_dir) as tmp:
        for f, m in zip(scene.frames, masks, strict=True):
            Image.fromarray(m.astype(np.uint8) * 255).save(tmp / f"{f.name}.png")
    contact_sheet([scene.image(i) for i in range(len(scene))], masks, scene.names, sheet)
    seconds = time.perf_counter() - t0
    return {
        "source": source,
        "depth_source": depth,
        "prompt": described,
        "dilation_px": dilation_px,
        "frames": len(masks),
        "held_out_frames_unmasked": len(full) - len(scene),
        "objects": len(prompt) if isinstance(prompt, list) else 1,
        "coverage": [float(m.mean()) for m in masks],
        "seconds": seconds,
        "seconds_per_frame": seconds / max(len(masks), 1),
    }


def _check_prompt_frames(full: Scene, training: Scene, prompt: dict | list[dict]) -> None:
    """A prompt must click a training frame: a held-out one is never read (it may be a photo
    without the object, or a view the removal is scored at)."""
    held = set(full.names) - set(training.names)
    for p in prompt if isinstance(prompt, list) else [prompt]:
        if p.get("frame") in held:
            raise InputError(
                f"{full.root}: the prompt's frame {p['frame']} is a held-out frame (holdout option); held-out "
                "views reach nothing but the scoring: prompt a training frame or change the scene's holdout"
            )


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
