"""The field's training options: :class:`TrainConfig` (every option), :data:`PRESETS` (``fast``:
``balanced`` cut at 90 s; ``balanced``; ``quality``: ``balanced``'s schedule grown to 192^3 at step
1800, with a longer decay and more time; each ends at its time budget, not at a step cap), :func:`make_config` (a preset, then explicit options) and what
the choices among them resolve to for a scene (depth supervision, pose refinement, background).
What each default was measured against: docs/field.md."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from nerase.camera import FAR_T, NEAR_T
from nerase.scene import Scene


@dataclass
class TrainConfig:
    """Everything training needs; presets fill it, explicit options override."""

    resolution_schedule: list[list[int]] = field(default_factory=lambda: [[0, 64], [300, 96], [900, 128]])
    sh_degree: int = 1
    batch_rays: int = 4096
    #: a cap the time budget reaches first on 2 cores (a run by steps sets both: ``max_steps`` and a
    #: ``max_time_s`` it does not reach)
    max_steps: int = 10000
    max_time_s: float = 300.0  # optimisation seconds (the first step, which compiles the kernels, is off the clock)
    lr_density: float = 0.4  # Adam's starting rate on the densities (lr_color: on the colour coefficients)
    lr_color: float = 0.16
    #: learning rates decay exponentially to this fraction over ``min(lr_decay_steps, max_steps)``
    #: steps, and stay there while time is left
    lr_final_ratio: float = 0.1
    lr_decay_steps: int = 3000
    tv_density: float = 0.0
    tv_color: float = 0.0
    #: mip-NeRF 360's distortion loss (weights pulled together along each ray, against floaters),
    #: measured in the march's own distance (:func:`nerase.field.kernels._march_ray`); 0: off
    distortion_weight: float = 1e-3
    density_shift: float = -4.0
    step_ratio: float = 0.5
    occupancy_every: int = 16
    occupancy_warmup: int = 64
    occupancy_tau: float = 1e-4  # cells whose optical depth per step stays below this are skipped
    near: float = NEAR_T
    far: float = FAR_T
    jitter: bool = True  # start each training ray a random fraction of a march step late (no aliasing rings)
    depth_weight: float = 0.1  # used only when the scene has depth (and depth_supervision lets it)
    #: which depth supervises the field: ``auto`` the capture's own (sensor) depth only, ``on`` any
    #: depth the scene has (estimated depth too, weighted by its confidence), ``off`` none
    depth_supervision: str = "auto"
    depth_sigma: float = 0.02  # normalized units: Huber loss on (D - D*) / sigma, D the expected ray depth
    exclude_mask: bool = False  # leave the masked pixels (the object) out of the loss
    appearance: bool = False  # per-image affine colour codes (exposure / white-balance drift)
    appearance_lr: float = 1e-3
    background: str = "auto"  # auto: the scene's (white for alpha-composited captures), else black
    #: the grid's frame (:mod:`nerase.field.content`): ``depth`` fitted to the training rays' depth
    #: points before training, ``field`` to where the coarse field's rays end at the first step of
    #: the resolution schedule, ``auto`` depth when the scene has depth and field otherwise, ``off``
    #: the normalization's cube
    content: str = "auto"
    prune_weight: float = 5e-3  # cells no training sample weighted above this are emptied (0: no pruning)
    prune_every: int = 128  # steps of training rays each pruning judges
    prune_start: int = 128  # no pruning before this step (the surfaces must have formed)
    #: per-image camera corrections learned with the field (:mod:`nerase.field.poses`): ``auto``
    #: on where the poses came from COLMAP (the colmap and llff formats, the COLMAP fallback), ``on``,
    #: ``off`` (the default)
    pose_refinement: str = "off"
    pose_lr: float = 1e-4  # Adam's rate on the corrections (radians and normalized units per step)
    pose_start: int = 100  # steps of the field alone before the corrections learn
    #: the colour camera's rigid offset and focal scale, shared by every frame, learned with the field
    #: (:mod:`nerase.field.rig`; from ``pose_start``): ``auto`` on where the depth is a sensor's
    #: (RGB-D captures, whose poses are the depth camera's), ``on``, ``off``
    rig_offset: str = "off"
    #: Adam's rate on the offset: every ray informs its seven numbers, so it can move faster than
    #: one image's correction
    rig_lr: float = 3e-4
    eval_every_s: float = 30.0
    eval_at_s: list[float] | None = None  # explicit evaluation times (training seconds); else every eval_every_s
    eval_max_views: int = 8
    seed: int = 0
    threads: int | None = None
    device: str = "auto"  # auto: CUDA when torch sees a GPU, else the CPU kernels; cpu; cuda
    backend: str = "auto"  # auto: numba kernels on CPU, torch on CUDA; numba; torch (any device)


PRESETS: dict[str, dict] = {
    # balanced cut at 90 s
    "fast": {"max_time_s": 90.0},
    "balanced": {},
    # balanced's schedule grown to 192^3 at step 1800, twice the decay and three times the time
    "quality": {
        "resolution_schedule": [[0, 64], [300, 96], [900, 128], [1800, 192]],
        "lr_decay_steps": 6000,
        "max_steps": 20000,
        "max_time_s": 900.0,
    },
}


def make_config(preset: str = "balanced", **overrides) -> TrainConfig:
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    cfg = replace(TrainConfig(), **PRESETS[preset])
    known = {f.name for f in fields(TrainConfig)}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ValueError(f"unknown field options: {', '.join(bad)}")
    opts = {k: v for k, v in overrides.items() if v is not None}
    for key in ("depth_supervision", "pose_refinement", "rig_offset"):
        if isinstance(opts.get(key), bool):  # YAML reads a bare on / off as a boolean
            opts[key] = "on" if opts[key] else "off"
    if opts.get("content") is False:
        opts["content"] = "off"
    cfg = replace(cfg, **opts)
    supervises(cfg.depth_supervision, "sensor")  # a bad choice fails here, before any work
    if cfg.content not in CONTENT_CHOICES:
        raise ValueError(f"content must be one of {', '.join(CONTENT_CHOICES)}, got {cfg.content!r}")
    refines_poses(cfg.pose_refinement, None)  # a bad choice fails here, before any work
    fits_rig(cfg.rig_offset, None)
    return cfg


CONTENT_CHOICES = ("auto", "depth", "field", "off")
#: scene formats whose poses COLMAP estimated (``pose_refinement: auto`` refines them)
COLMAP_FORMATS = ("colmap", "llff")


def refines_poses(choice: str, fmt: str | None) -> bool:
    """Whether ``pose_refinement`` = ``choice`` refines the poses of a scene of format ``fmt``
    (``auto``: where COLMAP estimated them)."""
    if choice not in ("auto", "on", "off"):
        raise ValueError(f"pose_refinement must be auto, on or off, got {choice!r}")
    return choice == "on" or (choice == "auto" and fmt in COLMAP_FORMATS)


def fits_rig(choice: str, origin: str | None) -> bool:
    """Whether ``rig_offset`` = ``choice`` learns the colour camera's offset on a scene whose depth is
    of ``origin`` (``sensor``, ``estimated``, None; ``auto``: sensor depth, an RGB-D capture)."""
    if choice not in ("auto", "on", "off"):
        raise ValueError(f"rig_offset must be auto, on or off, got {choice!r}")
    return choice == "on" or (choice == "auto" and origin == "sensor")


def supervises(choice: str, origin: str) -> bool:
    """Whether a scene's depth of ``origin`` (``sensor``, ``estimated``) supervises the field under
    ``depth_supervision`` = ``choice`` (``auto``: sensor depth only; ``on``; ``off``). Why ``auto``
    leaves estimated depth out, on forward-facing captures too: docs/depth.md."""
    if choice not in ("auto", "on", "off"):
        raise ValueError(f"depth_supervision must be auto, on or off, got {choice!r}")
    return choice == "on" or (choice == "auto" and origin == "sensor")


def scene_background(scene: Scene, choice: str) -> list[float] | None:
    """The colour ``background`` = ``choice`` gives ``scene``'s rays (``auto``: the scene's own, white
    for alpha-composited captures; None: the field's black)."""
    if choice == "white":
        return [1.0, 1.0, 1.0]
    if choice == "black":
        return [0.0, 0.0, 0.0]
    if choice == "auto":
        bg = scene.meta.get("background")
        return {"white": [1.0, 1.0, 1.0], "black": [0.0, 0.0, 0.0]}.get(bg)
    raise ValueError(f"background must be auto, white or black, got {choice!r}")
