"""COLMAP: the structure-from-motion fallback and reading COLMAP models.

- :mod:`~nerase.colmap.sfm`    ``run_sfm``: poses and intrinsics of a folder of photos (pycolmap, CPU)
- :mod:`~nerase.colmap.model`  ``reconstruction_to_cameras``: any COLMAP model into per-image dicts
  in OpenCV conventions
- :mod:`~nerase.colmap.points` ``read_model_points``: a model's 3D points with their observations
  (a full model, or LLFF's bare ``points3D.txt``), for the depth step's method ``colmap``
"""
