"""NeRF This!'s boosting loop (section 2 and Figure 4): walked views inpainted where the field's
accumulation is low, put into the training set and replaced one by one as training goes on; and the
same field trained as long without them (the control the paper lacks), both scored at checkpoints.

Starting from a trained field (stage one):

1. **Walked views.** ``views`` training cameras, evenly spread over the capture, are walked
   (:func:`nerase.boost.walk.walk`) on the starting field's rendered depth; ``eval_views`` cameras
   walked from the other training frames (another seed) the same way are for scoring only: no
   boosted target is ever made from them or from their frames.
2. **Targets.** At the continuation's first step every walked training view is rendered with the
   field as it is, its low-accumulation mask made (:func:`nerase.boost.masks.low_accumulation_mask`)
   and the render inpainted inside it (:func:`nerase.inpaint.backends.inpaint`, classical by
   default, ONNX for a user's model; ``fills`` fills averaged where the backend can vary, the
   paper's two); the result is a training view of its own (its rays and these colours). A view
   whose mask is skipped (no low accumulation worth painting, a mask over everything) is not
   inserted then. With ``revive`` the space the view's rays cross (``revive_rays``: those the
   field renders empty, or every masked ray) is kept out of the continuation's pruning (``keep``),
   also reopened where stage one pruned it or trained it empty (``open``: raw densities raised to
   the starting field's), or reopened and left to the next pruning (``reopen``): stage one prunes
   the cells its rays weighted little and trains free space empty, where the view's inpainted
   colours would have almost nowhere to become density. The view's rays train at ``weight`` of a
   photo's colour loss, so that where a photo and a walked view see the same space the photo wins.
   What the defaults were measured against: docs/boost.md.
3. **Replacement.** Every ``every`` steps (the paper's 100) the next walked view in turn is
   rendered again with the current field, masked and inpainted, and replaces its earlier target
   (a view whose mask is now skipped leaves the training set until its next turn).
4. **Control.** The same starting field trained for the same number of steps on the photos alone.

Both continue at a constant learning rate, ``lr_ratio`` times the field's starting rates (the
stage-one run ends at ``lr_final_ratio`` of them). Every ``checkpoint_every`` steps (and at the
end) each run records the accumulation ratio and mean opacity of every walked evaluation view and
the held-out PSNR / SSIM of the capture's held-out photos (which nothing here trains on).
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from nerase.boost.masks import MaskConfig, accumulation_stats, low_accumulation_mask
from nerase.boost.walk import WalkConfig, walk
from nerase.camera import camera_rays
from nerase.field.config import TrainConfig
from nerase.field.evaluate import evaluate
from nerase.field.render import render_camera
from nerase.field.train import train
from nerase.inpaint.backends import METHODS, inpaint
from nerase.scene import Scene

log = logging.getLogger("nerase.boost")

#: inpainting backends whose fill can differ between two calls on the same input (a user's ONNX
#: model may sample); the classical ones are deterministic, so one fill is made for them
MAY_VARY = ("onnx",)
#: ``revive`` choices (:class:`BoostConfig`)
REVIVE = ("off", "keep", "open", "reopen")


@dataclass(frozen=True)
class BoostConfig:
    """The boosting loop's constants (config ``boost``)."""

    views: int = 10  # walked training views (each a synthetic training image)
    eval_views: int = 10  # walked views scored at every checkpoint, never trained on
    steps: int = 1000  # training steps after the starting field, boosted and control alike
    every: int = 100  # steps between two target replacements (the paper's 100)
    checkpoint_every: int = 200  # steps between two checkpoint-table rows
    lr_ratio: float = 0.1  # the continuation's constant learning rates against the field's starting ones
    inpaint: str = "telea"  # a backend of nerase.inpaint.backends
    radius: int = 5  # inpainting radius (telea / ns)
    fills: int = 2  # fills averaged where the backend can vary (MAY_VARY); the paper averages two
    #: which pixels of a walked view train: ``all`` (the paper: the whole inpainted image, the field's
    #: own render outside the mask included) or ``masked`` (the inpainted pixels alone)
    pixels: str = "all"
    #: the colour loss weight of a walked view's rays against a photo's 1 (the paper: 1). Below 1
    #: the photos win where both see the same space; the space only walked views see learns at
    #: much the same pace, as Adam scales each parameter's steps by its own gradients
    weight: float = 0.3
    #: the space a walked view's rays (``revive_rays``) cross when its target is made
    #: (:meth:`nerase.field.grid.VoxelField.revive`): ``off``; ``keep`` kept out of the
    #: continuation's pruning (its rays sample the unseen space with little weight at first, and
    #: pruned cells can never fill); ``open`` reopened where stage one pruned it or trained it empty
    #: (raw densities raised to the starting field's) and kept; ``reopen`` reopened, then judged by
    #: the next pruning like any cell (what the view has not made dense by then is emptied again)
    revive: str = "reopen"
    #: which of a walked view's rays revive the space they cross: ``low`` the masked pixels whose
    #: opacity is below ``mask.threshold`` (the field is empty along them), ``mask`` every masked
    #: pixel (the mask's hull, feathering and growth, and the Laplacian path's smooth areas, take in
    #: pixels the field already renders opaque: the free space in front of their surfaces)
    revive_rays: str = "low"
    seed: int = 0
    walk: WalkConfig = field(default_factory=WalkConfig)
    mask: MaskConfig = field(default_factory=MaskConfig)

    def __post_init__(self) -> None:
        if self.views < 1 or self.eval_views < 1:
            raise ValueError(f"boost views and eval_views must be >= 1, got {self.views}, {self.eval_views}")
        if self.steps < 1 or self.every < 1 or self.checkpoint_every < 1 or self.fills < 1:
            raise ValueError(f"boost steps, every, checkpoint_every and fills must be >= 1, got {self.steps}, "
                             f"{self.every}, {self.checkpoint_every}, {self.fills}")
        if not (math.isfinite(self.lr_ratio) and self.lr_ratio > 0):
            raise ValueError(f"boost lr_ratio must be a positive number, got {self.lr_ratio!r}")
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise ValueError(f"boost weight must be a positive number, got {self.weight!r}")
        if self.revive not in REVIVE:
            raise ValueError(f"boost revive must be one of {', '.join(REVIVE)}, got {self.revive!r}")
        if self.revive_rays not in ("low", "mask"):
            raise ValueError(f"boost revive_rays must be low or mask, got {self.revive_rays!r}")
        if self.pixels not in ("all", "masked"):
            raise ValueError(f"boost pixels must be all or masked, got {self.pixels!r}")
        if self.inpaint not in METHODS:
            raise ValueError(f"boost inpaint must be one of {', '.join(METHODS)}, got {self.inpaint!r}")

    @classmethod
    def from_options(cls, options: dict | None) -> BoostConfig:
        """From the config's ``boost`` mapping (``walk`` and ``mask`` nested); unknown keys are errors."""
        opts = dict(options or {})
        if opts.get("revive") is False:  # YAML reads a bare off as a boolean
            opts["revive"] = "off"
        nested = {"walk": WalkConfig, "mask": MaskConfig}
        for key, kind in nested.items():
            sub = opts.pop(key, None) or {}
            known = {f.name for f in fields(kind)}
            bad = sorted(set(sub) - known)
            if bad:
                raise ValueError(f"unknown boost {key} options: {', '.join(bad)}")
            opts[key] = kind(**sub)
        known = {f.name for f in fields(cls)}
        bad = sorted(set(opts) - known)
        if bad:
            raise ValueError(f"unknown boost options: {', '.join(bad)}")
        return cls(**opts)


@dataclass
class WalkedView:
    """One walked camera (normalized world): where it came from and, with no pose, why."""

    name: str  # walkNN (training) or evalNN
    role: str  # "train" or "eval"
    source: str  # the frame walked from
    K: np.ndarray
    width: int
    height: int
    c2w: np.ndarray | None
    steps: int
    reason: str = ""

    def record(self, world_from_normalized: np.ndarray) -> dict:
        """JSON-ready: the pose in the normalized scene and in the capture's world units."""
        out = {"name": self.name, "role": self.role, "source": self.source, "K": np.asarray(self.K).tolist(),
               "width": self.width, "height": self.height, "walk_steps": self.steps}
        if self.c2w is None:
            return {**out, "c2w": None, "c2w_world": None, "skipped": self.reason}
        world = np.asarray(world_from_normalized, np.float64) @ self.c2w
        scale = np.cbrt(abs(np.linalg.det(world[:3, :3])))
        world[:3, :3] /= scale  # a rotation again: the normalization scales, the camera does not
        return {**out, "c2w": self.c2w.tolist(), "c2w_world": world.tolist()}


def source_frames(train_idx: list[int], n: int, offset: float = 0.0) -> list[int]:
    """``n`` training frames spread evenly over ``train_idx`` (``offset`` in [0, 1): a share of the
    spacing to start late, so another set sits between them); fewer when there are fewer frames."""
    if not train_idx:
        return []
    n = min(n, len(train_idx))
    pos = (np.arange(n) + offset) * len(train_idx) / n
    return sorted({train_idx[int(p) % len(train_idx)] for p in pos})


def walk_views(fld, scene: Scene, frames: list[int], role: str, cfg: WalkConfig, rng: np.random.Generator,
               near: float, far: float) -> list[WalkedView]:
    """Walk from each of ``frames`` on ``fld``'s rendered depth (:func:`nerase.boost.walk.walk`)."""
    out = []
    for k, i in enumerate(frames):
        f = scene.frames[i]

        def render(c2w, f=f):
            return render_camera(fld, f.K, c2w, f.width, f.height, near, far)

        w = walk(f.c2w, f.K, render, cfg, rng)
        name = f"{'walk' if role == 'train' else 'eval'}{k:02d}"
        out.append(WalkedView(name, role, f.name, np.asarray(f.K, np.float64), f.width, f.height, w["c2w"],
                              w["steps"], w["reason"]))
        if w["c2w"] is None:
            log.warning("walked %s view from %s skipped: %s", role, f.name, w["reason"])
    return out


def boosted_target(rgb: np.ndarray, acc: np.ndarray, cfg: BoostConfig, model=None) -> tuple[np.ndarray | None, np.ndarray | None, dict]:
    """Algorithm 2 on one rendered view: ``(target or None, mask or None, info)``. The target is the
    render inpainted inside the low-accumulation mask, ``fills`` fills averaged where the backend
    can vary; ``info`` is the mask's (path, ratio, cover, skip) plus ``fills``."""
    mask, info = low_accumulation_mask(rgb, acc, cfg.mask)
    if mask is None:
        return None, None, info
    n = cfg.fills if cfg.inpaint in MAY_VARY else 1
    fills = [inpaint(rgb, mask, cfg.inpaint, cfg.radius, model) for _ in range(n)]
    info["fills"] = n
    return np.mean(fills, axis=0).astype(np.float32), mask, info


@dataclass
class _Update:
    step: int
    view: str
    inserted: bool
    info: dict
    seconds: float


class BoostHook:
    """The training hook (:func:`nerase.field.train.train`'s ``hook``) of one run: checkpoints, and
    with ``boosting`` the walked views' targets made and replaced."""

    def __init__(self, scene: Scene, train_views: list[WalkedView], eval_views: list[WalkedView], cfg: BoostConfig,
                 train_cfg: TrainConfig, boosting: bool, model=None, label: str = ""):
        self.scene, self.cfg, self.train_cfg, self.boosting, self.model = scene, cfg, train_cfg, boosting, model
        self.label = label or ("boosted" if boosting else "control")
        self.train_views = [v for v in train_views if v.c2w is not None]
        self.eval_views = [v for v in eval_views if v.c2w is not None]
        self.eval_idx = scene.indices("eval")
        self.rows: list[dict] = []  # checkpoint table: one row per (step, view)
        self.heldout: list[dict] = []  # per checkpoint: held-out PSNR / SSIM
        self.updates: list[_Update] = []
        self.first: dict[str, dict] = {}  # per walked view, its first target's pictures (contact sheet)
        self.next_view = 0
        self.steps_seen: set[int] = set()
        self.train_time_at: dict[int, float] = {}

    def _render(self, fld, v: WalkedView) -> dict:
        return render_camera(fld, v.K, v.c2w, v.width, v.height, self.train_cfg.near, self.train_cfg.far)

    def checkpoint(self, fld, step: int) -> None:
        """Record the checkpoint row of ``step`` (once per step)."""
        if step in self.steps_seen:
            return
        self.steps_seen.add(step)
        for v in self.eval_views:
            out = self._render(fld, v)
            s = accumulation_stats(out["acc"], self.cfg.mask.threshold)
            self.rows.append({"run": self.label, "step": step, "view": v.name, "ratio": s["ratio"], "mean": s["mean"]})
        if self.eval_idx:
            self.heldout.append({"run": self.label, "step": step, **evaluate(fld, self.scene, self.eval_idx, self.train_cfg)})
        ratios = [r["ratio"] for r in self.rows if r["step"] == step]
        log.info("%s checkpoint at step %d: walked views' accumulation ratio mean %.4f, min %.4f%s", self.label, step,
                 float(np.mean(ratios)) if ratios else float("nan"), float(np.min(ratios)) if ratios else float("nan"),
                 f", held-out PSNR {self.heldout[-1]['psnr']:.2f} dB" if self.eval_idx else "")

    def _target(self, fld, v: WalkedView, step: int) -> tuple | None:
        t0 = time.perf_counter()
        out = self._render(fld, v)
        target, mask, info = boosted_target(out["rgb"], out["acc"], self.cfg, self.model)
        self.updates.append(_Update(step, v.name, target is not None, info, time.perf_counter() - t0))
        if target is None:
            log.info("%s at step %d: not inserted (%s)", v.name, step, info.get("skip"))
            return None
        if v.name not in self.first:
            self.first[v.name] = {"rgb": out["rgb"], "acc": out["acc"], "mask": mask, "target": target, "step": step}
        o, d, _ = camera_rays(v.K, v.c2w, v.width, v.height)
        rgb = target.reshape(-1, 3)
        keep = mask.reshape(-1)
        if self.cfg.revive != "off":
            rays = keep if self.cfg.revive_rays == "mask" else keep & (out["acc"].reshape(-1) < self.cfg.mask.threshold)
            info["revived_cells"] = fld.revive(o[rays], d[rays], self.train_cfg.near, self.train_cfg.far,
                                               reopen=self.cfg.revive != "keep", keep=self.cfg.revive != "reopen")
        if self.cfg.pixels == "masked":
            return o[keep], d[keep], rgb[keep], self.cfg.weight
        return o, d, rgb, self.cfg.weight

    def __call__(self, fld, step: int) -> dict | None:
        if step % self.cfg.checkpoint_every == 0:
            self.checkpoint(fld, step)
        if not self.boosting or not self.train_views or step >= self.train_cfg.max_steps:
            return None  # (the call after the last step only checkpoints)
        if step == 0:
            made = {v.name: self._target(fld, v, step) for v in self.train_views}
            return {k: t for k, t in made.items() if t is not None} or None
        if step % self.cfg.every == 0:
            v = self.train_views[self.next_view % len(self.train_views)]
            self.next_view += 1
            # a view with nothing left to paint drops its earlier target (made from an older field)
            return {v.name: self._target(fld, v, step)}
        return None


def continuation_config(train_cfg: TrainConfig, cfg: BoostConfig, resolution: int) -> TrainConfig:
    """The training options of a continuation from a ``resolution``^3 field: ``cfg.steps`` steps at
    constant rates ``lr_ratio`` times the starting ones, no time cap, no timed evaluation."""
    return replace(train_cfg, resolution_schedule=[[0, resolution]], max_steps=cfg.steps, max_time_s=math.inf,
                   lr_density=train_cfg.lr_density * cfg.lr_ratio, lr_color=train_cfg.lr_color * cfg.lr_ratio,
                   lr_final_ratio=1.0, eval_at_s=None, eval_every_s=math.inf, seed=train_cfg.seed + cfg.seed,
                   pose_refinement="off", rig_offset="off", appearance=False)


@dataclass
class BoostResult:
    boosted: object  # the boosted field
    control: object  # the control field
    train_views: list[WalkedView]
    eval_views: list[WalkedView]
    hooks: dict[str, BoostHook]
    reports: dict[str, dict]
    walk_seconds: float


def run_boost(scene: Scene, start_field, train_cfg: TrainConfig, cfg: BoostConfig, model=None,
              progress: bool = True) -> BoostResult:
    """Walk, then train the boosted run and the control from copies of ``start_field``."""
    rng = np.random.default_rng(cfg.seed)
    train_idx = scene.indices("train")
    t0 = time.perf_counter()
    sources = source_frames(train_idx, cfg.views)
    rest = [i for i in train_idx if i not in sources]
    if not rest:
        raise ValueError(f"boost: the {len(train_idx)} training frames are all walked for training (views "
                         f"{cfg.views}); evaluation walks need frames of their own: lower boost.views")
    walked = walk_views(start_field, scene, sources, "train", cfg.walk, rng, train_cfg.near, train_cfg.far)
    # evaluation walks start from the other frames only: none repeats a trained walk
    evals = walk_views(start_field, scene, source_frames(rest, cfg.eval_views, 0.5), "eval", cfg.walk,
                       np.random.default_rng(cfg.seed + 1), train_cfg.near, train_cfg.far)
    walk_seconds = time.perf_counter() - t0
    if not any(v.c2w is not None for v in evals):
        raise ValueError("no walked evaluation view: every walk was skipped (the log says why for each)")
    cont = continuation_config(train_cfg, cfg, start_field.n)
    fields_, hooks, reports = {}, {}, {}
    for label, boosting in (("control", False), ("boosted", True)):
        hook = BoostHook(scene, walked, evals, cfg, cont, boosting, model, label)
        fld, rep = train(scene, cont, progress=progress, init=copy.deepcopy(start_field), hook=hook)
        hook.checkpoint(fld, rep["steps"])
        fields_[label], hooks[label], reports[label] = fld, hook, rep
        log.info("%s: %d steps in %.0f s of training and %.0f s of checkpoints and targets", label, rep["steps"],
                 rep["train_time_s"], rep["hook_time_s"])
    return BoostResult(fields_["boosted"], fields_["control"], walked, evals, hooks, reports, walk_seconds)


def summary(result: BoostResult, cfg: BoostConfig) -> dict:
    """The numbers a reader needs: per run the final walked-view ratios, held-out accuracy and
    time; the updates' outcomes."""
    out = {"config": asdict(cfg), "walk_seconds": result.walk_seconds, "runs": {}}
    for label, hook in result.hooks.items():
        rep = result.reports[label]
        last = max(r["step"] for r in hook.rows) if hook.rows else 0
        first_rows = [r for r in hook.rows if r["step"] == 0]
        last_rows = [r for r in hook.rows if r["step"] == last]
        ups = hook.updates
        out["runs"][label] = {
            "steps": rep["steps"],
            "train_time_s": rep["train_time_s"],
            "hook_time_s": rep["hook_time_s"],
            "seconds_per_step": rep["train_time_s"] / max(rep["steps"], 1),
            "synthetic_rays": rep["synthetic_rays"],
            "ratio_start": {r["view"]: r["ratio"] for r in first_rows},
            "ratio_start_mean": float(np.mean([r["ratio"] for r in first_rows])) if first_rows else None,
            "ratio_end": {r["view"]: r["ratio"] for r in last_rows},
            "ratio_end_min": min((r["ratio"] for r in last_rows), default=None),
            "ratio_end_mean": float(np.mean([r["ratio"] for r in last_rows])) if last_rows else None,
            "heldout_start": hook.heldout[0] if hook.heldout else None,
            "heldout_end": hook.heldout[-1] if hook.heldout else None,
            "updates": len(ups),
            "inserted": sum(u.inserted for u in ups),
            "skipped": [{"step": u.step, "view": u.view, "reason": u.info.get("skip", "")} for u in ups if not u.inserted],
            "seconds_per_update": float(np.mean([u.seconds for u in ups])) if ups else None,
            "mask_paths": {p: sum(u.info.get("path") == p for u in ups) for p in ("kmeans", "laplacian")},
            "revived_cells": sum(u.info.get("revived_cells", 0) for u in ups),
        }
    return out

