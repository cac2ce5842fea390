"""Mask and depth sources of the geometry functions: per-frame lists or functions, checked against the scene."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from nerase.io import InputError
from nerase.scene import Scene

#: A mask source: one bool HxW array (or None: frame unused) per scene frame, or a function of the
#: frame index returning the same.
MaskSource = Sequence[np.ndarray | None] | Callable[[int], np.ndarray | None]

#: A depth source: ``"sensor"`` (the scene's depth maps) or ``depth_fn(i) -> HxW z-depth`` in
#: NORMALIZED units (0 = unknown), e.g. a NeRF's rendered depth.
DepthSource = str | Callable[[int], np.ndarray | None]


def mask_getter(scene: Scene, masks: MaskSource) -> Callable[[int], np.ndarray | None]:
    """A function ``i -> bool HxW mask or None`` for a mask source, checking each mask's size."""

    def get(i: int) -> np.ndarray | None:
        m = masks(i) if callable(masks) else masks[i]
        if m is None:
            return None
        m = np.asarray(m)
        fr = scene.frames[i]
        if m.ndim not in (2, 3) or m.shape[:2] != (fr.height, fr.width):
            raise InputError(f"frame {fr.name}: mask has shape {m.shape}, the frame is {fr.height}x{fr.width} (HxW)")
        return (m > 0).any(axis=2) if m.ndim == 3 else m > 0

    if not callable(masks) and len(masks) != len(scene):
        raise InputError(f"{scene.root}: {len(masks)} masks for {len(scene)} frames")
    return get


def depth_getter(scene: Scene, depth: DepthSource | None) -> Callable[[int], np.ndarray | None] | None:
    """A function ``i -> normalized z-depth map or None`` for a depth source (None: no depth)."""
    if depth is None:
        return None
    if callable(depth):
        return depth
    if depth == "sensor":
        return lambda i: scene.depth(i, normalized=True)
    raise ValueError(f"depth must be None, 'sensor' or a function of the frame index, got {depth!r}")
