"""Multi-view depth estimation (nerase.depth): plane sweep, neighbours, consistency, whole scenes.

Two kinds of input: a synthetic stereo pair (a textured fronto-parallel plane, the source image made
from the reference by the plane's exact homography) for the hard cases, and the tiny simulated orbit
(:mod:`tiny_scene`, exact depth) for the accuracy figures. Every test runs in well under 5 s.
"""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tiny_scene import box, floor, orbit, simulate_and_import, tiny_spec

from nerase.depth import (
    choose_neighbours,
    consistency_filter,
    estimate_depths,
    inverse_depth_planes,
    plane_sweep_depth,
    sweep_range,
)
from nerase.depth.neighbours import Camera
from nerase.depth.plane_sweep import WINDOW, fronto_parallel_homography

W, H = 96, 72
K = np.array([[80.0, 0.0, 47.5], [0.0, 80.0, 35.5], [0.0, 0.0, 1.0]])
PLANE_Z = 1.5  # the synthetic pair's plane (z-depth in the reference)
NEAR, FAR = 0.5, 5.0


def pose(centre=(0.0, 0.0, 0.0), rot_deg=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", rot_deg, degrees=True).as_matrix()
    m[:3, 3] = centre
    return m


def texture(seed: int = 0) -> np.ndarray:
    """A smooth random RGB texture (uint8), strongly textured at the NCC window's scale."""
    rng = np.random.default_rng(seed)
    t = cv2.GaussianBlur(rng.uniform(0, 255, (H, W, 3)).astype(np.float32), (0, 0), 1.0)
    t = (t - t.mean()) * 3.0 + 128.0
    return np.clip(t, 0, 255).astype(np.uint8)


def source_of(ref: np.ndarray, src_c2w: np.ndarray, z: float = PLANE_Z) -> np.ndarray:
    """What the source camera sees of ``ref`` painted on the plane ``z`` of the reference camera."""
    h = fronto_parallel_homography(K, np.eye(4), K, src_c2w, z)
    return cv2.warpPerspective(ref, h, (W, H), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)


SRC = pose((0.1, 0.0, 0.0))  # 0.1 to the right: 5.3 px of disparity at the plane


def sweep(ref, srcs, c2ws, **kw):
    return plane_sweep_depth(ref, K, np.eye(4), srcs, [K] * len(srcs), c2ws, NEAR, FAR, **kw)


def interior(mask: np.ndarray, margin: int) -> np.ndarray:
    """``mask`` eroded by ``margin`` pixels (windows that lie inside it)."""
    return cv2.erode(mask.astype(np.uint8), np.ones((2 * margin + 1, 2 * margin + 1), np.uint8)) > 0


# --------------------------------------------------------------------------------------------
# plane sweep on the synthetic pair
# --------------------------------------------------------------------------------------------


def test_planes_uniform_in_inverse_depth() -> None:
    d = inverse_depth_planes(0.5, 5.0, 10)
    assert d[0] == pytest.approx(0.5) and d[-1] == pytest.approx(5.0)
    assert np.allclose(np.diff(1.0 / d), (1 / 5.0 - 1 / 0.5) / 9)
    with pytest.raises(ValueError):
        inverse_depth_planes(0.0, 5.0, 10)


def test_sweep_recovers_a_textured_plane() -> None:
    ref = texture()
    res = sweep(ref, [source_of(ref, SRC), source_of(ref, pose((-0.08, 0.03, 0.0)))], [SRC, pose((-0.08, 0.03, 0.0))])
    assert res.depth.dtype == np.float32 and res.confidence.dtype == np.float32 and res.valid.dtype == bool
    assert np.array_equal(res.valid, res.confidence > 0) and np.array_equal(res.valid, res.depth > 0)
    rel = np.abs(res.depth[res.valid] - PLANE_Z) / PLANE_Z
    # measured: 99.9 % valid, median error 0.1 %
    assert res.valid.mean() > 0.95
    assert np.median(rel) < 0.005 and np.mean(rel < 0.02) > 0.98


def test_uniform_grey_pair_has_no_depth_and_no_nan() -> None:
    grey = np.full((H, W, 3), 128, np.uint8)
    res = sweep(grey, [grey], [SRC])
    for a in res:
        assert np.all(np.isfinite(a))
    assert not res.valid.any() and np.all(res.confidence == 0) and np.all(res.depth == 0)


def test_textureless_region_gets_confidence_zero() -> None:
    ref = texture()
    patch = np.zeros((H, W), bool)
    patch[20:52, 30:70] = True
    ref[patch] = 90
    res = sweep(ref, [source_of(ref, SRC)], [SRC])
    assert all(np.all(np.isfinite(a)) for a in res)
    assert np.all(res.confidence[interior(patch, WINDOW // 2)] == 0)
    assert res.valid[interior(~patch, WINDOW)].mean() > 0.8  # the textured rest keeps its depth


def test_zero_parallax_region_is_invalid() -> None:
    """A region identical in both images at the same pixels (sky, anything infinitely far) matches
    best beyond the farthest plane: the last plane wins there, and the last plane is no depth."""
    ref = texture()
    src = source_of(ref, SRC)
    sky = np.zeros((H, W), bool)
    sky[4:30, 20:80] = True
    src[sky] = ref[sky]
    res = sweep(ref, [src], [SRC])
    assert not res.valid[interior(sky, WINDOW)].any()
    ground = interior(~sky, WINDOW) & (np.arange(W)[None, :] >= 10)  # where the source sees the plane
    assert res.valid[ground].mean() > 0.8
    assert np.median(np.abs(res.depth[res.valid & ground] - PLANE_Z)) < 0.01 * PLANE_Z


def test_occlusion_in_one_source_is_outvoted() -> None:
    """Mean of the best half of the sources: one source showing something else does not kill a pixel."""
    ref = texture()
    c2ws = [SRC, pose((-0.1, 0.0, 0.0)), pose((0.0, 0.08, 0.0))]
    srcs = [source_of(ref, c) for c in c2ws]
    srcs[2] = texture(seed=7)  # the third source sees something else entirely
    res = sweep(ref, srcs, c2ws)
    rel = np.abs(res.depth[res.valid] - PLANE_Z) / PLANE_Z
    assert res.valid.mean() > 0.8 and np.median(rel) < 0.005


def test_no_source_is_all_invalid() -> None:
    res = sweep(texture(), [], [])
    assert not res.valid.any() and np.all(res.depth == 0)


def test_sweep_is_deterministic() -> None:
    ref = texture()
    a = sweep(ref, [source_of(ref, SRC)], [SRC])
    b = sweep(ref.copy(), [source_of(ref, SRC)], [SRC.copy()])
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)


# --------------------------------------------------------------------------------------------
# neighbours
# --------------------------------------------------------------------------------------------


def cam(c2w: np.ndarray) -> Camera:
    return Camera(K, c2w, W, H)


def looking_at_origin(angle_deg: float, radius: float = 1.5) -> np.ndarray:
    """A camera on a circle in the x-z plane around the origin, looking at it."""
    a = np.radians(angle_deg)
    return pose((radius * np.sin(a), 0.0, -radius * np.cos(a)), (0.0, -angle_deg, 0.0))


def test_pure_rotation_is_not_a_neighbour() -> None:
    ref = looking_at_origin(0.0)
    cams = [cam(ref), cam(pose(ref[:3, 3], (0.0, 6.0, 0.0))), cam(looking_at_origin(8.0)), cam(looking_at_origin(-4.0))]
    assert choose_neighbours(cams, 0) == [2, 3]  # 8 degrees scores above 4; the rotation is out


def test_no_neighbour_when_all_views_are_rotations_or_too_far_turned() -> None:
    ref = looking_at_origin(0.0)
    cams = [cam(ref)] + [cam(pose(ref[:3, 3], (0.0, a, 0.0))) for a in (-10.0, 5.0, 12.0)] + [cam(looking_at_origin(70.0))]
    assert choose_neighbours(cams, 0) == []
    assert choose_neighbours([cam(ref)], 0) == []


def test_neighbours_best_first_within_limits() -> None:
    cams = [cam(looking_at_origin(a)) for a in (0.0, 1.0, 5.0, 10.0, 20.0, 30.0, 50.0, -12.0)]
    nb = choose_neighbours(cams, 0, k=4)
    # 1 degree: too little baseline; 50: beyond the viewing-angle limit; 10 and 12 score highest
    assert nb == [3, 7, 4, 2]
    assert choose_neighbours(cams, 0, k=2, candidates=[2, 4, 6]) == [4, 2]


# --------------------------------------------------------------------------------------------
# consistency filter
# --------------------------------------------------------------------------------------------


def test_consistency_keeps_agreeing_depths_and_drops_the_rest() -> None:
    c2ws = [np.eye(4), SRC, pose((-0.1, 0.0, 0.0))]
    cams = [cam(c) for c in c2ws]
    # each view's true depth of the plane z = PLANE_Z of the first view (fronto-parallel for all three)
    depths = [np.full((H, W), PLANE_Z, np.float32) for _ in c2ws]
    depths[0][10:20, 10:20] = PLANE_Z * 1.05  # a wrong patch in view 0
    confs = [np.ones((H, W), np.float32)] * 3
    out_d, out_c, counts = consistency_filter(depths, confs, cams, neighbours=[[1, 2], [0, 2], [0, 1]])
    assert np.all(out_d[0][10:20, 10:20] == 0) and np.all(out_c[0][10:20, 10:20] == 0)
    assert np.all(out_d[0][30:60, 30:60] == PLANE_Z) and np.all(counts[0][30:60, 30:60] == 2)
    # one neighbour only: one agreeing view is enough
    one_d, _, _ = consistency_filter(depths[:2], confs[:2], cams[:2], neighbours=[[1], [0]])
    assert np.all(one_d[0][30:60, 30:50] == PLANE_Z)
    # no neighbour: nothing is kept
    none_d, none_c, _ = consistency_filter(depths[:1], confs[:1], cams[:1], neighbours=[[]])
    assert not none_d[0].any() and not none_c[0].any()


# --------------------------------------------------------------------------------------------
# whole scenes: the tiny simulated orbit
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def orbit_scene(tmp_path_factory):
    """12 frames of 96 x 72 on a 60 degree arc: a checker box on a noise-textured floor (exact depth)."""
    spec = tiny_spec(
        "depthorbit", frames=12, size=(W, H),
        path=orbit(arc_deg=60, height_jitter=0.01, jitter=0.003),
        support=floor(texture="noise"), objects=[box(texture="checker")],
    )
    scene = simulate_and_import(tmp_path_factory.mktemp("depthorbit"), spec, "depthorbit")
    return scene, estimate_depths(scene)


def test_estimated_depth_matches_the_truth(orbit_scene) -> None:
    scene, est = orbit_scene
    assert est.indices == scene.indices("train") == list(range(12))
    rel, shares = [], []
    for i, d, c, rep in zip(est.indices, est.depths, est.confidences, est.reports, strict=True):
        assert d.shape == (H, W) and np.all(np.isfinite(d)) and np.all((c >= 0) & (c <= 1))
        assert np.array_equal(d > 0, c > 0)
        assert rep["reason"] is None and 1 <= len(rep["neighbours"]) <= 4 and i not in rep["neighbours"]
        assert 0 < rep["near"] < rep["far"] and rep["valid_share"] <= rep["valid_share_sweep"]
        gt = scene.depth(i, normalized=True)
        v = d > 0
        rel.append(np.abs(d[v] - gt[v]) / gt[v])
        shares.append(v.mean())
    rel = np.concatenate(rel)
    # measured: median relative error 0.92 % (90th percentile 2.7 %), 96.7 % of the valid pixels
    # within 5 %, 61.5 % of all pixels valid (mean over frames; the least 56.2 %), with the coarse
    # pass and the far plane at 8x the box (one pass over the box's range alone: 0.89 %, 97.6 %,
    # 54.4 %; the floor and dome beyond the box's far corner, 26 - 31 % of each view, had no depth).
    assert np.median(rel) < 0.015
    assert np.mean(rel < 0.05) > 0.95
    assert np.mean(shares) > 0.45 and min(shares) > 0.4


def test_sweep_range_covers_the_box(orbit_scene) -> None:
    scene, _ = orbit_scene
    near, far = sweep_range(Camera(scene.frames[0].K, scene.frames[0].c2w, W, H))
    z_centre = -(scene.frames[0].c2w[:3, 3] @ scene.frames[0].c2w[:3, 2])
    assert 0 < near < z_centre < far


def test_single_frame_scene_is_all_invalid_with_a_reason(orbit_scene) -> None:
    scene, _ = orbit_scene
    est = estimate_depths(scene.subset([0]))
    assert est.indices == [0] and not est.depths[0].any() and not est.confidences[0].any()
    assert est.reports[0]["neighbours"] == [] and "no neighbour" in est.reports[0]["reason"]


def test_rotation_only_capture_is_all_invalid_with_a_reason() -> None:
    centre = (0.3, -0.2, 0.1)
    frames = [
        SimpleNamespace(name=f"r{a:g}", K=K, c2w=pose(centre, (0.0, a, 0.0)), width=W, height=H) for a in (0.0, 8.0, -8.0)
    ]
    fake = SimpleNamespace(frames=frames, image=lambda i: texture(seed=i))
    est = estimate_depths(fake)
    assert est.indices == [0, 1, 2]
    for d, c, rep in zip(est.depths, est.confidences, est.reports, strict=True):
        assert not d.any() and not c.any() and rep["neighbours"] == [] and rep["reason"]
        assert rep["valid_share"] == 0.0


def test_estimate_is_deterministic(orbit_scene) -> None:
    scene, est = orbit_scene
    again = estimate_depths(scene, indices=[0, 1, 2, 3])
    first = estimate_depths(scene, indices=[0, 1, 2, 3])
    for a, b in zip(again.depths + again.confidences, first.depths + first.confidences, strict=True):
        assert np.array_equal(a, b)
