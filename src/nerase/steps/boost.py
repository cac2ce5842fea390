"""Step ``boost``: NeRF This! boosting of a scene's stage-one field (:mod:`nerase.boost.loop`), with
its control, and everything a reader checks it by.

Writes into one folder (whole or not at all):

* ``field.pt`` / ``control.pt``: the boosted field and the control (the same field trained as
  long on the photos alone);
* ``cameras.json``: every walked camera (training and evaluation walks; pose in the normalized
  scene and in the capture's world units, intrinsics, size, the frame it was walked from, or why
  the walk was skipped) and ``cameras.png``, a top and a side view of them with the capture's;
* ``sheet.png``: per walked training view its first render, accumulation map, mask (tinted) and
  inpainted target;
* ``checkpoints.csv``: the accumulation ratio and mean opacity of every walked evaluation view at
  every checkpoint of both runs (the paper's Table 1, plus the control); ``heldout.csv``: the
  held-out photos' PSNR / SSIM at the same checkpoints; ``checkpoints.png``: both, plotted;
* ``renders/{boosted,control}/{rgb,acc}/evalNN.png``: the walked evaluation views rendered by the
  final fields (the accumulation rule measures these, ``boost.boosted`` / ``boost.control``);
* ``report.json``: the summary (:func:`nerase.boost.loop.summary`) and the timings.
"""

from __future__ import annotations

import csv
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.boost.loop import BoostConfig, BoostResult, run_boost, summary
from nerase.field.config import TrainConfig
from nerase.field.device import field_on_device
from nerase.field.grid import VoxelField, load_checkpoint, save_checkpoint
from nerase.field.render import render_camera
from nerase.inpaint.backends import OnnxInpainter
from nerase.io import InputError, atomic_dir, write_json
from nerase.masks.sheet import contact_sheet
from nerase.scene import Scene
from nerase.steps.render import to_u8

log = logging.getLogger("nerase.boost")


def boost_config(options: dict | None) -> tuple[BoostConfig, str | None]:
    """The config's ``boost`` options as a :class:`BoostConfig`, and the path of the user's ONNX
    inpainting model (``model``; None without)."""
    opts = dict(options or {})
    model_path = opts.pop("model", None)
    try:
        return BoostConfig.from_options(opts), model_path
    except (TypeError, ValueError) as exc:
        raise InputError(f"config boost: {exc}") from None


def start_field(checkpoint: str | Path, device: str = "auto", threads: int | None = None):
    """A stage-one checkpoint's field (on ``device``), the training options it was trained with, and
    the checkpoint's other records."""
    start, extra = load_checkpoint(checkpoint, threads=threads)
    if "train_config" not in extra:
        raise InputError(f"{checkpoint}: no train_config in the checkpoint (not a field training wrote?)")
    if extra.get("rig_offset"):
        raise InputError(f"{checkpoint}: the field was trained with the colour camera's offset (rig_offset), which "
                         "boosting's walked views do not follow; train stage one with field.rig_offset: off to boost it")
    known = TrainConfig.__dataclass_fields__
    train_cfg = TrainConfig(**{k: v for k, v in extra["train_config"].items() if k in known})
    train_cfg.device, train_cfg.threads = device, threads
    return field_on_device(start, train_cfg), train_cfg, extra


def boost_scene(scene_dir: str | Path, checkpoint: str | Path, out_dir: str | Path, options: dict | None,
                seed: int = 0, device: str = "auto", threads: int | None = None, progress: bool = True) -> dict:
    """Boost ``checkpoint``'s field on ``scene_dir`` with the config's ``boost`` ``options``
    (``model``: a user's ONNX inpainting model for ``inpaint: onnx``; ``seed``, the config's, is
    added to the boost's own); write ``out_dir``."""
    cfg, model_path = boost_config(options)
    cfg = replace(cfg, seed=cfg.seed + seed)
    model = None
    if cfg.inpaint == "onnx":
        if not model_path:
            raise InputError("boost inpaint onnx needs boost.model: the path of an inpainting .onnx file")
        model = OnnxInpainter(model_path, threads=threads or 0)
    scene = Scene(scene_dir)
    start, train_cfg, extra = start_field(checkpoint, device, threads)
    t0 = time.perf_counter()
    try:
        result = run_boost(scene, start, train_cfg, cfg, model, progress)
    except ValueError as exc:
        raise InputError(f"{checkpoint} on {scene_dir}: {exc}") from None
    total = time.perf_counter() - t0
    report = summary(result, cfg)
    report.update(checkpoint=str(checkpoint), total_seconds=total, scene=scene.meta.get("scene"),
                  heldout_views=len(scene.indices("eval")))
    with atomic_dir(out_dir) as tmp:
        ckpt_extra = {k: v for k, v in extra.items() if k not in ("report", "pose_corrections", "appearance")}
        for label, fld in (("boosted", result.boosted), ("control", result.control)):
            save_checkpoint(tmp / ("field.pt" if label == "boosted" else "control.pt"), _cpu(fld, threads),
                            {**ckpt_extra, "boost": {"run": label, "steps": result.reports[label]["steps"]}})
            _render_set(fld, result, tmp / "renders" / label, train_cfg)
        write_json(tmp / "cameras.json", _cameras(result, scene))
        cameras_picture(result, scene, tmp / "cameras.png")
        _sheet(result, tmp / "sheet.png")
        rows = [r for h in result.hooks.values() for r in h.rows]
        _write_csv(tmp / "checkpoints.csv", rows, ["run", "step", "view", "ratio", "mean"])
        held = [r for h in result.hooks.values() for r in h.heldout]
        _write_csv(tmp / "heldout.csv", held, ["run", "step", "psnr", "ssim"])
        checkpoint_plot(rows, held, tmp / "checkpoints.png", cfg.mask.threshold)
        write_json(tmp / "report.json", report)
    return report


def _cpu(fld, threads):
    """The field as the CPU kernels' :class:`~nerase.field.grid.VoxelField` (checkpoints are read by it)."""
    return fld if isinstance(fld, VoxelField) else VoxelField.from_state(fld.state(), threads=threads)


def _render_set(fld, result: BoostResult, folder: Path, cfg: TrainConfig) -> None:
    for sub in ("rgb", "acc"):
        (folder / sub).mkdir(parents=True)
    for v in result.eval_views:
        if v.c2w is None:
            continue
        out = render_camera(fld, v.K, v.c2w, v.width, v.height, cfg.near, cfg.far)
        Image.fromarray(to_u8(out["rgb"])).save(folder / "rgb" / f"{v.name}.png")
        Image.fromarray(to_u8(out["acc"])).save(folder / "acc" / f"{v.name}.png")


def _cameras(result: BoostResult, scene: Scene) -> dict:
    wfn = np.asarray(scene.meta["normalization"]["world_from_normalized"], np.float64)
    return {
        "frame": "c2w: camera to normalized scene (OpenCV axes: x right, y down, z forward); c2w_world: the capture's world",
        "walks": [v.record(wfn) for v in result.train_views + result.eval_views],
    }


def _write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _gray(a: np.ndarray) -> np.ndarray:
    return np.repeat(to_u8(a)[..., None], 3, axis=2)


def _sheet(result: BoostResult, path: Path) -> None:
    """Four cells per walked training view: render, accumulation, mask, inpainted target."""
    first = result.hooks["boosted"].first
    images, masks, names = [], [], []
    for v in result.train_views:
        if v.name not in first:
            continue
        f = first[v.name]
        images += [to_u8(f["rgb"]), _gray(f["acc"]), to_u8(f["rgb"]), to_u8(f["target"])]
        masks += [None, None, f["mask"], None]
        names += [f"{v.name} render", "accumulation", "mask", "inpainted"]
    if not images:  # nothing was inserted: the sheet says so with the walked views' renders
        log.warning("no walked view got a target (every mask skipped); the sheet shows none")
        images, masks, names = [np.zeros((16, 16, 3), np.uint8)], [None], ["no targets"]
    contact_sheet(images, masks, names, path, cols=4, thumb_width=200)


def cameras_picture(result: BoostResult, scene: Scene, path: Path) -> None:
    """Top (x-y) and side (x-z) views of the capture's cameras and the walked ones, with lines from
    each walked camera to the frame it came from and short strokes along every viewing direction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    frames = {f.name: f for f in scene.frames}
    cap = np.array([f.c2w for f in scene.frames])
    for ax, (a, b) in zip(axes, ((0, 1), (0, 2)), strict=True):
        for split, colour in (("train", "0.55"), ("eval", "tab:blue")):
            sel = np.array([f.split == split for f in scene.frames])
            if sel.any():
                ax.scatter(cap[sel, a, 3], cap[sel, b, 3], s=10, c=colour, label=f"capture ({split})")
        for vs, colour, label in ((result.train_views, "tab:orange", "walked (trained on)"),
                                  (result.eval_views, "tab:green", "walked (scored)")):
            pts = [v for v in vs if v.c2w is not None]
            if not pts:
                continue
            c = np.array([v.c2w for v in pts])
            ax.scatter(c[:, a, 3], c[:, b, 3], s=22, c=colour, marker="^", label=label)
            for v in pts:
                src = frames[v.source].c2w[:3, 3]
                ax.plot([src[a], v.c2w[a, 3]], [src[b], v.c2w[b, 3]], c=colour, lw=0.7)
                tip = v.c2w[:3, 3] + 0.12 * v.c2w[:3, 2]
                ax.plot([v.c2w[a, 3], tip[a]], [v.c2w[b, 3], tip[b]], c=colour, lw=1.2)
        ax.plot([-1, 1, 1, -1, -1], [-1, -1, 1, 1, -1], c="0.8", lw=0.8, ls="--")
        ax.set_xlabel("xyz"[a])
        ax.set_ylabel("xyz"[b])
        ax.set_aspect("equal")
        ax.set_title(f"{'top' if b == 1 else 'side'} view ({'xyz'[a]}-{'xyz'[b]}, normalized scene)")
    axes[0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def checkpoint_plot(rows: list[dict], held: list[dict], path: Path, threshold: float) -> None:
    """Left: every walked evaluation view's accumulation ratio against the step (boosted solid,
    control dashed) and their means; right: the held-out photos' PSNR against the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    views = sorted({r["view"] for r in rows})
    cmap = plt.get_cmap("tab10")
    for run, ls in (("boosted", "-"), ("control", "--")):
        for k, v in enumerate(views):
            pts = sorted((r["step"], r["ratio"]) for r in rows if r["run"] == run and r["view"] == v)
            if pts:
                axes[0].plot(*zip(*pts, strict=True), ls=ls, c=cmap(k % 10), lw=0.9, label=v if run == "boosted" else None)
        steps = sorted({r["step"] for r in rows if r["run"] == run})
        if steps:
            mean = [np.mean([r["ratio"] for r in rows if r["run"] == run and r["step"] == s]) for s in steps]
            axes[0].plot(steps, mean, ls=ls, c="k", lw=2.2, label=f"mean ({run})")
        hp = sorted((r["step"], r["psnr"]) for r in held if r["run"] == run)
        if hp:
            axes[1].plot(*zip(*hp, strict=True), ls=ls, c="k", marker="o", label=run)
    axes[0].set_xlabel("steps after the starting field")
    axes[0].set_ylabel(f"accumulation ratio (opacity >= {threshold})")
    axes[0].set_title("walked evaluation views: boosted (solid) vs control (dashed)")
    axes[0].legend(fontsize=6, ncol=2)
    axes[1].set_xlabel("steps after the starting field")
    axes[1].set_ylabel("held-out PSNR (dB)")
    axes[1].set_title("the capture's held-out photos")
    if held:
        axes[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

