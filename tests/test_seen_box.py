"""The box where the cameras see the object from one side (nerase.geometry.seen_box): the sides
no camera sees, the orientation from the visible faces, the open hull of a narrow sweep bounded,
an orbit's box unchanged; on synthetic points and in the geometry step on the bench sim."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from nerase.geometry.box import box_corners, box_iou, fit_box, min_area_rect, points_in_box
from nerase.geometry.occupancy import OccupancyGrid
from nerase.geometry.plane import PlaneFit
from nerase.geometry.seen_box import face_direction, fit_seen_box, hull_open, unseen_sides
from nerase.rays import Box

FLOOR = PlaneFit(np.array([0.0, 0.0, 1.0]), 0.0, 0.0, 1.0, 1.0, 3)
HALF = np.array([0.11, 0.09, 0.1])


def _yawed(deg: float) -> np.ndarray:
    t = np.radians(deg)
    return np.array([[np.cos(t), np.sin(t), 0.0], [-np.sin(t), np.cos(t), 0.0], [0.0, 0.0, 1.0]])


def _truth(deg: float = 12.0) -> Box:
    return Box(np.array([0.0, 0.0, HALF[2]]), _yawed(deg), HALF)


def _arc(arc_deg: float, n: int = 30, radius: float = 0.5, height: float = 0.22) -> np.ndarray:
    """Camera centres on an arc in front of the box (-y), ``arc_deg`` wide."""
    a = np.radians(-90.0 + np.linspace(-arc_deg / 2, arc_deg / 2, n))
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, height)], axis=1)


def _local_to_world(box: Box, local: np.ndarray) -> np.ndarray:
    return np.asarray(box.center) + local @ np.asarray(box.axes)


def _faces(box: Box, faces, n: int = 600, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """Points on the named faces (``-second`` the front, ``-first`` the left, ``top``) of ``box``."""
    rng = np.random.default_rng(seed)
    h = np.asarray(box.half_extents)
    out = []
    for f in faces:
        p = rng.uniform(-1, 1, (n, 3)) * h
        if f == "top":
            p[:, 2] = h[2]
        else:
            axis, sign = {"-second": (1, -1), "-first": (0, -1), "+first": (0, 1)}[f]
            p[:, axis] = sign * h[axis]
        out.append(p)
    local = np.concatenate(out)
    return _local_to_world(box, local) + rng.normal(0, noise, local.shape) if noise else _local_to_world(box, local)


def _open_hull(box: Box, behind: float = 0.35, wedge: float = 0.05, step: float = 0.01) -> np.ndarray:
    """The hull of a narrow sweep in front of ``box``: the box, an open column behind it (to
    ``behind`` past its back) widening by ``wedge`` on its unseen +first side."""
    h = np.asarray(box.half_extents)
    xs = np.arange(-h[0], h[0] + wedge + 1e-9, step)
    ys = np.arange(-h[1], h[1] + behind + 1e-9, step)
    zs = np.arange(step / 2, 2 * h[2] + 1e-9, step) - h[2]
    g = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), -1).reshape(-1, 3)
    widen = wedge * np.clip((g[:, 1] + h[1]) / (2 * h[1] + behind), 0, 1)  # the wedge grows toward the back
    return _local_to_world(box, g[g[:, 0] <= h[0] + widen])


def test_the_sides_no_camera_sees() -> None:
    """A 30-degree sweep in front sees the front and, turned 12 degrees, the left face; an orbit
    sees every side."""
    truth = _truth(12.0)
    assert unseen_sides(truth, _arc(30.0)) == [True, False, True, False]  # +first, -first, +second, -second
    assert unseen_sides(truth, _arc(360.0, n=36)) == [False] * 4
    # a face seen only at a grazing angle (less than SEEN_DEG off its plane) is not seen
    side_on = np.array([[0.5, -HALF[1] - 0.5 * np.tan(np.radians(5.0)), 0.1]])
    assert unseen_sides(Box(np.array([0.0, 0.0, 0.1]), np.eye(3), HALF), side_on)[3]


def test_the_face_direction_of_an_l_is_the_box_s_where_its_rectangle_takes_the_diagonal() -> None:
    """The footprint of a front face and a left face (an L, arms 0.22 and 0.16): its minimum-area
    rectangle is as small along the L's diagonal as along its arms (a right triangle's hull), and
    took the diagonal on the bench sim; the direction of its faces is the box's yaw."""
    for yaw in (0.0, 12.0, 40.0, -25.0):
        box = _truth(yaw)
        xy = _faces(box, ["-second", "-first"], noise=0.002)[:, :2]
        d, n = face_direction(xy)
        assert d is not None and n > 500
        err = abs(((np.degrees(np.arctan2(d[1], d[0])) - yaw) + 45.0) % 90.0 - 45.0)
        assert err < 1.0, (yaw, err)
    d, _, _ = min_area_rect(_faces(_truth(12.0), ["-second", "-first"])[:, :2])
    assert abs(((np.degrees(np.arctan2(d[1], d[0])) - 12.0) + 45.0) % 90.0 - 45.0) > 20.0


def test_no_face_direction_from_a_filled_top_or_too_few_points() -> None:
    top = _faces(_truth(12.0), ["top"], n=2000)[:, :2]
    assert face_direction(top)[0] is None
    assert face_direction(top[:10])[0] is None
    assert face_direction(np.zeros((100, 2)))[0] is None  # no extent
    assert face_direction(np.full((100, 2), np.nan))[0] is None


@pytest.mark.parametrize("faces", [["-second", "-first", "top"], ["-second"]])
def test_a_narrow_sweep_s_open_hull_gives_the_object_s_box(faces) -> None:
    """The hull of a 30-degree sweep runs on behind the box and widens past its unseen side;
    fit_box follows it (IoU under 0.55). Bounded by the visible faces (the front alone, or with the
    left face and the top) and, behind, as deep as the object is wide (0.22 for its 0.18), the box
    holds the object and no more than that prior adds (IoU >= 0.75, 0.18 / 0.22 at best)."""
    truth = _truth(12.0)
    hull, cams = _open_hull(truth), _arc(30.0)
    surface = _faces(truth, faces, noise=0.002)
    assert box_iou(fit_box(hull, FLOOR, oriented=True), truth) < 0.55
    box, info = fit_seen_box(hull, surface, FLOOR, cams)
    assert info["fit"] == "visible surface and occupancy" and "+second" in info["unseen_sides"]
    assert info["orientation"].startswith("visible faces")
    assert box_iou(box, truth) >= 0.75
    assert points_in_box(box_corners(truth), box, tol=0.01).all()
    # never past the hull: its back at most the visible width behind the front
    assert box.half_extents[1] * 2 <= info["visible_width"] + 1e-9


def test_an_orbit_s_box_is_fit_box_s_and_the_margin_is_the_same() -> None:
    """Where the cameras see every side (an orbit), the box is fit_box's, with its margin; the
    margin of a one-sided fit grows the sides and the top by the same amount, never the bottom."""
    truth = _truth(12.0)
    hull = _open_hull(truth, behind=0.0, wedge=0.0)
    cams = _arc(360.0, n=36)
    box, info = fit_seen_box(hull, _faces(truth, ["-second", "top"]), FLOOR, cams, margin=0.01)
    ref = fit_box(hull, FLOOR, margin=0.01, oriented=True)
    assert info == {"unseen_sides": [], "hull_open": True, "fit": "occupancy"}
    for a, b in zip(box, ref, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    plain, _ = fit_seen_box(_open_hull(truth), _faces(truth, ["-second"]), FLOOR, _arc(30.0))
    grown, _ = fit_seen_box(_open_hull(truth), _faces(truth, ["-second"]), FLOOR, _arc(30.0), margin=0.01)
    np.testing.assert_allclose(grown.half_extents, np.asarray(plain.half_extents) + [0.01, 0.01, 0.005])
    bottom = lambda b: float(b.center[2] - b.half_extents[2])  # noqa: E731
    assert bottom(grown) == pytest.approx(bottom(plain), abs=1e-12) == pytest.approx(0.0, abs=1e-9)


def test_without_visible_surface_the_hull_s_box_is_kept() -> None:
    truth = _truth(12.0)
    hull = _open_hull(truth)
    ref = fit_box(hull, FLOOR, oriented=True)
    for surface in (None, np.zeros((0, 3)), _faces(truth, ["-second"])[:5], _faces(truth, ["-second"]) - [0, 0, 1.0]):
        box, info = fit_seen_box(hull, surface, FLOOR, _arc(30.0))
        assert info["fit"] == "occupancy" and info["unseen_sides"]
        np.testing.assert_array_equal(box.half_extents, ref.half_extents)


def test_the_geometry_step_s_box_on_the_bench_sim_holds_the_object(tmp_path: Path) -> None:
    """config/sim/ff_bench.yaml small (12 frames, 128x96), sensor depth and the true masks: the
    box on the bench top is the box's (IoU with its true box >= 0.8; the occupancy's own box under
    0.75), and box.json says which sides no camera sees and how it was fitted."""
    from test_support_search import _bench

    from nerase.geometry.ply import read_ply_points
    from nerase.steps.geometry import removal_geometry

    scene, masks, _ = _bench(tmp_path, frames=12, width=128, height=96)
    removal_geometry(scene.root, masks, tmp_path / "geo")
    rec = json.loads((tmp_path / "geo" / "box.json").read_text())
    assert "+second" in rec["fit"]["unseen_sides"] or "+first" in rec["fit"]["unseen_sides"]
    assert rec["fit"]["fit"] == "visible surface and occupancy"
    obj = json.loads((tmp_path / "gt" / "scene.json").read_text())["objects"][0]["box"]
    truth = Box(np.asarray(obj["center"]), np.asarray(obj["axes"]), np.asarray(obj["half_extents"]))
    w = rec["world"]
    assert box_iou(Box(np.asarray(w["center"]), np.asarray(w["axes"]), np.asarray(w["half_extents"])), truth) >= 0.8
    plane = json.loads((tmp_path / "geo" / "plane.json").read_text())["world"]
    world_plane = PlaneFit(np.asarray(plane["normal"]), float(plane["offset"]), 0.0, 1.0, 1.0, 3)
    hull = fit_box(read_ply_points(tmp_path / "geo" / "occupancy.ply"), world_plane, oriented=True)
    assert box_iou(hull, truth) < 0.75


def _grid(occupied_box: tuple[slice, slice, slice], n: int = 12, voxel: float = 0.1) -> OccupancyGrid:
    """An n^3 grid of vertices from (-0.55, -0.55, -0.55), occupied inside ``occupied_box`` (index slices)."""
    lo = np.full(3, -0.55)
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    occ = np.zeros((n, n, n), bool)
    occ[occupied_box] = True
    zeros = np.zeros(n**3, np.int32)
    return OccupancyGrid(lo + idx * voxel, occ.reshape(-1), zeros, zeros, np.stack([lo, lo + (n - 1) * voxel]),
                         (n, n, n), voxel, 0.9, 1)


def test_a_hull_is_open_where_it_reaches_the_grid_s_border_above_the_plane() -> None:
    """A column running to the grid's far side above the floor is open; the same reaching the
    border only below the floor (behind a wall, under a support: never seen) is not; nor is a hull
    inside the grid."""
    assert hull_open(_grid((slice(4, 8), slice(4, 12), slice(6, 9))), FLOOR)  # y up to the border, above z = 0
    assert not hull_open(_grid((slice(4, 8), slice(4, 8), slice(0, 9))), FLOOR)  # the border only at z < 0
    assert not hull_open(_grid((slice(4, 8), slice(4, 8), slice(6, 9))), FLOOR)
    assert not hull_open(_grid((slice(0, 0), slice(0, 0), slice(0, 0))), FLOOR)


def test_a_closed_hull_keeps_its_box_though_a_side_faces_no_camera() -> None:
    """A plaque on a wall seen from the front: the sides in the wall's plane face no camera, but
    the silhouettes bound them (the hull is closed): the box is fit_box's."""
    truth = _truth(12.0)
    hull = _open_hull(truth, behind=0.0, wedge=0.0)
    box, info = fit_seen_box(hull, _faces(truth, ["-second"]), FLOOR, _arc(30.0), open_hull=False)
    assert info["unseen_sides"] and not info["hull_open"] and info["fit"] == "occupancy"
    ref = fit_box(hull, FLOOR, oriented=True)
    for a, b in zip(box, ref, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
