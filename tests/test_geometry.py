"""Scene geometry: occupancy vote, robust plane, object box, never-seen area, picture.

Numerical hard cases run on small analytic scenes (a box on the plane z = 0, masks and depth ray
cast exactly); accuracy targets run on tiny simulated captures against the simulator's truth.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from tiny_scene import floor, simulate_and_import, tiny_spec

from nerase.camera import camera_rays, in_image, project_points, sample_bilinear
from nerase.geometry import (
    box_iou,
    draw_geometry,
    fit_box,
    fit_plane,
    hull_bounds,
    min_area_rect,
    never_seen_area,
    points_in_box,
    points_in_polygon,
    project_polygon,
    sample_support_points,
    vote_occupancy,
    write_ply,
)
from nerase.geometry.box import intersection_volume
from nerase.geometry.nsa import raster_polygons
from nerase.geometry.plane import PlaneFit
from nerase.geometry.records import load_plane
from nerase.io import InputError, write_json
from nerase.morphology import dilate
from nerase.rays import Box, ray_box_intersect
from nerase.scene import Scene, load_masks
from nerase.steps.geometry import removal_geometry

# --------------------------------------------------------------------------------------------
# an analytic scene: cameras around a box standing on the plane z = 0
# --------------------------------------------------------------------------------------------

W, H = 64, 48
K = np.array([[55.0, 0.0, (W - 1) / 2], [0.0, 55.0, (H - 1) / 2], [0.0, 0.0, 1.0]])
BOX = Box(np.array([0.02, -0.01, 0.1]), np.eye(3), np.array([0.12, 0.08, 0.1]))
UP = PlaneFit(np.array([0.0, 0.0, 1.0]), 0.0, 0.0, 1.0, 1.0, 0)


def look_at(eye, target=(0.0, 0.0, 0.05), up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """c2w with OpenCV axes (x right, y down, z forward) looking from ``eye`` at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking along ``up``
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, :3] = np.stack([x, y, z], axis=1)
    m[:3, 3] = eye
    return m


def orbit(n=16, radius=1.0, height=0.6) -> list[np.ndarray]:
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return [look_at((radius * np.cos(a), radius * np.sin(a), height)) for a in ang]


def write_scene(root: Path, poses: list[np.ndarray]) -> Scene:
    """A normalized scene folder (scale 1, centre 0) with only cameras.json."""
    frames = [{"name": f"f{i:03d}", "width": W, "height": H, "fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2],
               "cy": K[1, 2], "c2w": p, "c2w_world": p, "split": "train", "image": f"images/f{i:03d}.png"}
              for i, p in enumerate(poses)]
    write_json(root / "cameras.json", {"version": 1, "normalization": {"scale": 1.0, "center": [0.0, 0.0, 0.0]},
                                       "frames": frames})
    return Scene(root)


def plane_t(o: np.ndarray, d: np.ndarray, height: float = 0.0) -> np.ndarray:
    """Ray parameter where the rays ``o + t d`` meet the plane z = ``height`` going down (inf otherwise)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d[:, 2] < -1e-12, (height - o[:, 2]) / d[:, 2], np.inf)


def render(scene: Scene, box: Box = BOX, surface=plane_t) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Exact masks (box in front of the surface) and z-depth (box or surface) per frame; ``surface(o,
    d)`` gives each ray's parameter at the scene behind the box (default the plane z = 0)."""
    masks, depths = [], []
    for fr in scene.frames:
        o, d, zs = camera_rays(fr.K, fr.c2w, fr.width, fr.height, dtype=np.float64)
        t_box, _, hit = ray_box_intersect(o, d, *box, dtype=np.float64)
        t_plane = surface(o, d)
        mask = hit & (t_box >= 0) & (t_box <= t_plane)
        t = np.where(mask, t_box, t_plane)
        masks.append(mask.reshape(fr.height, fr.width))
        depths.append(np.where(np.isfinite(t), t * zs, 0.0).reshape(fr.height, fr.width).astype(np.float32))
    return masks, depths


@pytest.fixture(scope="module")
def analytic(tmp_path_factory):
    scene = write_scene(tmp_path_factory.mktemp("analytic"), orbit())
    masks, depths = render(scene)
    return scene, masks, depths


def finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=np.float64))) for a in arrays)


# --------------------------------------------------------------------------------------------
# occupancy
# --------------------------------------------------------------------------------------------


def reference_depth(depth: np.ndarray, uv: np.ndarray, jump_rel: float = 0.02) -> np.ndarray:
    """The observed depth the vote uses, written out in numpy: bilinear on one surface, else nearest."""
    h, w = depth.shape
    u = np.clip(uv[:, 0], 0, w - 1.0)
    v = np.clip(uv[:, 1], 0, h - 1.0)
    u0 = np.minimum(np.floor(u).astype(int), w - 2)
    v0 = np.minimum(np.floor(v).astype(int), h - 2)
    fu, fv = u - u0, v - v0
    d = np.stack([depth[v0, u0], depth[v0, u0 + 1], depth[v0 + 1, u0], depth[v0 + 1, u0 + 1]], axis=1).astype(float)
    valid = d > 0
    dmin = np.where(valid, d, np.inf).min(axis=1)
    dmax = np.where(valid, d, 0.0).max(axis=1)
    bil = (d[:, 0] * (1 - fu) + d[:, 1] * fu) * (1 - fv) + (d[:, 2] * (1 - fu) + d[:, 3] * fu) * fv
    one_surface = valid.all(axis=1) & (dmax - dmin <= jump_rel * dmin)
    return np.where(one_surface, bil, np.where(np.isfinite(dmin), dmin, 0.0))


def test_vote_kernel_matches_numpy_reference(analytic) -> None:
    scene, masks, depths = analytic
    grid = vote_occupancy(scene, masks, bounds=np.array([[-0.2, -0.2, -0.05], [0.2, 0.2, 0.25]]), resolution=21,
                          depth=lambda i: depths[i])
    pts = grid.points
    votes = np.zeros(len(pts), int)
    observed = np.zeros(len(pts), int)
    tol = 0.25 * grid.voxel
    for i, fr in enumerate(scene.frames):
        uv, z = project_points(pts, fr.K, fr.c2w)
        obs = (z > 1e-6) & in_image(uv, fr.width, fr.height)
        inside = obs & (sample_bilinear(masks[i].astype(np.float32), uv) >= 0.5)
        dref = reference_depth(depths[i], uv)
        inside &= ~((dref > 0) & (z < dref - tol - 0.0005 * z))
        votes += inside
        observed += obs
    np.testing.assert_array_equal(grid.observed, observed)
    np.testing.assert_array_equal(grid.votes, votes)
    need = max(3, int(np.ceil(0.5 * len(scene))))
    np.testing.assert_array_equal(grid.occupied, (observed >= need) & (votes >= 0.9 * observed - 1e-9))


def test_occupancy_recovers_the_box_with_auto_bounds(analytic) -> None:
    scene, masks, depths = analytic
    grid = vote_occupancy(scene, masks, depth=lambda i: depths[i])
    occ = grid.occupied_points
    assert grid.occupied.any() and finite(grid.points)
    lo, hi = grid.bounds
    assert np.all(lo <= BOX.center - BOX.half_extents) and np.all(hi >= BOX.center + BOX.half_extents)
    above = occ[occ[:, 2] >= 0]
    # above the plane, the occupied set lies within half a pixel's footprint (1 cm here: 16 views of
    # 64 x 48 pixels) of the true box, and fills the box shrunk by a voxel
    assert points_in_box(above, BOX, tol=0.01).all()
    inner = points_in_box(grid.points, Box(BOX.center, BOX.axes, BOX.half_extents - grid.voxel))
    assert inner.sum() > 100 and grid.occupied[inner].all()
    assert not grid.touches_border().any()
    assert box_iou(fit_box(grid.largest_component().occupied_points, UP), BOX) > 0.85
    # without depth: the visual hull of 16 views, larger (the "roof" above the box) but containing it
    hull = vote_occupancy(scene, masks, bounds=grid.bounds, voxel=grid.voxel)
    assert hull.occupied.sum() > grid.occupied.sum() and hull.occupied[inner].all()


def test_occupancy_vertices_behind_every_camera_are_free(tmp_path) -> None:
    # a forward-facing rig at z = -2 looking along +z; the grid lies behind all cameras
    poses = [look_at((x, 0.0, -2.0), target=(x, 0.0, 0.0), up=(0.0, -1.0, 0.0)) for x in (-0.2, 0.0, 0.2)]
    scene = write_scene(tmp_path, poses)
    full = [np.ones((H, W), bool)] * 3
    grid = vote_occupancy(scene, full, bounds=np.array([[-1, -1, -5.0], [1, 1, -2.0]]), resolution=9)
    assert not grid.occupied.any() and grid.observed[grid.points[:, 2] < -2.0 + 1e-9].max() == 0
    assert finite(grid.points)
    # a grid around the cameras themselves (vertices at z = 0 in camera coordinates): no NaN either
    grid = vote_occupancy(scene, full, bounds=np.array([[-0.4, -0.1, -2.1], [0.4, 0.1, -1.9]]), resolution=9)
    assert finite(grid.points) and grid.votes.max() <= 3


def test_occupancy_empty_and_full_masks(analytic) -> None:
    scene, _, _ = analytic
    empty = [np.zeros((H, W), bool)] * len(scene)
    assert hull_bounds(scene, empty) is None
    grid = vote_occupancy(scene, empty)
    assert not grid.occupied.any() and grid.observed.max() > 0
    full = [np.ones((H, W), bool)] * len(scene)
    grid = vote_occupancy(scene, full, bounds=np.array([[-0.1, -0.1, 0.0], [0.1, 0.1, 0.2]]), resolution=9)
    assert grid.occupied.all()  # inside every frustum and every (full) mask
    with pytest.raises(InputError):
        fit_box(np.zeros((0, 3)), UP)


def test_object_cut_by_the_image_border_stays_whole(tmp_path) -> None:
    # close cameras aimed off the box: it touches the image border in most frames
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    poses = [look_at((0.35 * np.cos(a), 0.35 * np.sin(a), 0.3), target=(0.12 * np.cos(a + 1.5), 0.12 * np.sin(a + 1.5), 0.1))
             for a in ang]
    scene = write_scene(tmp_path, poses)
    masks, depths = render(scene)
    touching = sum(bool(m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any()) for m in masks)
    assert touching == len(scene)
    grid = vote_occupancy(scene, masks, depth=lambda i: depths[i])
    box = fit_box(grid.largest_component().occupied_points, UP, margin=0.5 * grid.voxel)
    assert box_iou(box, BOX) > 0.8
    nsa = never_seen_area(scene, box, UP, masks=masks)
    for uv in nsa.frame_polygons.values():
        uv = np.asarray(uv)
        assert uv[:, 0].min() >= -0.5 - 1e-9 and uv[:, 0].max() <= W - 0.5 + 1e-9
        assert uv[:, 1].min() >= -0.5 - 1e-9 and uv[:, 1].max() <= H - 0.5 + 1e-9


def test_hull_bounds_drop_a_frame_whose_mask_disagrees(analytic) -> None:
    scene, masks, _ = analytic
    bad = list(masks)
    bad[3] = np.zeros((H, W), bool)
    bad[3][:6, :6] = True  # a mask in the image corner: its frustum misses the box
    hb = hull_bounds(scene, bad)
    assert hb.dropped == [3]
    assert np.all(hb.lo <= BOX.center - BOX.half_extents + 1e-3) and np.all(hb.hi >= BOX.center + BOX.half_extents - 1e-3)


def test_write_ply_roundtrip_with_open3d(tmp_path) -> None:
    o3d = pytest.importorskip("open3d")
    pts = np.random.default_rng(0).normal(size=(50, 3)) + 1e4
    cols = np.random.default_rng(1).integers(0, 256, (50, 3)).astype(np.uint8)
    write_ply(tmp_path / "p.ply", pts, cols)
    pc = o3d.io.read_point_cloud(str(tmp_path / "p.ply"))
    np.testing.assert_allclose(np.asarray(pc.points), pts, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(pc.colors), cols / 255.0, atol=1e-6)
    write_ply(tmp_path / "q.ply", pts)
    assert len(o3d.io.read_point_cloud(str(tmp_path / "q.ply")).points) == 50
    with pytest.raises(ValueError):
        write_ply(tmp_path / "r.ply", np.full((2, 3), np.nan))


# --------------------------------------------------------------------------------------------
# plane
# --------------------------------------------------------------------------------------------

RNG = np.random.default_rng(5)


def plane_points(normal, point, n=600, extent=1.0, noise=1e-3, rng=RNG) -> tuple[np.ndarray, np.ndarray]:
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ab = rng.uniform(-extent, extent, (n, 2))
    pts = np.asarray(point, float) + ab[:, :1] * u + ab[:, 1:] * v + rng.normal(0, noise, (n, 1)) * normal
    return pts, normal


def angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(np.dot(a, b)), 0.0, 1.0))))


@pytest.mark.parametrize("method,loss", [("irls", "huber"), ("irls", "tukey"), ("ransac", "huber")])
def test_plane_ignores_20_percent_gross_outliers(method, loss) -> None:
    pts, normal = plane_points([0.3, -0.2, 1.0], [0.1, 0.2, -0.3])
    k = len(pts) // 5
    pts[:k] += RNG.uniform(-1, 1, (k, 3)) + normal * RNG.uniform(0.05, 1.0, (k, 1))  # one-sided: biasing
    fit = fit_plane(pts, method=method, loss=loss)
    assert angle_deg(fit.normal, normal) < 0.5
    assert abs(np.linalg.norm(fit.normal) - 1.0) < 1e-12
    assert 0.75 <= fit.inlier_fraction <= 0.85 and fit.inlier_residual < 3e-3 and 0 < fit.confidence <= 1
    assert not fit.inliers[:k].any() or fit.inliers[:k].mean() < 0.05
    assert np.abs(fit.signed_distance(pts[k:])).max() < 6e-3


def test_plane_through_origin_and_vertical_plane() -> None:
    pts, normal = plane_points([1.0, 0.0, -1.0], [0.0, 0.0, 0.0], noise=0.0)  # x = z, through the origin
    fit = fit_plane(pts)
    assert angle_deg(fit.normal, normal) < 1e-5 and abs(fit.offset) < 1e-12
    pts, normal = plane_points([1.0, 0.0, 0.0], [0.3, 5.0, -2.0], noise=1e-4)  # vertical plane x = 0.3
    fit = fit_plane(pts)
    assert angle_deg(fit.normal, normal) < 0.05
    assert abs(abs(fit.offset) - 0.3) < 1e-4


def test_plane_world_coordinates_1e4_in_float32() -> None:
    center = np.array([1.0e4, 2.0e4, 5.0e3])
    pts, normal = plane_points([0.0, -0.342, 0.94], center, noise=2e-4)
    fit = fit_plane(pts.astype(np.float32))
    assert angle_deg(fit.normal, normal) < 0.5
    assert np.abs(fit.signed_distance(pts)).max() < 5e-3  # float32 rounds 1e4 to ~1e-3
    assert abs(fit.signed_distance(center[None])[0]) < 1e-3


def test_plane_record_roundtrip(tmp_path) -> None:
    """plane.json holds a PlaneFit: as_dict, written and read back, gives the same plane."""
    pts, _ = plane_points([0.2, -0.3, 0.9], [0.1, 0.2, -0.4], noise=1e-3)
    fit = fit_plane(pts)
    rec = fit.as_dict()
    assert list(rec) == ["normal", "offset", "inlier_residual", "inlier_fraction", "confidence", "n_points"]
    write_json(tmp_path / "plane.json", {**rec, "depth_source": "sensor"})
    back = load_plane(tmp_path / "plane.json")  # read back through PlaneFit.from_dict
    assert isinstance(back, PlaneFit)
    assert np.array_equal(back.normal, fit.normal) and back.offset == fit.offset and back.inliers is None
    assert (back.inlier_residual, back.inlier_fraction, back.confidence, back.n_points) == (
        fit.inlier_residual, fit.inlier_fraction, fit.confidence, fit.n_points)
    write_json(tmp_path / "none.json", {"normal": None, "offset": None, "mode": "none"})
    assert load_plane(tmp_path / "none.json") is None


def test_plane_fails_clearly_without_a_plane() -> None:
    line = np.outer(np.linspace(0, 1, 100), [1.0, 2.0, 3.0]) + RNG.normal(0, 1e-7, (100, 3))
    with pytest.raises(InputError, match="collinear"):
        fit_plane(line)
    # a noisy line: its "plane" could be turned about the line at will; refused as too thick
    noisy = np.outer(np.linspace(0, 1, 200), [1.0, 2.0, 3.0]) + RNG.normal(0, 1e-2, (200, 3))
    with pytest.raises(InputError, match="collinear|no plane"):
        fit_plane(noisy)
    with pytest.raises(InputError, match="at least"):
        fit_plane(np.zeros((2, 3)))
    with pytest.raises(InputError, match="coincide"):
        fit_plane(np.ones((10, 3)))
    with pytest.raises(InputError, match="no plane|no consensus"):
        fit_plane(RNG.uniform(-1, 1, (400, 3)))  # a cloud: no thin plane
    with pytest.raises(InputError, match="at least"):
        fit_plane(np.full((20, 3), np.nan))
    with pytest.raises(ValueError):
        fit_plane(line, method="lsq")


def test_support_points_from_a_depth_function(analytic) -> None:
    scene, masks, depths = analytic
    sp = sample_support_points(scene, masks, depth_source=lambda i: depths[i], per_frame=50)
    assert len(sp.points) == 50 * len(scene) and finite(sp.points)
    assert set(sp.regions.values()) <= {"left", "right", "top", "bottom"}
    assert np.abs(sp.points[:, 2]).max() < 1e-6  # all on the plane z = 0 (none on the box)
    fit = fit_plane(sp.points).oriented_toward(np.array([0.0, 0.0, 1.0]))
    assert angle_deg(fit.normal, [0, 0, 1]) < 1e-6 and fit.normal[2] > 0
    with pytest.raises(InputError):
        sample_support_points(scene, [np.zeros((H, W), bool)] * len(scene), depth_source=lambda i: depths[i])


# --------------------------------------------------------------------------------------------
# box
# --------------------------------------------------------------------------------------------


def random_box(rng) -> Box:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Box(rng.normal(0, 0.3, 3), q.T, rng.uniform(0.1, 0.6, 3))


def test_box_iou_exact_against_monte_carlo() -> None:
    rng = np.random.default_rng(2)
    for _ in range(5):
        a, b = random_box(rng), random_box(rng)
        inter = intersection_volume(a, b)
        # Monte Carlo in a's frame (float64)
        s = rng.uniform(-1, 1, (400_000, 3)) * a.half_extents
        p = a.center + s @ a.axes
        mc = 8 * np.prod(a.half_extents) * points_in_box(p, b).mean()
        assert abs(inter - mc) < 0.01 * 8 * np.prod(a.half_extents) + 1e-12
    a = random_box(rng)
    assert abs(box_iou(a, a) - 1.0) < 1e-9
    far = Box(a.center + 10.0, a.axes, a.half_extents)
    assert box_iou(a, far) == 0.0
    unit = Box(np.zeros(3), np.eye(3), np.ones(3))
    touching = Box(np.array([2.0, 0.0, 0.0]), np.eye(3), np.ones(3))
    assert box_iou(unit, touching) == 0.0
    half = Box(np.array([1.0, 0.0, 0.0]), np.eye(3), np.ones(3))
    assert abs(box_iou(unit, half) - 1.0 / 3.0) < 1e-9
    # world coordinates ~1e4: same answer
    shift = np.array([1e4, -2e4, 5e3])
    assert abs(box_iou(Box(unit.center + shift, unit.axes, unit.half_extents),
                       Box(half.center + shift, half.axes, half.half_extents)) - 1.0 / 3.0) < 1e-9


def test_min_area_rect_of_a_rotated_rectangle() -> None:
    ang = np.deg2rad(27.0)
    d = np.array([np.cos(ang), np.sin(ang)])
    p = np.array([-d[1], d[0]])
    st = RNG.uniform([-2, -0.5], [2, 0.5], (500, 2))
    st = np.concatenate([st, [[-2, -0.5], [2, -0.5], [2, 0.5], [-2, 0.5]]])
    xy = st[:, :1] * d + st[:, 1:] * p + [3.0, -1.0]
    dd, lo, hi = min_area_rect(xy)
    assert abs(abs(dd @ d) - 1.0) < 1e-9
    np.testing.assert_allclose(hi - lo, [4.0, 1.0], atol=1e-9)
    d1, lo1, hi1 = min_area_rect(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))  # collinear
    assert abs(hi1[1] - lo1[1]) < 1e-12 and abs(hi1[0] - lo1[0] - np.sqrt(8)) < 1e-9


def test_fit_box_stands_on_a_tilted_plane() -> None:
    n = np.array([0.0, -np.sin(0.3), np.cos(0.3)])
    plane = PlaneFit(-n, 0.0, 0.0, 1.0, 1.0, 0)  # normal pointing AWAY from the object: fit_box flips it
    u = np.array([1.0, 0.0, 0.0])
    v = np.cross(n, u)
    a0 = np.cos(0.4) * u + np.sin(0.4) * v
    a1 = np.cross(n, a0)
    true = Box(0.2 * n + 0.1 * u, np.stack([a0, a1, n]), np.array([0.3, 0.15, 0.2]))
    pts = true.center + (RNG.uniform(-1, 1, (20000, 3)) * true.half_extents) @ true.axes
    below = pts - 0.05 * n  # some points under the surface (the hull's cone): ignored
    box = fit_box(np.concatenate([pts, below[:500]]), plane)
    assert box_iou(box, true) > 0.97
    assert np.allclose(box.axes[2], n) and abs(np.linalg.det(box.axes) - 1) < 1e-9
    corners_h = (np.array([box.center]) - box.axes[2] * box.half_extents[2]) @ n
    assert abs(corners_h[0]) < 1e-12  # the bottom face lies on the plane
    grown = fit_box(pts, plane, margin=0.01)
    np.testing.assert_allclose(grown.half_extents - box.half_extents, [0.01, 0.01, 0.005], atol=1e-3)
    flat = pts - ((pts @ n)[:, None]) * n  # all on the plane: no height, no box
    with pytest.raises(InputError, match="above"):
        fit_box(flat, plane)
    with pytest.raises(ValueError):
        fit_box(pts, plane, margin=-1.0)


# --------------------------------------------------------------------------------------------
# never-seen area
# --------------------------------------------------------------------------------------------


def overhead(height=1.0) -> np.ndarray:
    """A camera straight above the origin looking down (its centre ray has zero x, y components)."""
    m = np.eye(4)
    m[:3, :3] = np.diag([1.0, -1.0, -1.0])
    m[:3, 3] = [0.0, 0.0, height]
    return m


def test_nsa_single_overhead_camera_is_the_box_shadow(tmp_path) -> None:
    box = Box(np.array([0.0, 0.0, 0.1]), np.eye(3), np.array([0.1, 0.1, 0.1]))
    scene = write_scene(tmp_path, [overhead(1.0)])
    nsa = never_seen_area(scene, box, UP, cell=0.002, margin=0.06)
    # from (0, 0, 1) the box top (z = 0.2) hides the plane out to 0.1 / 0.8 = 0.125: a 0.25 square
    assert abs(nsa.area - 0.25**2) < 0.25 * 4 * 0.002 + 1e-9
    assert np.abs(nsa.polygon_3d[:, 2]).max() < 1e-12 and not nsa.truncated
    xy = nsa.polygon_3d[:, :2]
    assert np.abs(np.abs(xy).max(axis=0) - 0.125).max() <= 0.002
    # rays straight down the box's faces' directions (zero components) stay finite
    assert finite(nsa.polygon_3d) and "f000" in nsa.frame_polygons
    assert finite(np.asarray(nsa.frame_polygons["f000"]))


def test_nsa_orbit_is_the_footprint_and_masks_make_it_exact(analytic) -> None:
    scene, masks, _ = analytic
    nsa = never_seen_area(scene, BOX, UP)
    footprint = 4 * BOX.half_extents[0] * BOX.half_extents[1]
    assert abs(nsa.area - footprint) / footprint < 0.05
    cells = np.stack(np.nonzero(nsa.raster), axis=1)
    g = nsa.grid
    centres = g["origin"] + (cells[:, 1:2] * g["u_axis"] + cells[:, :1] * g["v_axis"]) * g["cell_size"]
    assert points_in_box(centres, BOX, tol=2 * g["cell_size"]).all()
    # the union of the polygons covers every NSA cell
    inside = np.zeros(len(centres), bool)
    for poly in nsa.polygons_3d:
        inside |= points_in_polygon(centres[:, :2], poly[:, :2])
    assert inside.all()
    # an oversized box: the masks bring the NSA back to the true footprint
    big = Box(BOX.center + [0, 0, 0.03], BOX.axes, BOX.half_extents * [1.5, 1.5, 1.3])
    loose = never_seen_area(scene, big, UP)
    tight = never_seen_area(scene, big, UP, masks=masks)
    assert loose.area > 1.8 * footprint
    # conservative (a pixel position is covered when any of its 2 x 2 pixels is): slightly larger;
    # pixels are 2 cm wide here
    assert 0.98 * footprint <= tight.area <= 1.2 * footprint
    assert len(tight.frame_polygons) == len(scene)


def test_nsa_depth_hides_what_a_short_mask_shows(analytic) -> None:
    """Masks that fall short of the object in some views (or miss another object in front) let
    those views see the footprint through it; with the depth, a view whose depth at a cell's pixel
    is nearer than the cell does not see it, and the never-seen area is the footprint again. Where
    the depth has no value the masks decide as before; a depth of the wrong size is refused."""
    scene, masks, depths = analytic
    exact = never_seen_area(scene, BOX, UP, masks=masks)
    short = [np.zeros_like(m) if k % 4 == 0 else m for k, m in enumerate(masks)]  # four views lost their mask
    shown = never_seen_area(scene, BOX, UP, masks=short)
    hidden = never_seen_area(scene, BOX, UP, masks=short, depth=lambda i: depths[i])
    # all but a band along the footprint's edges, where the object's own surface is as deep as the
    # plane (within HIDDEN_REL) and depth cannot tell them apart
    assert shown.area < 0.6 * exact.area and hidden.area > 0.8 * exact.area, (shown.area, hidden.area, exact.area)
    assert hidden.area <= exact.area
    holes = never_seen_area(scene, BOX, UP, masks=short, depth=lambda i: np.zeros_like(depths[i]))
    assert holes.area == shown.area
    # the plane's own depth hides nothing: the same area as without depth
    plane_only = [np.where(m, 0.0, d) for m, d in zip(masks, depths, strict=True)]
    assert never_seen_area(scene, BOX, UP, masks=masks, depth=lambda i: plane_only[i]).area == exact.area
    with pytest.raises(InputError, match=r"depth is \(32, 24\), the frame 64x48"):
        never_seen_area(scene, BOX, UP, masks=masks, depth=lambda i: np.zeros((24, 32)))


def test_nsa_ends_where_the_support_ends(tmp_path) -> None:
    """A forward-facing sweep at a box on a bench whose top (the plane z = 0) ends 3 cm behind the
    box, the floor 0.45 below: no photo sees the plane behind the box, where it runs on in mid-air.
    The masks alone make that mid-air part of the never-seen area; with depth, the views that look
    past the plane beside the box (the floor far below it) say the support ends there, and the
    area stops at the bench's edge, the footprint kept whole."""
    edge, floor = 0.1, -0.45
    poses = [look_at((np.sin(a), -np.cos(a), 0.5)) for a in np.radians(np.linspace(-20, 20, 9))]
    scene = write_scene(tmp_path, poses)

    def bench(o, d):  # the bench top where y < edge, else the floor below
        t_top = plane_t(o, d)
        on_top = o[:, 1] + np.where(np.isfinite(t_top), t_top, 0.0) * d[:, 1] < edge
        return np.where(on_top, t_top, plane_t(o, d, floor))

    masks, depths = render(scene, BOX, bench)

    def cell_y(nsa):
        g = nsa.grid
        rows, cols = np.nonzero(nsa.raster)
        return (g["origin"] + (cols[:, None] * g["u_axis"] + rows[:, None] * g["v_axis"]) * g["cell_size"])[:, 1]

    footprint = 4 * BOX.half_extents[0] * BOX.half_extents[1]
    masks_only = never_seen_area(scene, BOX, UP, masks=masks, margin=0.15)  # one grid for both
    assert cell_y(masks_only).max() > edge + 0.1 and masks_only.off_support_area == 0.0
    nsa = never_seen_area(scene, BOX, UP, masks=masks, depth=lambda i: depths[i], margin=0.15)
    cell = nsa.grid["cell_size"]
    assert cell_y(nsa).max() <= edge + 2 * cell, cell_y(nsa).max()
    assert nsa.area >= 0.95 * footprint
    # what was left out is the mid-air part: with it the area is the masks' alone again
    assert nsa.off_support_area > 0.7 * (masks_only.area - footprint)
    assert abs(nsa.area + nsa.off_support_area - masks_only.area) < 0.05 * masks_only.area
    # the automatic grid stops growing once the area no longer runs on behind the box
    assert not never_seen_area(scene, BOX, UP, masks=masks, depth=lambda i: depths[i]).truncated


def test_nsa_camera_inside_the_box_and_grazing_camera(tmp_path) -> None:
    box = Box(np.array([0.0, 0.0, 0.1]), np.eye(3), np.array([0.1, 0.1, 0.1]))
    inside = overhead(0.15)  # inside the box
    grazing = look_at((1.0, 0.0, 1e-9), target=(0.0, 0.0, 0.0))  # rays nearly parallel to the plane
    on_plane = look_at((0.0, 1.0, 0.0), target=(0.0, 0.0, 0.0))  # exactly on the plane: skipped
    scene = write_scene(tmp_path, [inside, grazing, on_plane])
    nsa = never_seen_area(scene, box, UP, cell=0.005, margin=0.05)
    assert finite(nsa.polygon_3d) and nsa.area > 0
    # the camera inside the box sees nothing of the footprint (conservative), the grazing one the far
    # side only: the footprint is never seen
    footprint = 0.04
    assert nsa.area >= footprint * 0.95
    o = np.broadcast_to(inside[:3, 3], (3, 3))
    t0, t1, hit = ray_box_intersect(o, np.eye(3), *box)
    assert hit.all() and np.all(t0 < 0) and finite(t0, t1)


def test_project_polygon_clips_behind_camera_and_to_image() -> None:
    cam = look_at((0.0, -1.0, 0.3), target=(0.0, 0.0, 0.3))
    square = np.array([[-0.5, -2.0, 0.0], [0.5, -2.0, 0.0], [0.5, 2.0, 0.0], [-0.5, 2.0, 0.0]])  # half behind
    uv = project_polygon(square, K, cam, W, H)
    assert len(uv) >= 3 and finite(uv)
    assert uv[:, 0].min() >= -0.5 and uv[:, 0].max() <= W - 0.5 and uv[:, 1].max() <= H - 0.5
    behind = square.copy()
    behind[:, 1] = -3.0
    assert len(project_polygon(behind, K, cam, W, H)) == 0
    # raster polygons trace cell edges: a single cell is a unit square
    r = np.zeros((5, 5), bool)
    r[2, 3] = True
    (poly,) = raster_polygons(r)
    assert abs(cv2.contourArea(poly.astype(np.float32)) - 1.0) < 1e-6


def test_draw_geometry_writes_a_png(analytic, tmp_path) -> None:
    scene, masks, depths = analytic
    nsa = never_seen_area(scene, BOX, UP, masks=masks)
    img = np.full((H, W, 3), 128, np.uint8)
    pts = np.random.default_rng(0).uniform(-0.3, 0.3, (30, 3)) * [1, 1, 0]
    fr = scene.frames[0]
    out = draw_geometry(img, fr.K, fr.c2w, UP, BOX, nsa, points=pts, path=tmp_path / "g.png")
    assert out.shape == (2 * H, 2 * W, 3) and (out != 128).any()
    assert cv2.imread(str(tmp_path / "g.png")).shape == out.shape
    # a camera inside the box, looking down: everything clipped, nothing breaks
    draw_geometry(img, K, overhead(0.15), UP, BOX, nsa, points=pts)
    draw_geometry(img, K, fr.c2w, UP, None, None)


# --------------------------------------------------------------------------------------------
# tiny simulated captures against the simulator's truth
# --------------------------------------------------------------------------------------------


def geometry_spec(name: str, size=(128, 96), **over) -> dict:
    return tiny_spec(name, seed=3, frames=24, size=size, **over)


SIM_CASES = {
    "box": geometry_spec("tbox"),
    # a tilted support around world coordinates of 1e4 m, and a round object
    "far_can": geometry_spec("tfar", support=floor(origin=[1.0e4, -2.0e4, 5.0e3], tilt_deg=15.0),
                             objects=[{"name": "can", "shape": "cylinder", "radius": 0.06, "height": 0.15}]),
    # a ball: its NSA is ~3 px across at 256 x 192 (22 % area error at 128 x 96, where it is 1.5 px)
    "ball": geometry_spec("tball", size=(256, 192),
                          objects=[{"name": "ball", "shape": "sphere", "radius": 0.07, "texture": "noise"}]),
}


@pytest.fixture(scope="module", params=sorted(SIM_CASES))
def simulated(request, tmp_path_factory):
    root = tmp_path_factory.mktemp(request.param)
    scene = simulate_and_import(root, SIM_CASES[request.param], request.param)
    with open(root / "gt" / "scene.json") as fh:
        truth = json.load(fh)
    return scene, truth, root


def test_geometry_on_simulated_capture_meets_targets(simulated) -> None:
    scene, truth, root = simulated
    obj = truth["objects"][0]
    masks = load_masks(scene, root / "gt" / "masks" / obj["name"])
    plane = fit_plane(sample_support_points(scene, masks, "sensor").points)
    grid = vote_occupancy(scene, masks, depth="sensor").largest_component()
    box = fit_box(grid.occupied_points, plane)
    nsa = never_seen_area(scene, box, plane, masks=masks)

    # plane (world units; offset in the normalized frame, see benchmarks/geometry_bench.py)
    n_true = np.asarray(truth["plane"]["normal"])
    sign = 1.0 if plane.normal @ n_true >= 0 else -1.0
    assert angle_deg(plane.normal, n_true) <= 0.5
    d_true = scene.scale * (truth["plane"]["offset"] + n_true @ scene.center)
    assert abs(sign * plane.offset - d_true) / scene.scale <= 0.005 * (2.0 / scene.scale)
    # box: exact IoU in world units (the can's box may turn about the normal: check both are >= 0.8)
    b = obj["box"]
    true_box = Box(np.array(b["center"]), np.array(b["axes"]), np.array(b["half_extents"]))
    world = Box(scene.to_world(box.center[None])[0], box.axes, box.half_extents / scene.scale)
    assert box_iou(world, true_box) >= 0.8
    # NSA: area within 15 %, true NSA cells inside the polygon
    t = truth["nsa"][0]
    true_area = t["area_m2"]
    assert abs(nsa.area / scene.scale**2 - true_area) / true_area <= 0.15
    raster = cv2.imread(str(root / "gt" / t["raster"]), cv2.IMREAD_GRAYSCALE) > 0
    rr, cc = np.nonzero(raster)
    g = t["grid"]
    centres = np.asarray(g["origin"]) + (cc[:, None] * np.asarray(g["u_axis"]) + rr[:, None] * np.asarray(g["v_axis"])) * g["cell_size"]
    pu, pv, po = (np.asarray(truth["plane"][k]) for k in ("u_axis", "v_axis", "origin"))

    def xy(p):
        return np.stack([(p - po) @ pu, (p - po) @ pv], axis=1)

    inside = np.zeros(len(centres), bool)
    for poly in nsa.polygons_3d:
        inside |= points_in_polygon(xy(centres), xy(scene.to_world(poly)))
    assert inside.mean() >= 0.95
    assert len(nsa.frame_polygons) >= len(scene) // 2


def test_geometry_without_a_plane_writes_a_principal_axes_box_and_no_nsa(simulated, tmp_path) -> None:
    """geometry.plane: none (objects on no plane the depth can show): no plane is fitted, the box
    follows the occupancy's principal axes and still covers the object, and there is no NSA."""
    scene, truth, root = simulated
    obj = truth["objects"][0]
    masks_dir = tmp_path / "masks"
    masks_dir.mkdir()
    for f in scene.frames:
        cv2.imwrite(str(masks_dir / f"{f.name}.png"), cv2.imread(str(root / "gt" / "masks" / obj["name"] / f"{f.name}.png")))
    report = removal_geometry(scene.root, masks_dir, tmp_path / "geo", plane_mode="none")
    assert report["plane"] is None
    plane = json.loads((tmp_path / "geo" / "plane.json").read_text())
    nsa = json.loads((tmp_path / "geo" / "nsa.json").read_text())
    assert plane["normal"] is None and plane["mode"] == "none" and nsa["frame_polygons"] == {} and nsa["area"] == 0
    b = json.loads((tmp_path / "geo" / "box.json").read_text())
    box = Box(scene.to_world(np.asarray(b["center"])[None])[0], np.asarray(b["axes"]), np.asarray(b["half_extents"]) / scene.scale)
    t = obj["box"]
    true_box = Box(np.array(t["center"]), np.array(t["axes"]), np.array(t["half_extents"]))
    assert box_iou(box, true_box) > 0.5
    assert (tmp_path / "geo" / "geometry.png").is_file()
    with pytest.raises(ValueError, match="plane_mode"):
        removal_geometry(scene.root, masks_dir, tmp_path / "geo2", plane_mode="guess")


# --------------------------------------------------------------------------------------------
# the geometry step's mask folder
# --------------------------------------------------------------------------------------------


def write_sensor_scene(root: Path, poses: list[np.ndarray]) -> tuple[Scene, list[np.ndarray]]:
    """The analytic scene as an imported scene folder: grey images and exact sensor depth (a
    frame in three held out, as ``holdout`` splits them); returns it and its exact masks."""
    scene = write_scene(root, poses)
    masks, depths = render(scene)
    (root / "images").mkdir()
    (root / "depth").mkdir()
    cams = json.loads((root / "cameras.json").read_text())
    for k, (f, m, d) in enumerate(zip(cams["frames"], masks, depths, strict=True)):
        cv2.imwrite(str(root / f["image"]), np.where(m[..., None], 200, 90).astype(np.uint8).repeat(3, axis=2))
        f["depth"] = f"depth/{f['name']}.npy"
        np.save(root / f["depth"], d)
        f["split"] = "eval" if k % 3 == 2 else "train"
    write_json(root / "cameras.json", cams)
    return Scene(root), masks


def test_geometry_step_refuses_a_frame_without_a_mask(tmp_path) -> None:
    """The mask step writes a mask for every training frame; a mask folder that lacks one is an
    error naming the missing file, not a frame the occupancy vote, the plane and the never-seen
    area silently leave out. A held-out frame's mask is never read: without it the outputs are
    the same."""
    scene, masks = write_sensor_scene(tmp_path / "scene", orbit(12))
    folder = tmp_path / "masks"
    folder.mkdir()
    for name, m in zip(scene.names, masks, strict=True):
        cv2.imwrite(str(folder / f"{name}.png"), m.astype(np.uint8) * 255)
    report = removal_geometry(scene.root, folder, tmp_path / "geo")  # every frame masked: the step runs
    assert report["objects"] == 1 and report["depth"] == "sensor"
    k = scene.indices("train")[1]
    gone = folder / f"{scene.names[k]}.png"
    gone.rename(tmp_path / "aside.png")
    with pytest.raises(InputError, match=re.escape(f"{gone}: mask missing for frame {scene.names[k]}")):
        removal_geometry(scene.root, folder, tmp_path / "geo2")
    (tmp_path / "aside.png").rename(gone)
    for k in scene.indices("eval"):
        (folder / f"{scene.names[k]}.png").unlink()
    removal_geometry(scene.root, folder, tmp_path / "geo_no_eval")
    for name in ("box.json", "plane.json", "nsa.json", "box_pca.json", "nsa_pca.json", "occupancy.ply"):
        assert (tmp_path / "geo" / name).read_bytes() == (tmp_path / "geo_no_eval" / name).read_bytes(), name
    small = folder / f"{scene.names[0]}.png"
    cv2.imwrite(str(small), cv2.resize(masks[0].astype(np.uint8) * 255, (W // 2, H // 2)))
    with pytest.raises(InputError, match=re.escape(f"{small}: mask is {W // 2}x{H // 2}")):
        removal_geometry(scene.root, folder, tmp_path / "geo3")
    assert not (tmp_path / "geo2").exists() and not (tmp_path / "geo3").exists()


def test_occupancy_votes_with_the_masks_shrunk_back_by_the_mask_steps_margin(tmp_path) -> None:
    """The mask step grows every mask by ``dilation_px`` (a margin for erasing). Where no depth
    carves the grown silhouettes back (here: no depth in a band around the object, as an estimate
    leaves at grazing views), the visual hull grows by that margin on every side; the geometry
    step undoes the dilation before the vote (``mask_dilation_px``) and the box, and with it the
    never-seen area under it, comes out as from the object's own masks."""
    scene, masks = write_sensor_scene(tmp_path / "scene", orbit(12))
    for f, m in zip(scene.frames, masks, strict=True):
        d = np.load(scene.root / f.depth)
        np.save(scene.root / f.depth, np.where(dilate(m, 5) & ~m, 0.0, d).astype(np.float32))
    boxes, areas = {}, {}
    for grown, undo in ((0, 0), (2, 0), (2, 2)):
        folder = tmp_path / f"masks_{grown}_{undo}"
        folder.mkdir()
        for name, m in zip(scene.names, masks, strict=True):
            cv2.imwrite(str(folder / f"{name}.png"), (dilate(m, grown) if grown else m).astype(np.uint8) * 255)
        geo = tmp_path / f"geo_{grown}_{undo}"
        report = removal_geometry(scene.root, folder, geo, mask_dilation_px=undo)
        b = json.loads((geo / "box.json").read_text())
        boxes[grown, undo] = box_iou(Box(np.asarray(b["center"]), np.asarray(b["axes"]), np.asarray(b["half_extents"])), BOX)
        areas[grown, undo] = report["nsa_area_world_m2"]
    assert boxes[2, 0] < boxes[0, 0] - 0.1, boxes  # the grown hull
    assert abs(boxes[2, 2] - boxes[0, 0]) < 0.05, boxes
    assert abs(areas[2, 2] / areas[0, 0] - 1) < 0.05 and areas[2, 0] > 1.5 * areas[0, 0], areas  # it follows the box
    with pytest.raises(ValueError, match="mask_dilation_px must be >= 0"):
        removal_geometry(scene.root, tmp_path / "masks_0_0", tmp_path / "geo_bad", mask_dilation_px=-1)
