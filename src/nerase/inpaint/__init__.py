"""Never-seen-area inpainting: 2D backends, the plane homography, Poisson blending, the reference frame."""

from nerase.inpaint.backends import METHODS, OnnxInpainter, inpaint
from nerase.inpaint.carry import choose_reference, plane_homography, poisson_blend, polygon_mask, warp_patch

__all__ = [
    "METHODS",
    "OnnxInpainter",
    "choose_reference",
    "inpaint",
    "plane_homography",
    "poisson_blend",
    "polygon_mask",
    "warp_patch",
]
