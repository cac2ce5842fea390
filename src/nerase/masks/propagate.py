"""From the object's mask in one frame to its mask in every frame of the scene.

Two ways, picked by ``method`` (``"auto"``: depth when the prompt frame and at least half of the
frames have depth and at least :data:`MIN_DEPTH_COVERAGE` of the first mask has depth, else flow):

``"depth"`` (depth maps and poses, :mod:`nerase.masks.depth_propagation`)
    The first mask is lifted to 3D into the object cloud, which is projected into every frame with
    an occlusion test against the frame's depth; its seeds select the frame's depth-continuous
    regions off the support plane, GrabCut refines the edges and the cloud grows with each frame.

``"flow"`` (no depth, :mod:`nerase.masks.flow_propagation`)
    Optical flow moves each frame's mask into the next, densely and by one affine motion, and
    GrabCut refines the result; afterwards (``reanchor``, the default) the masks are re-anchored
    on the poses (their 3D hull projected back, :mod:`nerase.masks.reanchor`).

An optional segmenter (:class:`~nerase.masks.onnx_segmenter.OnnxSegmenter`) replaces GrabCut as
the refinement: it gets the seed region (depth region, splat or warped mask) as its prior and its
foreground is kept near (within a band of) and connected to that region.

The masks are the object's own (with its soft edge); the mask step grows them by ``dilation_px``
(:mod:`nerase.steps.masks`).
"""

from __future__ import annotations

import logging

import numpy as np

from nerase.io import InputError
from nerase.masks.depth import fill_depth
from nerase.masks.depth_propagation import propagate_by_depth
from nerase.masks.flow_propagation import propagate_by_flow
from nerase.masks.reanchor import reanchor as reanchor_masks
from nerase.masks.reanchor import refine_on_colour
from nerase.scene import Scene

log = logging.getLogger("nerase.masks")

METHODS = ("auto", "depth", "flow")

#: Below this share of the first mask's pixels with depth, "auto" propagates by flow.
MIN_DEPTH_COVERAGE = 0.3


def depth_coverage(scene: Scene, index: int, mask: np.ndarray) -> float:
    """Share of ``mask``'s pixels with depth in frame ``index`` (after filling small holes)."""
    depth = scene.depth(index)
    n = np.count_nonzero(mask)
    if depth is None or n == 0:
        return 0.0
    return float(np.count_nonzero(mask & (fill_depth(depth) > 0)) / n)


def resolve_method(scene: Scene, first_index: int, first_mask: np.ndarray, method: str = "auto") -> str:
    """The method :func:`propagate` uses: :func:`choose_method`, and ``"auto"`` falls back to flow
    when under :data:`MIN_DEPTH_COVERAGE` of the first mask has depth (dark, shiny, see-through
    objects); an explicit ``"depth"`` then raises :class:`~nerase.io.InputError`."""
    chosen = choose_method(scene, first_index, method)
    if chosen != "depth":
        return chosen
    name = scene.frames[first_index].name
    coverage = depth_coverage(scene, first_index, first_mask)
    if coverage >= MIN_DEPTH_COVERAGE:
        return chosen
    if method == "depth":
        raise InputError(
            f"frame {name}: only {100 * coverage:.0f}% of the object's mask has depth (dark, shiny or "
            "see-through objects return none); use method 'flow' or 'auto'"
        )
    log.warning("frame %s: only %.0f%% of the object's mask has depth; propagating by flow", name, 100 * coverage)
    return "flow"


def choose_method(scene: Scene, first_index: int, method: str = "auto") -> str:
    """Resolve ``"auto"``: depth when the first frame and at least half of all frames have depth."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    with_depth = [f.depth is not None for f in scene.frames]
    if method == "depth" and not with_depth[first_index]:
        raise ValueError(f"frame {scene.frames[first_index].name} has no depth: method 'depth' needs it")
    if method != "auto":
        return method
    return "depth" if with_depth[first_index] and 2 * sum(with_depth) >= len(with_depth) else "flow"


def propagate(
    scene: Scene,
    first_index: int,
    first_mask: np.ndarray,
    method: str = "auto",
    segmenter=None,
    reanchor: bool = True,
    pedestal: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[np.ndarray]:
    """The object's bool mask in every frame of ``scene``, from its mask in frame ``first_index``.

    Args:
        scene: the normalized scene.
        first_index: the prompt frame.
        first_mask: bool HxW mask of the object in that frame (returned, a copy, for it).
        method: ``"auto"``, ``"depth"`` or ``"flow"`` (module docstring).
        segmenter: optional refinement backend with ``predict(image, prior) -> probabilities``.
        reanchor: flow method: re-anchor the masks on the poses afterwards
            (:func:`nerase.masks.reanchor.reanchor`).
        pedestal: depth method: the object's and its pedestal's colours from the prompt frame
            (:attr:`nerase.masks.pedestal.PedestalSplit.colours`): the pedestal is left out in
            every frame.

    Returns:
        one bool mask per frame, in scene order (empty where the object is not seen), undilated.
    """
    if not 0 <= first_index < len(scene):
        raise ValueError(f"first_index {first_index} out of range for {len(scene)} frames")
    f = scene.frames[first_index]
    first_mask = np.asarray(first_mask, bool)
    if first_mask.shape != (f.height, f.width):
        raise ValueError(f"first_mask is {first_mask.shape[::-1]} but frame {f.name} is {f.width}x{f.height}")
    method = resolve_method(scene, first_index, first_mask, method)
    log.info("propagating the mask of frame %s to %d frames by %s", f.name, len(scene), method)
    if method == "depth":
        masks = propagate_by_depth(scene, first_index, first_mask, segmenter=segmenter, pedestal=pedestal)
    else:
        masks = propagate_by_flow(scene, first_index, first_mask, segmenter=segmenter)
        if reanchor:
            masks = reanchor_masks(scene, masks, refine_on_colour(segmenter), protect=(first_index,)).masks
    return [m.copy() for m in masks]
