"""Scene geometry for object removal (NeRaser sections 3.3 - 3.6), exact and robust.

All functions work in the scene's NORMALIZED coordinates (``Scene.to_world`` maps results back);
internally everything is float64. Modules, one idea each:

- :mod:`~nerase.geometry.sources`       mask and depth sources (lists or functions of the frame)
- :mod:`~nerase.geometry.grid_bounds`   grid bounds from the masks' frusta, resolution from the
  pixel footprint (``hull_bounds``, ``grid_shape``)
- :mod:`~nerase.geometry.occupancy`     multi-view mask voting on a grid, with optional depth
  carving, and its connected components (``vote_occupancy``, ``OccupancyGrid``)
- :mod:`~nerase.geometry.ply`           point clouds as PLY files (``write_ply``, ``read_ply_points``)
- :mod:`~nerase.geometry.support_points` support points beside the object (``sample_support_points``)
- :mod:`~nerase.geometry.plane`         a robust orthogonal plane fit (``fit_plane``, ``PlaneFit``)
- :mod:`~nerase.geometry.box`           the oriented object box standing on the plane, exact box IoU
  (``fit_box``, ``box_iou``)
- :mod:`~nerase.geometry.seen_box`      the box where the cameras see the object from one side
  (``fit_seen_box``)
- :mod:`~nerase.geometry.nsa`           the never-seen area of the footprint (``never_seen_area``, ``NSA``)
- :mod:`~nerase.geometry.plot`          one picture of it all over a frame (``draw_geometry``)
- :mod:`~nerase.geometry.records`       the step's ``plane.json``, ``box.json``, ``nsa.json``: written
  and read (``load_plane``, ``load_boxes``, ``load_nsas``)

Typical use::

    masks = nerase.scene.load_masks(scene, "masks/box")       # or scene.mask(i) per frame
    plane = fit_plane(sample_support_points(scene, masks).points)
    grid = vote_occupancy(scene, masks, depth="sensor").largest_component()
    box = fit_box(grid.occupied_points, plane, margin=0.5 * grid.voxel)
    nsa = never_seen_area(scene, box, plane, masks=masks)

The step that writes the files is :mod:`nerase.steps.geometry`.
"""

from __future__ import annotations

from nerase.geometry.box import box_corners, box_iou, fit_box, intersection_volume, min_area_rect, points_in_box
from nerase.geometry.grid_bounds import HullBounds, grid_shape, hull_bounds
from nerase.geometry.nsa import NSA, never_seen_area, points_in_polygon, project_polygon, raster_polygons
from nerase.geometry.occupancy import OccupancyGrid, vote_occupancy
from nerase.geometry.plane import PlaneFit, fit_plane
from nerase.geometry.plot import draw_geometry
from nerase.geometry.ply import read_ply_points, write_ply
from nerase.geometry.records import load_boxes, load_nsas, load_plane
from nerase.geometry.support_points import SupportPoints, sample_support_points
from nerase.rays import Box

__all__ = [
    "NSA",
    "Box",
    "HullBounds",
    "OccupancyGrid",
    "PlaneFit",
    "SupportPoints",
    "box_corners",
    "box_iou",
    "draw_geometry",
    "fit_box",
    "fit_plane",
    "grid_shape",
    "hull_bounds",
    "intersection_volume",
    "load_boxes",
    "load_nsas",
    "load_plane",
    "min_area_rect",
    "never_seen_area",
    "points_in_box",
    "points_in_polygon",
    "project_polygon",
    "raster_polygons",
    "read_ply_points",
    "sample_support_points",
    "vote_occupancy",
    "write_ply",
]
