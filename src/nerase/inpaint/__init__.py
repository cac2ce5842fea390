"""Filling an object's pixels, one idea per module:

- :mod:`~nerase.inpaint.backends`  2D inpainting: OpenCV's methods and a user-supplied ONNX model
- :mod:`~nerase.inpaint.per_frame` each frame inpainted on its own (baseline a, what no photo saw)
- :mod:`~nerase.inpaint.reproject` colours from the other photos that saw the surface behind
- :mod:`~nerase.inpaint.carry`     the never-seen area painted once and carried to every frame by
  the plane's homography (reference frame, Poisson blending)
- :mod:`~nerase.inpaint.depth_carry` what no photo saw elsewhere, painted once in a few reference
  frames and carried to the others by depth
- :mod:`~nerase.inpaint.poisson`   Poisson image editing (a region blended by its gradients)
"""

from nerase.inpaint.backends import METHODS, OnnxInpainter, inpaint
from nerase.inpaint.carry import choose_reference, polygon_mask, warp_patch
from nerase.inpaint.poisson import poisson_blend

__all__ = [
    "METHODS",
    "OnnxInpainter",
    "choose_reference",
    "inpaint",
    "poisson_blend",
    "polygon_mask",
    "warp_patch",
]
