"""Tests for nerase.camera: rays, z-depth lift, projection, image sampling, homographies, look-at, paths."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nerase.camera import (
    FAR_T,
    FORWARD_SPREAD_DEG,
    NEAR,
    NEAR_T,
    axis_spread_deg,
    camera_rays,
    camera_to_pixels,
    faces_forward,
    in_image,
    lift_depth,
    look_at,
    plane_homography,
    project_points,
    sample_bilinear,
    smooth_path,
    world_to_camera,
)


def rot(axis: str, deg: float) -> np.ndarray:
    """The right-handed rotation by ``deg`` degrees about the world ``axis``."""
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def pose(r: np.ndarray, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def intrinsics(fx, fy, cx, cy, skew=0.0) -> np.ndarray:
    return np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def pixel_grid(w: int, h: int) -> np.ndarray:
    """(u, v) of every pixel in row-major order."""
    vv, uu = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    return np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)


K_SKEW = intrinsics(40.0, 42.0, 15.3, 11.7, skew=3.5)
C2W = pose(rot("z", 10) @ rot("y", -40) @ rot("x", 25), [0.5, 0.2, -3.0])


def test_bounds_constants() -> None:
    assert 0 < NEAR < NEAR_T < FAR_T


# --------------------------------------------------------------------------------------------
# camera_rays
# --------------------------------------------------------------------------------------------


def test_centre_pixel_looks_forward_and_rays_are_unit():
    w, h = 7, 5
    K = np.array([[50.0, 0, (w - 1) / 2], [0, 60.0, (h - 1) / 2], [0, 0, 1]])
    c2w = pose(rot("y", 30) @ rot("x", -20), [1.0, -2.0, 3.0])
    o, d, z = camera_rays(K, c2w, w, h)
    assert o.shape == (w * h, 3) and d.shape == (w * h, 3) and z.shape == (w * h,)
    assert o.dtype == np.float32 and d.dtype == np.float32 and z.dtype == np.float32
    centre = (h - 1) // 2 * w + (w - 1) // 2  # row-major index of pixel ((w-1)/2, (h-1)/2)
    np.testing.assert_allclose(d[centre], c2w[:3, 2], atol=1e-6)
    assert z[centre] == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(o, np.broadcast_to(c2w[:3, 3], o.shape), atol=1e-6)
    # identity pose: the centre pixel looks along +z, pixel (0, 0) up-left (x < 0, y < 0)
    _, d0, _ = camera_rays(K, np.eye(4), w, h)
    np.testing.assert_allclose(d0[centre], [0, 0, 1], atol=1e-7)
    assert d0[0, 0] < 0 and d0[0, 1] < 0


def test_rays_project_back_to_their_pixels_and_zscale():
    w, h = 32, 24
    K = np.array([[40.0, 0, 15.3], [0, 42.0, 11.7], [0, 0, 1]])
    o, d, zs = camera_rays(K, C2W, w, h, dtype=np.float64)
    assert d.dtype == np.float64
    t = np.linspace(0.5, 4.0, w * h)
    p = o + t[:, None] * d
    x_cam = (p - C2W[:3, 3]) @ C2W[:3, :3]  # R^T (p - C)
    uv = (x_cam @ K.T)[:, :2] / x_cam[:, 2:3]
    np.testing.assert_allclose(uv, pixel_grid(w, h), atol=1e-9)
    # z-depth = ray distance * zscale
    np.testing.assert_allclose(x_cam[:, 2], t * zs, rtol=1e-12)
    assert np.all(zs > 0) and np.all(zs <= 1)


def test_pixels_argument_matches_row_major_order():
    w, h = 9, 6
    K = np.array([[20.0, 0, 4.0], [0, 20.0, 2.5], [0, 0, 1]])
    c2w = pose(rot("x", 15), [0, 1, 0])
    _, d_all, z_all = camera_rays(K, c2w, w, h)
    pix = np.array([[0, 0], [8, 0], [3, 4], [8, 5]])
    o, d, z = camera_rays(K, c2w, w, h, pixels=pix)
    idx = pix[:, 1] * w + pix[:, 0]
    np.testing.assert_array_equal(d, d_all[idx])
    np.testing.assert_array_equal(z, z_all[idx])
    assert o.shape == (4, 3)


def test_camera_rays_rejects_bad_shapes():
    with pytest.raises(ValueError, match="K must be 3x3"):
        camera_rays(np.eye(2), np.eye(4), 2, 2)
    with pytest.raises(ValueError, match="c2w must be"):
        camera_rays(np.eye(3), np.eye(3), 2, 2)


# --------------------------------------------------------------------------------------------
# lift_depth and projection
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("K", [intrinsics(40.0, 42.0, 15.3, 11.7), K_SKEW], ids=["pinhole", "skew"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_lift_then_project_round_trip(K, dtype):
    w, h = 32, 24
    z = np.random.default_rng(0).uniform(0.2, 5.0, (h, w)).astype(dtype)
    pts = lift_depth(z, K, C2W)
    assert pts.shape == (h, w, 3) and pts.dtype == np.float64
    uv, zz = project_points(pts, K, C2W)
    np.testing.assert_allclose(uv, pixel_grid(w, h), atol=1e-9)
    np.testing.assert_allclose(zz, z.astype(np.float64).ravel(), rtol=1e-12)
    # the same with explicit (fractional) pixels, in any shape
    u = np.array([[0.25, 3.5], [31.0, 17.75]])
    v = np.array([[0.0, 23.0], [11.7, 5.5]])
    zs = np.array([[1.0, 2.0], [0.5, 4.0]])
    p = lift_depth(zs, K, C2W, u, v)
    assert p.shape == (2, 2, 3)
    uv, zz = project_points(p, K, C2W)
    np.testing.assert_allclose(uv, np.stack([u.ravel(), v.ravel()], axis=1), atol=1e-9)
    np.testing.assert_allclose(zz, zs.ravel(), rtol=1e-12)


def test_lift_depth_is_the_pinhole_formula_bit_for_bit():
    """The copies it replaced computed exactly this; skew-free scenes depend on the same bits."""
    K = intrinsics(517.3, 516.5, 318.6, 255.3)
    rng = np.random.default_rng(1)
    z = rng.uniform(0.1, 8.0, (48, 64)).astype(np.float32)
    v, u = np.mgrid[0:48, 0:64].astype(np.float64)
    z64 = z.astype(np.float64)
    cam = np.stack([(u - K[0, 2]) / K[0, 0] * z64, (v - K[1, 2]) / K[1, 1] * z64, z64], axis=-1)
    np.testing.assert_array_equal(lift_depth(z, K, C2W), cam @ C2W[:3, :3].T + C2W[:3, 3])
    vi, ui = np.nonzero(z > 4.0)  # integer pixels, flat
    want = np.stack([(ui - K[0, 2]) / K[0, 0] * z64[vi, ui], (vi - K[1, 2]) / K[1, 1] * z64[vi, ui], z64[vi, ui]], axis=1)
    np.testing.assert_array_equal(lift_depth(z[vi, ui], K, C2W, ui, vi), want @ C2W[:3, :3].T + C2W[:3, 3])


def test_lift_depth_agrees_with_camera_rays():
    w, h = 16, 12
    K = intrinsics(20.0, 21.0, 7.2, 5.9)
    z = np.random.default_rng(2).uniform(0.5, 3.0, (h, w))
    o, d, zscale = camera_rays(K, C2W, w, h, dtype=np.float64)
    along_rays = o + (z.ravel() / zscale)[:, None] * d  # ray distance = z-depth / zscale
    np.testing.assert_allclose(lift_depth(z, K, C2W).reshape(-1, 3), along_rays, atol=1e-12)


def test_lift_depth_needs_both_pixel_coordinates():
    with pytest.raises(ValueError, match="both u and v"):
        lift_depth(np.ones(3), K_SKEW, C2W, u=np.zeros(3))


def test_project_points_behind_the_camera_gives_finite_uv():
    K = intrinsics(50.0, 50.0, 10.0, 8.0)
    c2w = np.eye(4)
    pts = np.array([[0.3, -0.2, -1.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.5, 0.5, NEAR / 2], [0.1, 0.1, 2.0]])
    uv, z = project_points(pts, K, c2w)
    assert np.all(np.isfinite(uv))
    np.testing.assert_array_equal(z, pts[:, 2])
    assert list(z > NEAR) == [False, False, False, False, True]
    np.testing.assert_allclose(uv[4], [50 * 0.05 + 10, 50 * 0.05 + 8])


def test_project_points_is_world_to_camera_then_pixels():
    rng = np.random.default_rng(3)
    pts = C2W[:3, 3] + C2W[:3, 2] * 2.0 + rng.normal(0, 0.5, (50, 3))
    cam = world_to_camera(pts, C2W)
    np.testing.assert_allclose(cam, (pts - C2W[:3, 3]) @ C2W[:3, :3], rtol=0, atol=0)
    uv, z = project_points(pts, K_SKEW, C2W)
    assert np.all(z > NEAR)
    np.testing.assert_array_equal(uv, camera_to_pixels(cam, K_SKEW))
    np.testing.assert_allclose(uv, (cam @ K_SKEW.T)[:, :2] / cam[:, 2:3], atol=1e-10)


def test_far_world_scale_round_trip():
    """A camera 1e4 world units from the origin, points a few units in front of it."""
    K = intrinsics(600.0, 600.0, 319.5, 239.5, skew=0.25)
    c2w = pose(rot("x", -70) @ rot("z", 33), [1e4 + 0.123, -2e4 + 0.456, 3e4 + 0.789])
    w, h = 640, 480
    z = np.random.default_rng(4).uniform(0.5, 10.0, (h, w))
    pts = lift_depth(z, K, c2w)
    assert np.abs(pts).max() > 3e4
    uv, zz = project_points(pts, K, c2w)
    np.testing.assert_allclose(uv, pixel_grid(w, h), atol=1e-6)
    np.testing.assert_allclose(zz, z.ravel(), rtol=1e-9)


def test_grazing_angles():
    """Points almost in the camera's image plane project far off the image but finitely; a very wide
    camera's rays stay unit with zscale small but positive."""
    K = intrinsics(50.0, 50.0, 10.0, 8.0)
    pts = np.array([[1.0, 0.0, 1e-5], [0.0, -1.0, 2e-6], [1.0, 1.0, NEAR * 1.0001]])
    uv, z = project_points(pts, K, np.eye(4))
    assert np.all(np.isfinite(uv)) and np.all(z > NEAR)
    assert uv[0, 0] > 1e6 and uv[1, 1] < -1e6
    assert not in_image(uv, 20, 16).any()
    wide = intrinsics(0.01, 0.01, 63.5, 47.5)  # ~179.98 degree field of view
    _, d, zs = camera_rays(wide, C2W, 128, 96, dtype=np.float64)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.all(zs > 0) and zs.min() < 1e-3
    corner = np.array([[0.0, 0.0]])
    _, _, zc = camera_rays(wide, C2W, 128, 96, pixels=corner, dtype=np.float64)
    p = lift_depth(np.array([1.0]), wide, C2W, corner[:, 0], corner[:, 1])
    uv, zz = project_points(p, wide, C2W)
    np.testing.assert_allclose(uv, corner, atol=1e-6)
    assert zz[0] == pytest.approx(1.0, rel=1e-12) and zc[0] > 0


# --------------------------------------------------------------------------------------------
# in_image, sample_bilinear
# --------------------------------------------------------------------------------------------


def test_in_image_edges():
    w, h = 4, 3
    eps = 1e-9
    uv = np.array([
        [-0.5, -0.5], [w - 0.5, h - 0.5], [0.0, 0.0], [w - 1.0, h - 1.0],  # on: edges inclusive
        [-0.5 - eps, 0.0], [w - 0.5 + eps, 0.0], [0.0, -0.5 - eps], [0.0, h - 0.5 + eps],  # just off
        [np.nan, 0.0], [np.inf, 1.0],
    ])
    assert in_image(uv, w, h).tolist() == [True] * 4 + [False] * 6


def test_sample_bilinear_at_centres_edges_and_between():
    img = np.arange(12, dtype=np.uint8).reshape(3, 4) * 10  # img[v, u]
    vv, uu = np.mgrid[0:3, 0:4]
    centres = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)
    out = sample_bilinear(img, centres)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, img.ravel().astype(np.float64))  # exact at pixel centres
    # half-way between pixel centres: the mean of the neighbours
    assert sample_bilinear(img, np.array([[0.5, 0.0]]))[0] == pytest.approx(5.0)
    assert sample_bilinear(img, np.array([[0.0, 0.5]]))[0] == pytest.approx(20.0)
    assert sample_bilinear(img, np.array([[2.5, 1.5]]))[0] == pytest.approx((60 + 70 + 100 + 110) / 4)
    # beyond the border: clamped to the edge pixels (the image edge is at -0.5 / W - 0.5)
    edges = np.array([[-0.5, 0.0], [3.5, 0.0], [-7.0, -7.0], [9.0, 9.0], [3.0, 2.0]])
    np.testing.assert_array_equal(sample_bilinear(img, edges), [0.0, 30.0, 0.0, 110.0, 110.0])


def test_sample_bilinear_one_pixel_wide_images():
    col = np.array([[1.0], [3.0]])  # 2 x 1
    np.testing.assert_allclose(sample_bilinear(col, np.array([[0.0, 0.5], [0.4, 1.0], [-1.0, 0.0]])), [2.0, 3.0, 1.0])
    dot = np.array([[7.0]])
    np.testing.assert_array_equal(sample_bilinear(dot, np.array([[0.3, -0.2], [5.0, 5.0]])), [7.0, 7.0])


# --------------------------------------------------------------------------------------------
# plane_homography
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("grazing", [False, True])
def test_plane_homography_maps_plane_points(grazing):
    normal, offset = np.array([0.1, -0.2, 1.0]), -0.3  # plane n . X + offset = 0, n = normal / |normal|
    n = normal / np.linalg.norm(normal)
    centre = -offset * n
    K1 = intrinsics(80.0, 82.0, 31.5, 23.5, skew=1.5)
    K2 = intrinsics(60.0, 60.0, 40.0, 30.0)
    a = np.cross(n, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    # grazing: 2 units away along the plane, 0.02 above it (the plane seen at ~0.6 degrees)
    eye1 = centre + (2.0 * a + 0.02 * n if grazing else np.array([0.4, -0.3, 1.2]))
    c1 = look_at(eye1, centre)
    c2 = look_at(centre + np.array([-0.5, 0.6, 0.9]), centre)
    H = plane_homography(K1, c1, K2, c2, normal, offset)  # a normal that is not unit
    assert H[2, 2] == pytest.approx(1.0)
    g = np.random.default_rng(5).uniform(-0.2, 0.2, (40, 2))
    pts = centre + g[:, :1] * a + g[:, 1:] * b
    np.testing.assert_allclose(pts @ n + offset, 0.0, atol=1e-12)
    uv1, z1 = project_points(pts, K1, c1)
    uv2, z2 = project_points(pts, K2, c2)
    assert np.all(z1 > NEAR) and np.all(z2 > NEAR)
    q = np.concatenate([uv1, np.ones((len(uv1), 1))], axis=1) @ H.T
    np.testing.assert_allclose(q[:, :2] / q[:, 2:], uv2, atol=1e-7)


def test_plane_homography_plane_through_the_first_camera_fails():
    c = look_at(np.array([0.5, 0.2, 0.7]), np.zeros(3))
    K = intrinsics(50.0, 50.0, 10.0, 8.0)
    with pytest.raises(ValueError, match="first camera"):
        plane_homography(K, c, K, np.eye(4), (0, 0, 1), -0.7)


# --------------------------------------------------------------------------------------------
# look_at, smooth_path
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("eye, target, up, roll", [
    ((1.0, -2.0, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.0),
    ((1e4, 2e4, -3e4), (1e4 + 1.0, 2e4 - 0.5, -3e4 + 0.2), (0.0, 0.0, 1.0), 0.7),
    ((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.0),  # straight along up: fallback axis
    ((0.2, 0.1, -1.0), (0.0, 0.0, 0.0), (0.0, -1.0, 0.0), -2.0),
])
def test_look_at_axes_orthonormal_and_looking_at_the_target(eye, target, up, roll):
    eye, target = np.asarray(eye), np.asarray(target)
    m = look_at(eye, target, up=up, roll_rad=roll)
    r = m[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(m[:3, 3], eye)
    np.testing.assert_array_equal(m[3], [0, 0, 0, 1])
    fwd = (target - eye) / np.linalg.norm(target - eye)
    np.testing.assert_allclose(r[:, 2], fwd, atol=1e-12)
    K = intrinsics(50.0, 50.0, 10.0, 8.0)
    uv, z = project_points(target, K, m)  # the target is at the principal point
    np.testing.assert_allclose(uv[0], [10.0, 8.0], atol=1e-9)
    assert z[0] == pytest.approx(np.linalg.norm(target - eye), rel=1e-12)


def test_look_at_without_roll_keeps_up_upward():
    m = look_at(np.array([2.0, 0.0, 0.5]), np.zeros(3))
    assert m[:3, 1] @ np.array([0.0, 0.0, 1.0]) < 0  # image y (down) points away from up
    assert abs(m[:3, 0] @ np.array([0.0, 0.0, 1.0])) < 1e-12  # image x is level


def orbit(m: int) -> np.ndarray:
    a = np.linspace(0, 1.5 * np.pi, m)
    return np.stack([look_at(np.array([np.cos(t), np.sin(t), 0.4]), np.zeros(3)) for t in a])


def assert_poses(p: np.ndarray, n: int) -> None:
    assert p.shape == (n, 4, 4)
    np.testing.assert_array_equal(p[:, 3], np.tile([0, 0, 0, 1.0], (n, 1)))
    np.testing.assert_allclose(np.einsum("nji,njk->nik", p[:, :3, :3], p[:, :3, :3]), np.tile(np.eye(3), (n, 1, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(p[:, :3, :3]), 1.0, atol=1e-12)


@pytest.mark.parametrize("m, n", [(12, 30), (12, 5), (3, 7), (2, 9)])
def test_smooth_path_shape_and_endpoints(m, n):
    cams = orbit(m)
    p = smooth_path(cams, n, smooth=0.0)  # no smoothing: the path runs through the cameras
    assert_poses(p, n)
    np.testing.assert_allclose(p[0], cams[0], atol=1e-12)
    np.testing.assert_allclose(p[-1], cams[-1], atol=1e-12)
    s = smooth_path(cams, n)  # smoothed: a novel path near the cameras
    assert_poses(s, n)
    spacing = np.linalg.norm(cams[1, :3, 3] - cams[0, :3, 3])
    assert np.linalg.norm(s[0, :3, 3] - cams[0, :3, 3]) < max(1.0, 3 * spacing)
    if m > 2:
        assert np.linalg.norm(s[0, :3, 3] - cams[0, :3, 3]) > 1e-6  # moved off the first camera


def test_smooth_path_degenerate_inputs():
    one = orbit(3)[:1]
    np.testing.assert_array_equal(smooth_path(one, 4), np.repeat(one, 4, axis=0))
    with pytest.raises(ValueError, match="needs cameras"):
        smooth_path(np.zeros((0, 4, 4)), 3)
    with pytest.raises(ValueError, match="needs cameras"):
        smooth_path(orbit(3), 0)


def test_forward_facing_cameras_are_told_from_an_orbit() -> None:
    """A 40-degree sweep aimed at a point faces forward (spread 20 degrees); an orbit looking down
    at an object does not, nor a closed ring looking outward (its axes cancel: 180); the spread
    is the largest angle to the mean axis whatever the sweep's position in the world."""
    target = np.array([0.3, -0.2, 0.1])

    def ring(arc_deg, n=41, height=0.2, radius=0.5):
        a = np.radians(np.linspace(-arc_deg / 2, arc_deg / 2, n, endpoint=arc_deg < 360))
        eyes = target + np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, height)], 1)
        return [look_at(e, target) for e in eyes]

    sweep = ring(40.0, height=0.0)
    assert axis_spread_deg(sweep) == pytest.approx(20.0, abs=0.01)
    assert faces_forward(sweep) and faces_forward(ring(30.0, height=0.2))
    orbit = ring(360.0, n=60, height=0.5)
    assert axis_spread_deg(orbit) > FORWARD_SPREAD_DEG and not faces_forward(orbit)
    outward = [m.copy() for m in ring(360.0, n=60, height=0.0)]
    for m in outward:
        m[:3, :3] = m[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # turned around: looking away from the target
    assert axis_spread_deg(outward) == pytest.approx(180.0)
    shifted = [m.copy() for m in sweep]
    for m in shifted:
        m[:3, 3] += [1e4, -3e3, 50.0]
    assert axis_spread_deg(shifted) == pytest.approx(axis_spread_deg(sweep), abs=1e-9)


def test_the_captures_face_as_the_docs_say() -> None:
    """docs/field.md: the forward-facing sims and the statue face forward; the demo's orbit, fox
    and lego do not (the shared captures' part skips where ../shared/data is absent)."""
    from conftest import SHARED

    from nerase.sim.camera import OrbitPath
    from nerase.sim.render import look_at_center
    from nerase.sim.scene import build_scene
    from nerase.sim.spec import load_spec

    root = Path(__file__).resolve().parents[1] / "config" / "sim"
    for name, forward in (("ff_bench_b", True), ("ff_bench_phone", True), ("ff_bench_b_free", True), ("demo", False)):
        spec = load_spec(root / f"{name}.yaml")
        path = OrbitPath(spec["path"], spec["frames"], look_at_center(spec, build_scene(spec)), spec["seed"])
        assert faces_forward([path.pose(float(t)) for t in range(spec["frames"])]) == forward, name
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} absent")
    llff = np.load(SHARED / "statue" / "poses_bounds.npy")[:, :15].reshape(-1, 3, 5)
    assert faces_forward([np.vstack([p[:, :4], [0, 0, 0, 1]]) for p in llff])
    for name in ("fox", "lego"):
        frames = [f for t in sorted((SHARED / name).glob("transforms*.json")) for f in json.loads(t.read_text())["frames"]]
        assert frames and not faces_forward([np.asarray(f["transform_matrix"]) for f in frames]), name
