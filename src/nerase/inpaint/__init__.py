"""Never-seen-area inpainting: 2D backends, Poisson blending, the reference frame."""

from nerase.inpaint.backends import METHODS, OnnxInpainter, inpaint
from nerase.inpaint.carry import choose_reference, poisson_blend, polygon_mask, warp_patch

__all__ = [
    "METHODS",
    "OnnxInpainter",
    "choose_reference",
    "inpaint",
    "poisson_blend",
    "polygon_mask",
    "warp_patch",
]
