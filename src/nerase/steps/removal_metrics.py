"""Step ``removal_metrics``: object-free images against the truth, in the SPIn-NeRF protocol.

Two protocols (``SceneSpec.truth_kind``), each scoring only what the pipeline never saw:

``simulator``
    The simulator's true object-free views (``gt/removed/OBJECT`` or ``gt/removed_all``) at every
    frame, scored inside the simulator's TRUE object masks (``gt/masks/OBJECT``, the removed
    objects' pixels united; not the pipeline's own masks, which decide what was erased and are
    dilated). The erased frames exist for the training frames only (held-out frames reach no step
    but this one); the stage-two fields are scored at every frame, and the summary gives the
    training and the held-out views apart (``splits``).
``held_out``
    A real benchmark laid out as SPIn-NeRF's: the held-out photos were taken without the object.
    Only they are scored (stage-two renders at their cameras), inside the benchmark's own test
    masks when the capture has them (scene option ``test_mask_folder``, the imported held-out
    frames' masks); without them inside the projection of the geometry step's occupancy (voted
    from the training frames' masks alone), and the summary says which (``mask_source``).

Per frame: PSNR and SSIM of the whole image, PSNR inside the mask (the filled region, where the
methods differ), SSIM over the mask's bounding box (``box_ssim``: the fill's structure and seam,
not diluted by the rest of the image) and the texture ratio inside the mask (``texture_ratio``: the
fill's luminance gradient energy over the truth's, where the truth is textured,
:func:`~nerase.metrics.texture_sums`; masked PSNR rewards a smear, this does not: 0 is a smear, 1
the truth's texture, above 1 noise or seams). The summary pools the squared error of all masked
pixels of all frames for ``masked_psnr`` (frames where the object is small do not weigh as much as
the rest) and the gradient energies for ``texture_ratio``, with ``texture_distance`` = |ratio - 1|
(a smear and as much noise score alike) and ``texture_px`` (the textured pixels it was taken on);
``box_ssim`` is the mean over the frames.

Temporal consistency (``flicker``, simulator only): for consecutive scored frames a, b the method's
frame a is warped into frame b by the homography of the TRUE support plane between the TRUE
cameras (``gt/scene.json``, ``gt/cameras.json``: nothing the pipeline estimated, so no method is
consistent by construction), and its change ``e = H(I_a) - I_b`` is compared with the truth's own
``e* = H(T_a) - T_b`` (resampling, shading, exposure drift): ``flicker`` is the mean of
``|e - e*|`` over the colour channels and the valid pixels, 0 for the truth itself and large for
a fill that is consistent through any other plane, or not at all. Valid pixels are chosen by
geometry alone, never by colour: inside the true masks of both frames (frame a's warped), where
the pixel's ray meets the support plane inside the support's extent before any object that stays
in the scene. ``flicker_truth`` (the mean of ``|e*|``) and ``flicker_raw`` (of ``|e|``) are given
too, and ``flicker_px`` (the valid pixels counted). Where flicker cannot be computed the summary
says why in ``flicker_reason`` (and the step logs it): a real benchmark (no true plane), fewer
than two frames, or no valid pixel in any pair.
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.camera import camera_rays, plane_homography
from nerase.geometry.ply import read_ply_points
from nerase.inpaint.carry import warp_patch
from nerase.io import InputError, read_json, write_json
from nerase.masks.reanchor import hull_masks
from nerase.metrics import box_ssim, pooled_texture_ratio, psnr, ssim, texture_sums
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


def frame_scores(pred: np.ndarray, truth: np.ndarray, mask: np.ndarray, shadow: np.ndarray | None = None) -> dict:
    """One frame's scores: PSNR and SSIM of the whole image, PSNR and SSIM over the mask's bounding
    box (``box_ssim``), the texture ratio inside the mask (``texture_ratio``, fill over truth where
    the truth is textured) and the sums the summary pools (``masked_se``, ``masked_n``,
    ``texture_fill``, ``texture_truth``, ``texture_px``). ``shadow``: the pixels outside the mask
    whose shading the removed objects' shadows changed (the simulator's ``gt/shadow_masks``): their
    PSNR too (``shadow_psnr``, and the sums ``shadow_se``, ``shadow_n``): whether the cast shadow
    went with the object."""
    err = (pred.astype(np.float64) - truth.astype(np.float64)) ** 2
    fill, true, px = texture_sums(pred, truth, mask)
    extra = {}
    if shadow is not None:
        sh = shadow & ~mask
        extra = {"shadow_psnr": psnr(pred, truth, sh) if sh.any() else float("nan"),
                 "shadow_se": float(err[sh].sum()), "shadow_n": int(sh.sum()) * pred.shape[2]}
    return {
        "psnr": psnr(pred, truth),
        "ssim": ssim(pred, truth),
        "masked_psnr": psnr(pred, truth, mask) if mask.any() else float("nan"),
        "box_ssim": box_ssim(pred, truth, mask),
        "texture_ratio": pooled_texture_ratio(fill, true, px),
        "masked_se": float(err[mask].sum()),
        "masked_n": int(mask.sum()) * pred.shape[2],
        "texture_fill": fill,
        "texture_truth": true,
        "texture_px": px,
        **extra,
    }


#: Per-frame sums the summary pools; not written as rows.
POOLED = ("masked_se", "masked_n", "texture_fill", "texture_truth", "texture_px", "shadow_se", "shadow_n")


@dataclass
class PlaneViews:
    """The true cameras and support plane of a simulated capture, for :func:`flicker`: per frame
    name ``K``, ``c2w`` (world shifted to the plane's origin, for conditioning far from the world
    origin) and ``valid`` (where the true object-free view shows the support plane inside the
    removed objects' true mask)."""

    normal: np.ndarray
    offset: float
    K: dict[str, np.ndarray]
    c2w: dict[str, np.ndarray]
    valid: dict[str, np.ndarray]


@dataclass
class Truth:
    """What the removal is scored against: per frame name the true object-free image and the
    mask scored inside, where the mask came from, and the true plane views (None: no flicker,
    ``no_flicker`` says why)."""

    names: list[str]
    images: dict[str, np.ndarray]
    masks: dict[str, np.ndarray]
    mask_source: str
    plane: PlaneViews | None = None
    no_flicker: str | None = None
    split: dict[str, str] = field(default_factory=dict)
    #: per frame the pixels the removed objects' shadows darken (the simulator's, where it has
    #: them: ``gt/shadow_masks``); None: not scored
    shadows: dict[str, np.ndarray] | None = None


def _ray_box_entry(o: np.ndarray, d: np.ndarray, box: dict) -> np.ndarray:
    """Distance along rays (o, d: [N, 3]) at which each enters the oriented ``box`` (inf: misses)."""
    axes = np.asarray(box["axes"], float)
    half = np.asarray(box["half_extents"], float)
    lo_o = (o - np.asarray(box["center"], float)) @ axes.T
    ld = d @ axes.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - lo_o) / ld
        t2 = (half - lo_o) / ld
    tmin = np.where(np.abs(ld) < 1e-15, np.where(np.abs(lo_o) <= half, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(np.abs(ld) < 1e-15, np.where(np.abs(lo_o) <= half, np.inf, -np.inf), np.maximum(t1, t2))
    enter, leave = tmin.max(axis=1), tmax.min(axis=1)
    return np.where((enter <= leave) & (leave > 0), np.maximum(enter, 0.0), np.inf)


def plane_visible(K: np.ndarray, c2w: np.ndarray, width: int, height: int, plane: dict,
                  kept_boxes: list[dict]) -> np.ndarray:
    """Pixels whose ray meets the true support plane (``gt/scene.json`` ``plane``, world shifted
    to its origin) in front of the camera, inside the support's extent, before any kept object's
    box: where the true object-free view shows the support plane."""
    o, d, _ = camera_rays(K, c2w, width, height, dtype=np.float64)
    n = np.asarray(plane["normal"], float)
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(o @ n) / denom  # the plane through the origin (shifted world)
    ok = np.isfinite(t) & (t > 0)
    hit = o + np.where(ok, t, 0.0)[:, None] * d
    half = np.asarray(plane["support_half_size"], float)
    ok &= (np.abs(hit @ np.asarray(plane["u_axis"], float)) <= half[0])
    ok &= (np.abs(hit @ np.asarray(plane["v_axis"], float)) <= half[1])
    for b in kept_boxes:
        ok &= ~(_ray_box_entry(o, d, b) < t)
    return ok.reshape(height, width)


def simulator_truth(scene: Scene, gt_dir: str | Path, truth_folder: str, removed: list[str]) -> Truth:
    """Every frame's true object-free view (``gt_dir/truth_folder``), the removed objects' true
    masks united (``gt_dir/masks/OBJECT``), and the true plane views for flicker."""
    gt_dir = Path(gt_dir)
    names = scene.names
    images = load_images(gt_dir / truth_folder, names)
    masks = None
    for obj in removed:
        ms = load_masks(scene, gt_dir / "masks" / obj)
        missing = [n for n, m in zip(names, ms, strict=True) if m is None]
        if missing:
            raise InputError(f"{gt_dir / 'masks' / obj}: no true mask for frame(s) {', '.join(missing)}")
        masks = ms if masks is None else [a | b for a, b in zip(masks, ms, strict=True)]
    for f, img in zip(scene.frames, images, strict=True):
        if img.shape[:2] != (f.height, f.width):
            raise InputError(f"{gt_dir / truth_folder}/{f.name}.png: truth is {img.shape[1]}x{img.shape[0]}, "
                             f"the imported frame {f.width}x{f.height} (score at the capture's own resolution)")
    meta = read_json(gt_dir / "scene.json")
    plane = meta["plane"]
    origin = np.asarray(plane["origin"], float)
    kept = [{**o["box"], "center": np.asarray(o["box"]["center"], float) - origin}
            for o in meta["objects"] if o["name"] not in removed]
    cams = {c["name"]: c for c in read_json(gt_dir / "cameras.json")["frames"]}
    views = PlaneViews(np.asarray(plane["normal"], float), 0.0, {}, {}, {})
    for f, m in zip(scene.frames, masks, strict=True):
        c = cams[f.name]
        sx, sy = f.width / c["width"], f.height / c["height"]
        K = np.array([[c["fx"] * sx, 0.0, (c["cx"] + 0.5) * sx - 0.5], [0.0, c["fy"] * sy, (c["cy"] + 0.5) * sy - 0.5],
                      [0.0, 0.0, 1.0]])
        c2w = np.asarray(c["c2w"], float).copy()
        c2w[:3, 3] -= origin
        views.K[f.name], views.c2w[f.name] = K, c2w
        views.valid[f.name] = m & plane_visible(K, c2w, f.width, f.height, plane, kept)
    shadows = None
    if all((gt_dir / "shadow_masks" / obj).is_dir() for obj in removed):
        shadows = {n: np.zeros(m.shape, bool) for n, m in zip(names, masks, strict=True)}
        for obj in removed:
            for n, m in zip(names, load_masks(scene, gt_dir / "shadow_masks" / obj), strict=True):
                if m is not None:
                    shadows[n] |= m
    return Truth(names, dict(zip(names, images, strict=True)), dict(zip(names, masks, strict=True)),
                 f"the simulator's true masks of {', '.join(removed)}", plane=views,
                 split={f.name: f.split for f in scene.frames}, shadows=shadows)


def held_out_truth(scene: Scene, geometry_dir: str | Path) -> Truth:
    """The held-out (object-free) photos, inside the benchmark's own test masks (every held-out
    frame's imported mask), else inside the projection of the geometry step's occupancy."""
    idx = scene.indices("eval")
    if not idx:
        raise InputError(f"{scene.root}: removal_truth held_out but the scene holds no frame out")
    held = scene.subset(idx)
    names = held.names
    given = [held.mask(i) for i in range(len(held))]
    if all(m is not None for m in given):
        masks, source = given, "the benchmark's test masks (test_mask_folder)"
    elif any(m is not None for m in given):
        missing = [n for n, m in zip(names, given, strict=True) if m is None]
        raise InputError(f"{scene.root}: held-out frame(s) {', '.join(missing)} have no test mask while others do")
    else:
        box = read_json(Path(geometry_dir) / "box.json")
        pts = scene.to_normalized(read_ply_points(Path(geometry_dir) / "occupancy.ply"))
        masks = hull_masks(held, pts, float(box["voxel"]))
        source = "the projection of the geometry step's occupancy (voted from the training frames' masks)"
        log.warning("no test masks in %s: scoring inside %s", scene.root, source)
    images = [held.image(i).astype(np.float32) / 255.0 for i in range(len(held))]
    return Truth(names, dict(zip(names, images, strict=True)), dict(zip(names, masks, strict=True)), source,
                 no_flicker="a real benchmark has no true support plane or cameras to warp with",
                 split={n: "eval" for n in names})


def _truth_pair(truth: Truth, a: str, b: str, pairs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The true plane's homography from frame ``a`` to ``b``, the truth's own change through it and
    the valid pixels of ``b``; computed once per pair (``pairs``: the cache of one scoring)."""
    if (a, b) not in pairs:
        v = truth.plane
        H = plane_homography(v.K[a], v.c2w[a], v.K[b], v.c2w[b], v.normal, v.offset)
        h, w = truth.images[b].shape[:2]
        e_t = warp_patch(truth.images[a], H, (w, h)) - truth.images[b]
        valid = (warp_patch(v.valid[a].astype(np.float32), H, (w, h), border=0.0) > 0.99) & v.valid[b]
        pairs[(a, b)] = (H, e_t, valid)
    return pairs[(a, b)]


def flicker(truth: Truth, names: list[str], images: dict[str, np.ndarray], pairs: dict | None = None) -> dict:
    """Flicker of ``images`` (frame name -> image) over the consecutive pairs of ``names``
    (module docstring); the same valid pixels for every method scored on the same frames.
    ``pairs``: the truth's per-pair warps already computed (:func:`_truth_pair`), shared by every
    method of one scoring."""
    pairs = {} if pairs is None else pairs
    num = raw = tnum = 0.0
    den = 0
    for a, b in zip(names[:-1], names[1:], strict=True):
        H, e_t, valid = _truth_pair(truth, a, b, pairs)
        if not valid.any():
            continue
        h, w = e_t.shape[:2]
        e = warp_patch(images[a], H, (w, h)) - images[b]
        num += float(np.abs(e - e_t)[valid].sum())
        raw += float(np.abs(e)[valid].sum())
        tnum += float(np.abs(e_t)[valid].sum())
        den += int(valid.sum()) * e.shape[2]
    if not den:
        return {"flicker": float("nan"), "flicker_truth": float("nan"), "flicker_raw": float("nan"), "flicker_px": 0}
    return {"flicker": num / den, "flicker_truth": tnum / den, "flicker_raw": raw / den,
            "flicker_px": den // images[names[0]].shape[2]}


def flicker_unavailable(truth: Truth, names: list[str]) -> str | None:
    """Why :func:`flicker` has nothing to average over ``names`` (None when it has)."""
    if truth.plane is None:
        return truth.no_flicker
    if len(names) < 2:
        return f"{len(names)} frame(s) scored: no consecutive pair to compare"
    return None


def _summary(truth: Truth, names: list[str], scores: list[dict], images: dict[str, np.ndarray], pairs: dict) -> dict:
    se = sum(s["masked_se"] for s in scores)
    n = sum(s["masked_n"] for s in scores)
    boxed = [s["box_ssim"] for s in scores if np.isfinite(s["box_ssim"])]
    fill, true, px = (sum(s[k] for s in scores) for k in ("texture_fill", "texture_truth", "texture_px"))
    ratio = pooled_texture_ratio(fill, true, px)
    out = {
        "psnr": float(np.mean([s["psnr"] for s in scores])),
        "ssim": float(np.mean([s["ssim"] for s in scores])),
        "masked_psnr": float(10 * np.log10(1.0 / max(se / n, 1e-12))) if n else float("nan"),
        "box_ssim": float(np.mean(boxed)) if boxed else float("nan"),
        "texture_ratio": ratio,
        "texture_distance": abs(ratio - 1.0),
        "texture_px": int(px),
        "frames": len(scores),
    }
    if all("shadow_n" in s for s in scores):
        sse, sn = sum(s["shadow_se"] for s in scores), sum(s["shadow_n"] for s in scores)
        out.update(shadow_psnr=float(10 * np.log10(1.0 / max(sse / sn, 1e-12))) if sn else float("nan"),
                   shadow_px=int(sn // 3))
    why = flicker_unavailable(truth, names)
    if why is None:
        out.update(flicker(truth, names, images, pairs))
        if not out["flicker_px"]:
            why = "no consecutive pair has a pixel inside both true masks where the true view shows the support plane"
    if why:
        out["flicker_reason"] = why
    return out


def removal_table(truth: Truth, methods: dict[str, tuple[list[str], list[np.ndarray]]]) -> tuple[list[dict], dict]:
    """Rows (method, frame, split, scores) and a summary per method: over its frames, and per split
    (``splits``: ``train`` and ``eval`` views apart). ``methods``: label -> (frame names scored,
    their images), the names a subset of ``truth.names`` in scene order."""
    rows, summary, pairs = [], {}, {}  # pairs: the truth's warps, once per consecutive pair
    for name, (names, images) in methods.items():
        by_name = dict(zip(names, images, strict=True))
        scores = {}
        for n in names:
            s = frame_scores(by_name[n], truth.images[n], truth.masks[n],
                             truth.shadows.get(n) if truth.shadows is not None else None)
            scores[n] = s
            rows.append({"method": name, "frame": n, "split": truth.split.get(n, ""),
                         **{k: v for k, v in s.items() if k not in POOLED}})
        summary[name] = _summary(truth, names, [scores[n] for n in names], by_name, pairs)
        splits = {}
        for split in ("train", "eval"):
            sub = [n for n in names if truth.split.get(n) == split]
            if sub:
                splits[split] = _summary(truth, sub, [scores[n] for n in sub], by_name, pairs)
        summary[name]["splits"] = splits
    reasons = {v["flicker_reason"] for v in summary.values() if "flicker_reason" in v}
    for why in sorted(reasons):
        log.warning("flicker not computed: %s", why)
    return rows, summary


def score_removal(scene_dir: str | Path, geometry_dir: str | Path, truth_dir: str | Path, truth_folder: str,
                  removed: list[str], labels: list[str], folders: list[str], outputs: list[str], protocol: str,
                  inputs: dict, out_csv: str | Path, out_json: str | Path) -> dict:
    """The ``removal_metrics`` step: every method's images (``folders``, named ``labels``, each an
    ``erased`` or ``stage2`` output) scored against the truth of ``protocol`` (``simulator``:
    ``truth_dir`` is the simulator's gt folder, ``truth_folder`` the object-free views in it and
    ``removed`` the objects erased; ``held_out``: the scene's held-out photos). Erased frames are
    scored at the training frames (the only ones erased), stage-two renders at every truth frame.
    ``inputs`` says how perfect the pipeline's inputs were (masks, depth, poses), copied to the
    summary. Writes the rows to ``out_csv`` and the summary to ``out_json``; returns the summary
    per method."""
    scene = Scene(scene_dir)
    if protocol == "held_out":
        truth = held_out_truth(scene, geometry_dir)
    elif protocol == "simulator":
        truth = simulator_truth(scene, truth_dir, truth_folder, removed)
    else:
        raise ValueError(f"protocol must be simulator or held_out, got {protocol!r}")
    training = set(scene.training().names)
    methods = {}
    for label, folder, output in zip(labels, folders, outputs, strict=True):
        names = [n for n in truth.names if output == "stage2" or n in training]
        if not names:
            raise InputError(f"{folder}: no frame of this {output} output has a truth to be scored against")
        methods[label] = (names, load_images(folder, names))
    rows, summary = removal_table(truth, methods)
    for label, folder, output in zip(labels, folders, outputs, strict=True):
        summary[label].update(output=output, images=str(folder))  # which field or frames: the summary's budgets
    with open(out_csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_json(out_json, {"methods": summary, "truth": str(truth_dir) if protocol == "simulator" else str(scene_dir),
                          "protocol": "held-out object-free photos" if protocol == "held_out" else "simulator",
                          "mask_source": truth.mask_source, "inputs": inputs, "frames": truth.names,
                          **({"removed": list(removed), "truth_images": str(Path(truth_dir) / truth_folder)}
                             if protocol == "simulator" else {})})
    for k, v in summary.items():
        log.info("%-40s PSNR %.2f  SSIM %.3f  masked PSNR %.2f  box SSIM %.3f  texture %.2f  flicker %.4f (%d frames)",
                 k, v["psnr"], v["ssim"], v["masked_psnr"], v["box_ssim"], v["texture_ratio"],
                 v.get("flicker", float("nan")), v["frames"])
    return summary
