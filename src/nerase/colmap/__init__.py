"""COLMAP: the structure-from-motion fallback and reading COLMAP models.

- :mod:`~nerase.colmap.sfm`    ``run_sfm``: poses and intrinsics of a folder of photos (pycolmap, CPU)
- :mod:`~nerase.colmap.model`  ``reconstruction_to_cameras``: any COLMAP model into per-image dicts
  in OpenCV conventions
"""
