"""Steps ``render_stage1`` / ``render_stage2``: every view of a scene rendered from a trained field,
with images, depth, opacity and per-view metrics against the input photos."""

from __future__ import annotations

import time

import numpy as np
from PIL import Image
from tqdm import tqdm

from nerase.field.appearance import apply_code
from nerase.field.grid import checkpoint_bounds, load_checkpoint
from nerase.field.render import learned_cameras, render_view
from nerase.io import atomic_dir
from nerase.metrics import half_fitted_scores, psnr, ssim
from nerase.rays import Box
from nerase.scene import Scene


def to_u8(a: np.ndarray) -> np.ndarray:
    """Values in [0, 1] (clipped) as 8-bit, as every rendered PNG is written."""
    return np.round(np.clip(a, 0, 1) * 255).astype(np.uint8)


def render_scene_views(scene_dir, checkpoint, out_dir, threads: int | None = None, boxes=None,
                       score: bool = True) -> dict:
    """Render all frames: ``rgb/NAME.png``, ``depth/NAME.npy`` (z-depth in source-world units),
    ``acc/NAME.png`` (opacity, 0-255). Returns per-view PSNR/SSIM against the input images (with
    ``score``; without it, for a field of another scene than the photos show, an edited one, only
    the render times), render times, and means per split. The images are the field's own colours;
    a training view whose appearance code the checkpoint keeps is scored through that code (its
    photo's exposure and white balance as training fitted them: the field's fit), held-out views
    through none, and also through the colour transform fitted on the image's left half and scored
    on its right (``psnr_fitted``, ``ssim_fitted``: :func:`nerase.metrics.half_fitted_scores`),
    beside the right half's plain scores (``psnr_right``, ``ssim_right``: the same pixels)."""
    scene = Scene(scene_dir)
    fld, extra = load_checkpoint(checkpoint, threads=threads)
    near, far = checkpoint_bounds(extra)
    if boxes is None and extra.get("skip_boxes"):  # a stage-two field: nothing was learned inside
        boxes = [Box.from_dict(b) for b in extra["skip_boxes"]]
    codes = extra.get("appearance") or {}  # training images' codes by name (training with appearance)
    views = []
    with atomic_dir(out_dir) as tmp:
        for sub in ("rgb", "depth", "acc"):
            (tmp / sub).mkdir()
        for i, f in enumerate(tqdm(scene.frames, desc="render", mininterval=5.0)):
            t0 = time.perf_counter()
            out = render_view(fld, scene, i, near, far, boxes=boxes, **learned_cameras(extra))
            seconds = time.perf_counter() - t0
            Image.fromarray(to_u8(out["rgb"])).save(tmp / "rgb" / f"{f.name}.png")
            np.save(tmp / "depth" / f"{f.name}.npy", (out["depth"] / scene.scale).astype(np.float32))
            Image.fromarray(to_u8(out["acc"])).save(tmp / "acc" / f"{f.name}.png")
            view = {"name": f.name, "split": f.split, "mean_acc": float(out["acc"].mean()), "seconds": seconds}
            if score:
                gt = scene.image(i)
                code = codes.get(f.name)
                seen = out["rgb"] if code is None else np.clip(apply_code(out["rgb"], code), 0.0, 1.0)
                view.update(psnr=psnr(seen, gt), ssim=ssim(seen, gt), appearance=code is not None)
                if f.split == "eval":  # fair to appearance codes and exposure drift: the colour
                    # transform fitted on the left half, scored on the right
                    fair = half_fitted_scores(np.clip(out["rgb"], 0.0, 1.0), gt)
                    view.update(psnr_fitted=fair["psnr"], ssim_fitted=fair["ssim"],
                                psnr_right=fair["psnr_plain"], ssim_right=fair["ssim_plain"])
            views.append(view)
    summary = {}
    keys = ("psnr", "ssim", "seconds") if score else ("seconds",)
    for split in ("train", "eval"):
        vs = [v for v in views if v["split"] == split]
        if vs:
            summary[split] = {k: float(np.mean([v[k] for v in vs])) for k in keys}
            if score and split == "eval":
                summary[split].update({k: float(np.mean([v[k] for v in vs]))
                                       for k in ("psnr_fitted", "ssim_fitted", "psnr_right", "ssim_right")})
    return {"checkpoint": str(checkpoint), "views": views, "summary": summary,
            "image_size": [scene.frames[0].width, scene.frames[0].height] if scene.frames else None}
