"""Step ``removal_metrics``: object-free images against the truth, in the SPIn-NeRF protocol.

For every frame that has a true object-free view (the simulator's ``gt/removed_all``; a real
benchmark's views captured without the object): PSNR and SSIM of the whole image, and PSNR inside
the object's mask (the filled region, where the methods differ). Rows per method and frame, and a
summary per method (means over frames; ``masked_psnr`` pools the squared error of all masked pixels
of all frames, so frames where the object is small do not weigh as much as the rest).

Temporal consistency of the fill (``flicker``): between consecutive frames i, i+1 the filled region
of frame i is warped into frame i+1 by the support plane's homography (the fill lies on the plane
where the object stood) and the mean absolute colour difference is taken over the pixels inside
both masks where that warp is valid: where the true object-free views themselves agree through it
(within :data:`FLICKER_VALID`; elsewhere the surface behind is not the plane, or is seen from one
side only). Lower is steadier (0-1 colour scale); per-frame 2D inpainting flickers because nothing
ties its frames together. ``flicker_truth`` is the truth's own value on the same pixels (resampling).
Where flicker cannot be computed, the summary says why in ``flicker_reason`` (and the step logs it):
no support plane (``geometry.plane: none``; no ``flicker`` key then), or no valid pixel in any
consecutive pair (``flicker`` NaN: fewer than two frames, masks that do not overlap through the
warp, or true views that disagree through it everywhere).
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.camera import plane_homography
from nerase.geometry.records import load_plane
from nerase.inpaint.carry import warp_patch
from nerase.io import InputError, read_json, write_json
from nerase.metrics import psnr, ssim
from nerase.scene import Scene, load_masks

log = logging.getLogger("nerase.removal")


def load_images(folder: str | Path, names: list[str]) -> list[np.ndarray]:
    out = []
    for n in names:
        p = Path(folder) / f"{n}.png"
        if not p.is_file():
            raise InputError(f"{p}: image missing for frame {n}")
        out.append(np.asarray(Image.open(p).convert("RGB"), np.float32) / 255.0)
    return out


def frame_scores(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> dict:
    err = (pred.astype(np.float64) - truth.astype(np.float64)) ** 2
    return {
        "psnr": psnr(pred, truth),
        "ssim": ssim(pred, truth),
        "masked_psnr": psnr(pred, truth, mask) if mask.any() else float("nan"),
        "masked_se": float(err[mask].sum()),
        "masked_n": int(mask.sum()) * pred.shape[2],
    }


#: A pixel counts for flicker where the truth's own plane-warped difference is below this (0-1 scale).
FLICKER_VALID = 0.04


def _plane_warped_diffs(scene: Scene, images: list[np.ndarray], masks: list[np.ndarray], normal, offset: float):
    """Per consecutive pair: |I_{i+1} - H_i(I_i)| (HxW, mean over channels) and the pixels inside both masks."""
    for i in range(len(scene) - 1):
        a, b = scene.frames[i], scene.frames[i + 1]
        H = plane_homography(a.K, a.c2w, b.K, b.c2w, normal, offset)
        warped = warp_patch(images[i], H, (b.width, b.height))
        wm = warp_patch(masks[i].astype(np.float32), H, (b.width, b.height), border=0.0) > 0.99
        yield np.abs(warped - images[i + 1]).mean(axis=2), wm & masks[i + 1]


def flicker(scene: Scene, images: list[np.ndarray], masks: list[np.ndarray], normal, offset: float,
            truth_diffs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """(method, truth) mean plane-warped frame-to-frame difference over the valid filled pixels;
    ``truth_diffs``: ``list(_plane_warped_diffs(...))`` of the true object-free views (the same for every method)."""
    num = den = tnum = 0.0
    for (d, both), (dt, _) in zip(_plane_warped_diffs(scene, images, masks, normal, offset), truth_diffs, strict=True):
        valid = both & (dt < FLICKER_VALID)
        num += float(d[valid].sum())
        tnum += float(dt[valid].sum())
        den += int(valid.sum())
    return (num / den, tnum / den) if den else (float("nan"), float("nan"))


def flicker_unavailable(n_frames: int, truth_diffs: list[tuple[np.ndarray, np.ndarray]] | None,
                        no_plane: str | None = None) -> str | None:
    """Why :func:`flicker` has no pixel to average over (the same for every method: the valid
    pixels depend on the masks and the truth alone), or None when it has some; ``truth_diffs``
    None: there is no plane (``no_plane``: why, e.g. ``plane.json``'s reason)."""
    if truth_diffs is None:
        return f"no support plane ({no_plane or 'none given'}): the fill cannot be warped between frames"
    if n_frames < 2:
        return f"{n_frames} frame(s) scored: no consecutive pair to compare"
    if not any(both.any() for _, both in truth_diffs):
        return (f"no consecutive pair of the {n_frames} scored frames has mask pixels that overlap through "
                "the plane homography")
    if not any((both & (dt < FLICKER_VALID)).any() for dt, both in truth_diffs):
        return (f"on every overlapping mask pixel of every consecutive pair the true object-free views differ "
                f"by {FLICKER_VALID} or more through the plane warp (the surface there is not the plane)")
    return None


def removal_table(scene: Scene, truth: list[np.ndarray], masks: list[np.ndarray], methods: dict[str, list[np.ndarray]],
                  plane: tuple[np.ndarray, float] | None = None,
                  no_plane: str | None = None) -> tuple[list[dict], dict]:
    """Rows (method, frame, scores) and a summary per method; ``plane`` (normal, offset) enables
    flicker. Where flicker cannot be computed every method's summary gets ``flicker_reason``
    (:func:`flicker_unavailable`; ``no_plane``: why there is no plane), logged once as a warning."""
    rows, summary = [], {}
    truth_diffs = list(_plane_warped_diffs(scene, truth, masks, *plane)) if plane else None
    why = flicker_unavailable(len(scene), truth_diffs, no_plane)
    if why:
        log.warning("flicker not computed: %s", why)
    for name, images in methods.items():
        scores = []
        for f, img, gt, m in zip(scene.frames, images, truth, masks, strict=True):
            s = frame_scores(img, gt, m)
            scores.append(s)
            rows.append({"method": name, "frame": f.name, "split": f.split,
                         **{k: v for k, v in s.items() if k not in ("masked_se", "masked_n")}})
        se = sum(s["masked_se"] for s in scores)
        n = sum(s["masked_n"] for s in scores)
        summary[name] = {
            "psnr": float(np.mean([s["psnr"] for s in scores])),
            "ssim": float(np.mean([s["ssim"] for s in scores])),
            "masked_psnr": float(10 * np.log10(1.0 / max(se / max(n, 1), 1e-12))) if n else float("nan"),
            "frames": len(scores),
        }
        if plane:
            summary[name]["flicker"], summary[name]["flicker_truth"] = flicker(scene, images, masks, *plane, truth_diffs)
        if why:
            summary[name]["flicker_reason"] = why
    return rows, summary


def score_removal(scene_dir: str | Path, masks_dir: str | Path, geometry_dir: str | Path, truth_dir: str | Path,
                  labels: list[str], folders: list[str], held_out: bool, out_csv: str | Path,
                  out_json: str | Path) -> dict:
    """The ``removal_metrics`` step: every method's images (``folders``, named ``labels``) scored
    against the true object-free views in ``truth_dir``; ``held_out`` (a real benchmark): the scene's
    held-out frames are the photos without the object and only they are scored. Writes the rows to
    ``out_csv`` and the summary to ``out_json``; returns the summary per method."""
    scene = Scene(scene_dir)
    # the object's own masks (as the mask step wrote them) decide the scored region
    masks = load_masks(scene, masks_dir, strict=True)
    if held_out:  # a real benchmark: the held-out frames are photos without the object
        idx = scene.indices("eval")
        if not idx:
            raise InputError(f"{scene_dir}: removal_truth held_out but the scene holds no frame out")
        scene, masks = scene.subset(idx), [masks[i] for i in idx]
    names = scene.names
    truth = load_images(truth_dir, names)
    methods = {}
    for label, folder in zip(labels, folders, strict=True):
        methods[label] = load_images(folder, names)
    plane = load_plane(f"{geometry_dir}/plane.json")
    pl = (plane.normal, plane.offset) if plane else None
    no_plane = None if plane else read_json(f"{geometry_dir}/plane.json").get("reason")
    rows, summary = removal_table(scene, truth, masks, methods, plane=pl, no_plane=no_plane)
    with open(out_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_json(out_json, {"methods": summary, "truth": str(truth_dir),
                          "protocol": "held-out object-free photos" if held_out else "simulator",
                          "frames": names})
    for k, v in summary.items():
        log.info("%-22s PSNR %.2f  SSIM %.3f  masked PSNR %.2f  flicker %.4f", k, v["psnr"], v["ssim"],
                 v["masked_psnr"], v.get("flicker", float("nan")))
    return summary
