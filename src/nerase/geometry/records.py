"""The geometry step's JSON records: what ``plane.json``, ``box.json`` and ``nsa.json`` hold, and their readers.

Every record is in the scene's NORMALIZED coordinates, with a source-world copy under ``world``
(``box.json``, ``plane.json``) or ``polygon_world`` (``nsa.json``). Masks over several objects: the
top level of ``box.json`` and ``nsa.json`` is the largest object (what single-object readers use)
and ``objects`` lists every object's record, largest first.
"""

from __future__ import annotations

import numpy as np

from nerase.geometry.nsa import NSA
from nerase.geometry.occupancy import OccupancyGrid
from nerase.geometry.plane import PlaneFit
from nerase.io import read_json
from nerase.rays import Box
from nerase.scene import Scene


def plane_record(scene: Scene, plane: PlaneFit, depth_source: str) -> dict:
    """``plane.json`` of a fitted plane: the fit (:meth:`~nerase.geometry.plane.PlaneFit.as_dict`),
    where its depth came from and the plane in source-world coordinates."""
    return {
        **plane.as_dict(),
        "depth_source": depth_source,
        "world": {"normal": plane.normal, "offset": plane.offset / scene.scale - float(plane.normal @ scene.center)},
        "frame": "normalized: normal . x + offset = 0",
    }


def no_plane_record(reason: str, depth_source: str) -> dict:
    """``plane.json`` when no plane is fitted (``geometry.plane: none``)."""
    return {"normal": None, "offset": None, "mode": "none", "reason": reason, "depth_source": depth_source}


def box_record(scene: Scene, box: Box, grid: OccupancyGrid) -> dict:
    """One object's entry of ``box.json``: the box (normalized), its source-world copy and the
    occupancy it was fitted to."""
    return {
        "center": box.center, "axes": box.axes, "half_extents": box.half_extents,
        "world": {"center": scene.to_world(np.asarray(box.center)[None])[0], "axes": box.axes,
                  "half_extents": np.asarray(box.half_extents) / scene.scale},
        "occupied_vertices": int(grid.occupied.sum()), "resolution": list(grid.resolution),
        "voxel": float(grid.voxel),
    }


def objects_record(records: list[dict]) -> dict:
    """``box.json`` / ``nsa.json`` over several objects: the top level is the largest object's record
    (what single-object readers use), ``objects`` lists every one (:func:`load_boxes`, :func:`load_nsas`)."""
    return {**records[0], "objects": records}


def nsa_record(scene: Scene, nsa: NSA) -> dict:
    """One object's entry of ``nsa.json``: the never-seen area, its polygons (normalized, source
    world, and per frame in pixels)."""
    s = scene.scale
    return {
        "area": nsa.area, "area_world_m2": nsa.area / s**2, "polygon_3d": nsa.polygon_3d,
        "polygon_world": scene.to_world(nsa.polygon_3d) if len(nsa.polygon_3d) else [],
        "frame_polygons": nsa.frame_polygons, "truncated": nsa.truncated,
        "off_support_area_world_m2": nsa.off_support_area / s**2,
    }


def no_nsa_record(reason: str) -> dict:
    """``nsa.json`` when there is no plane, hence no never-seen area to carry."""
    return {"area": 0.0, "area_world_m2": 0.0, "polygon_3d": [], "polygon_world": [],
            "frame_polygons": {}, "truncated": False, "off_support_area_world_m2": 0.0, "mode": "none", "reason": reason}


def load_plane(path) -> PlaneFit | None:
    """The support plane of ``plane.json`` (:meth:`~nerase.geometry.plane.PlaneFit.from_dict`), or None
    when the scene has no plane (``geometry.plane: none``)."""
    plane = read_json(path)
    return None if plane.get("normal") is None else PlaneFit.from_dict(plane)


def load_boxes(path) -> list[Box]:
    """Every object's box from ``box.json`` (largest first; one for files without ``objects``)."""
    data = read_json(path)
    return [Box.from_dict(b) for b in data.get("objects") or [data]]


def load_nsas(path) -> list[dict]:
    """Every object's never-seen area from ``nsa.json``, in the order of :func:`load_boxes`."""
    data = read_json(path)
    return list(data.get("objects") or [data])
