"""Multi-view depth estimation for captures without depth (classical plane-sweep stereo, CPU).

Pure functions on numpy arrays, in the conventions of :mod:`nerase.camera` (OpenCV axes and
pixels, ``c2w`` camera-to-world). Depths are Z-DEPTHS (along the camera's z axis) in the units of
the poses -- the NORMALIZED units of a :class:`nerase.scene.Scene` -- with 0 meaning "no depth";
confidences are in [0, 1] with 0 exactly where there is no depth. Modules, one idea each:

- :mod:`~nerase.depth.neighbours`   which source views to match a view against (``choose_neighbours``,
  ``Camera``, ``cameras_of``)
- :mod:`~nerase.depth.plane_sweep`  fronto-parallel plane sweep with windowed NCC, robust over
  sources (``plane_sweep_depth``, ``SweepResult``)
- :mod:`~nerase.depth.consistency`  multi-view geometric consistency (``consistency_filter``)
- :mod:`~nerase.depth.estimate`     all of it for a scene's frames (``estimate_depths``,
  ``DepthEstimates``, ``sweep_range``)

Typical use::

    est = estimate_depths(scene)            # the training frames
    for i, z, c, rep in zip(est.indices, est.depths, est.confidences, est.reports): ...

Each module's docstring names and explains its constants.
"""

from __future__ import annotations

from nerase.depth.consistency import consistency_filter
from nerase.depth.estimate import DepthEstimates, estimate_depths, sweep_range
from nerase.depth.neighbours import Camera, cameras_of, choose_neighbours
from nerase.depth.plane_sweep import SweepResult, inverse_depth_planes, plane_sweep_depth, to_gray

__all__ = [
    "Camera",
    "DepthEstimates",
    "SweepResult",
    "cameras_of",
    "choose_neighbours",
    "consistency_filter",
    "estimate_depths",
    "inverse_depth_planes",
    "plane_sweep_depth",
    "sweep_range",
    "to_gray",
]
