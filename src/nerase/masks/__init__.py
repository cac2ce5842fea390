"""Object masks in every frame from one prompt (a click, a box or one mask).

Modules, one idea each:

* :mod:`~nerase.masks.prompt`: the prompt from the config, validated against the scene;
* :mod:`~nerase.masks.first_frame`: the prompted frame's mask, from
  :mod:`~nerase.masks.depth_region` (depth region growing, :mod:`~nerase.masks.depth` images,
  :mod:`~nerase.masks.support_plane` removal), :mod:`~nerase.masks.pedestal` (a plinth of
  another material left out), :mod:`~nerase.masks.grabcut` and :mod:`~nerase.masks.soft_edge`;
* :mod:`~nerase.masks.propagate`: every other frame's mask, by
  :mod:`~nerase.masks.depth_propagation` (object cloud with occlusion test and depth consistency)
  or :mod:`~nerase.masks.flow_propagation` (optical flow without depth, then
  :mod:`~nerase.masks.reanchor` on the poses), each frame refined by :mod:`~nerase.masks.refine`;
* :mod:`~nerase.masks.onnx_segmenter`: an optional user-supplied ONNX model as the backend;
* :mod:`~nerase.masks.sheet`: a contact sheet PNG to check every frame's mask.

:func:`object_masks` chains the prompt, the first frame and the propagation. (``nerase.masks.propagate``
stays the module; its function is ``nerase.masks.propagate.propagate``.) The masks are the
object's own; the mask step (:mod:`nerase.steps.masks`) grows them by ``dilation_px``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from nerase.masks import propagate as propagate_module
from nerase.masks.first_frame import first_frame_mask, prompt_depth_region
from nerase.masks.onnx_segmenter import OnnxSegmenter
from nerase.masks.prompt import Prompt, check_first_mask, parse_prompt
from nerase.masks.sheet import contact_sheet
from nerase.scene import Scene

__all__ = [
    "ObjectMasks",
    "OnnxSegmenter",
    "Prompt",
    "check_first_mask",
    "contact_sheet",
    "first_frame_mask",
    "object_masks",
    "parse_prompt",
    "prompt_depth_region",
]


@dataclass
class ObjectMasks:
    """The result of :func:`object_masks`."""

    prompt: Prompt
    first: np.ndarray  # the prompt frame's mask
    masks: list[np.ndarray]  # one per frame (the prompt frame's is a copy of ``first``)
    method: str  # "depth" or "flow"
    seconds: float


def object_masks(
    scene: Scene,
    prompt: dict,
    method: str = "auto",
    segmenter: OnnxSegmenter | None = None,
    base_dir: str | os.PathLike | None = None,
    reanchor: bool = True,
) -> ObjectMasks:
    """Parse ``prompt``, segment its frame and propagate the mask to every frame of ``scene``.

    Depth (normalized units) and the pose are used for the first frame when the frame has depth
    and ``method`` is not ``"flow"``. Raises :class:`~nerase.io.InputError` for a bad prompt or a
    first-frame mask that is empty or covers almost the whole image.
    """
    t0 = time.perf_counter()
    p = parse_prompt(prompt, scene, base_dir=base_dir)
    f = scene.frames[p.index]
    use_depth = propagate_module.choose_method(scene, p.index, method) == "depth"
    depth = scene.depth(p.index, normalized=True) if use_depth else None
    image = scene.image(p.index)
    found, split = None, None
    if depth is not None and p.kind in ("points", "box"):
        found, split = prompt_depth_region(image, p, depth, f.K, f.c2w)
    # the depth region is found once, here (none near the clicks: the colour-only path)
    first = first_frame_mask(image, p, segmenter=segmenter, found=found)
    pedestal = split.colours if split is not None else None  # a plinth left out, in every frame
    used = propagate_module.resolve_method(scene, p.index, first, method)
    masks = propagate_module.propagate(scene, p.index, first, method=used, segmenter=segmenter, reanchor=reanchor,
                                       pedestal=pedestal)
    return ObjectMasks(prompt=p, first=first, masks=masks, method=used, seconds=time.perf_counter() - t0)
