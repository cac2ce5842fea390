"""Tests for nerase.rays: ray/oriented-box intersection, NeRaser box skipping (camera_rays: tests/test_camera.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nerase.field.torch_rays import ray_box_intersect_torch, skip_box_near_torch
from nerase.rays import Box, ray_box_intersect, skip_box_near

UNIT = Box(np.zeros(3), np.eye(3), np.ones(3))  # the box [-1, 1]^3


def rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def intersect1(o, d, box=UNIT, dtype=np.float64):
    te, tx, hit = ray_box_intersect(np.asarray([o], dtype=np.float64), unit([d]), *box, dtype=dtype)
    return float(te[0]), float(tx[0]), bool(hit[0])


# --------------------------------------------------------------------------------------------
# ray_box_intersect
# --------------------------------------------------------------------------------------------


def test_axis_ray_hits_unit_box():
    assert intersect1([-5, 0, 0], [1, 0, 0]) == (4.0, 6.0, True)
    assert intersect1([0, 0, 5], [0, 0, -1]) == (4.0, 6.0, True)


@pytest.mark.parametrize("face_axis", [0, 1, 2])
@pytest.mark.parametrize("run_axis", [0, 1, 2])
@pytest.mark.parametrize("zero", [0.0, -0.0])
def test_rays_parallel_to_faces(face_axis, run_axis, zero):
    """Direction component exactly 0 along ``face_axis``: inside (or on) the slab hits, outside misses."""
    if face_axis == run_axis:
        return
    d = np.zeros(3)
    d[run_axis] = 1.0
    d[face_axis] = zero
    cases = {0.5: True, 1.0: True, -1.0: True, 1.0 + 1e-9: False, 1.5: False, -3.0: False}
    origins, expect = [], []
    for coord, hits in cases.items():
        o = np.zeros(3)
        o[run_axis] = -5.0
        o[face_axis] = coord
        origins.append(o)
        expect.append(hits)
    te, tx, hit = ray_box_intersect(np.array(origins), np.tile(d, (len(origins), 1)), *UNIT, dtype=np.float64)
    assert hit.tolist() == expect
    assert not np.isnan(te).any() and not np.isnan(tx).any()
    np.testing.assert_array_equal(te[hit], 4.0)
    np.testing.assert_array_equal(tx[hit], 6.0)
    assert np.all(np.isinf(te[~hit])) and np.all(np.isinf(tx[~hit]))


def test_ray_parallel_to_two_faces_on_an_edge_line():
    # runs along the edge line y = 1, z = -1 of the box: on the (closed) box
    assert intersect1([-5, 1, -1], [1, 0, 0]) == (4.0, 6.0, True)
    assert not intersect1([-5, 1, -1.001], [1, 0, 0])[2]


def test_tiny_direction_components_stay_finite():
    d = unit([[1.0, 1e-300, 0.0], [1.0, -1e-20, 1e-13], [1.0, 1e-11, 5e-324]])
    o = np.array([[-5.0, 1.0, 0.0], [-5.0, -1.0, 1.0], [-5.0, 0.0, 0.0]])
    te, tx, hit = ray_box_intersect(o, d, *UNIT, dtype=np.float64)
    assert hit.all()
    np.testing.assert_allclose(te, 4.0, rtol=1e-9)
    assert np.all(np.isfinite(te)) and np.all(np.isfinite(tx))


def test_camera_inside_box():
    rng = np.random.default_rng(0)
    d = unit(rng.normal(size=(100, 3)))
    o = rng.uniform(-0.9, 0.9, size=(100, 3))
    te, tx, hit = ray_box_intersect(o, d, *UNIT, dtype=np.float64)
    assert hit.all() and np.all(te < 0) and np.all(tx > 0)
    np.testing.assert_allclose(np.abs(o + tx[:, None] * d).max(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(o + te[:, None] * d).max(axis=1), 1.0, atol=1e-12)
    assert intersect1([0, 0, 0], [0, 1, 0]) == (-1.0, 1.0, True)


def test_touching_an_edge_and_a_corner():
    te, tx, hit = intersect1([-2, 0, 0], [1, 1, 0])  # touches the edge x = -1, y = 1
    assert hit and te == tx == pytest.approx(np.sqrt(2))
    te, tx, hit = intersect1([-2, 0, 0], [1, 1, 1])  # touches the corner (-1, 1, 1)
    assert hit and te == tx == pytest.approx(np.sqrt(3))
    te, tx, hit = intersect1([-2, 0, 0], [1, 1, 1], dtype=np.float32)
    assert hit and te == tx
    assert not intersect1([-2, 0, 0], [1, 1.001, 0])[2]  # just misses the edge


def test_misses_and_box_behind():
    for o, d in [([-5, 2, 0], [1, 0, 0]), ([5, 0, 0], [1, 0, 0]), ([0, 0, 3], [0, 0, 1]), ([-5, 0, 0], [1, 0.5, 0.5])]:
        te, tx, hit = intersect1(o, d)
        assert not hit and np.isinf(te) and np.isinf(tx)


def test_rotated_box_analytic():
    box = Box(np.array([1.0, 2.0, 3.0]), rot("z", 45).T, np.array([1.0, 0.5, 0.25]))
    te, tx, hit = intersect1([-4.0, 2.0, 3.0], [1, 0, 0], box)
    assert hit
    assert te == pytest.approx(5 - 0.5 * np.sqrt(2), abs=1e-12)
    assert tx == pytest.approx(5 + 0.5 * np.sqrt(2), abs=1e-12)


def test_rotated_box_against_point_sampling():
    rng = np.random.default_rng(1)
    axes = (rot("z", 33) @ rot("x", -71) @ rot("y", 12)).T
    box = Box(np.array([0.3, -0.2, 0.5]), axes, np.array([0.8, 0.3, 0.5]))
    n = 300
    o = rng.uniform(-3, 3, size=(n, 3))
    target = box.center + rng.uniform(-1, 1, size=(n, 3)) * 1.2
    d = unit(target - o)
    te, tx, hit = ray_box_intersect(o, d, *box, dtype=np.float64)
    t = np.linspace(0, 8, 8001)
    pts = o[:, None, :] + t[None, :, None] * d[:, None, :]
    local = (pts - box.center) @ axes.T
    inside = np.all(np.abs(local) <= box.half_extents, axis=-1)
    step = t[1] - t[0]
    assert hit.sum() > 50 and (~hit).sum() > 20
    for i in range(n):
        ts = t[inside[i]]
        if hit[i] and tx[i] - max(te[i], 0) > 2 * step:
            assert ts.size and abs(ts.min() - max(te[i], 0)) <= step and abs(ts.max() - tx[i]) <= step
        if not hit[i]:
            assert ts.size == 0


def test_far_world_coordinates_with_float32_rays():
    """Box near (1e4, -2e4, 3e4), a few cm wide; float32 ray inputs; float64 analytic answer."""
    axes = (rot("y", 27) @ rot("z", -61)).T
    h = np.array([0.05, 0.02, 0.03])
    origin64 = np.array([1e4 + 0.123456789, -2e4 + 0.987654321, 3e4 + 0.5], dtype=np.float64)
    o32 = origin64.astype(np.float32)
    o_exact = o32.astype(np.float64)  # the float32 origin, exactly
    dist = 1.7
    checked = 0
    for k in range(3):
        other = (k + 1) % 3
        for sign in (1.0, -1.0):
            d32 = (-sign * axes[k]).astype(np.float32)
            for lateral, hits in ((0.0, True), (h[other] - 0.002, True), (h[other] + 0.002, False)):
                # the ray runs from the origin along -sign*axes[k]; the box centre lies on that line
                # (shifted along another box axis) and is NOT representable in float32
                centre = o_exact - sign * dist * axes[k] + lateral * axes[other]
                te, tx, hit = ray_box_intersect(o32[None], d32[None], centre, axes, h)
                assert te.dtype == np.float32
                assert bool(hit[0]) == hits
                if hits:  # a float32 computation would be off by up to ~1e-3 here
                    assert float(te[0]) == pytest.approx(dist - h[k], abs=2e-6)
                    assert float(tx[0]) == pytest.approx(dist + h[k], abs=2e-6)
                checked += 1
    assert checked == 18


def test_axes_must_be_orthonormal():
    with pytest.raises(ValueError, match="orthonormal"):
        ray_box_intersect(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.zeros(3), 2 * np.eye(3), np.ones(3))
    with pytest.raises(ValueError, match="half_extents"):
        ray_box_intersect(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.zeros(3), np.eye(3), -np.ones(3))


def test_intersect_torch_matches_numpy():
    rng = np.random.default_rng(2)
    box = Box(np.array([0.1, 0.2, -0.3]), rot("x", 40).T, np.array([0.5, 0.7, 0.2]))
    o = rng.uniform(-2, 2, size=(200, 3))
    d = unit(rng.normal(size=(200, 3)))
    d[:20, 0] = 0.0
    te, tx, hit = ray_box_intersect(o, d, *box, dtype=np.float64)
    te_t, tx_t, hit_t = ray_box_intersect_torch(torch.from_numpy(o), torch.from_numpy(d), *box)
    np.testing.assert_array_equal(hit, hit_t.numpy())
    np.testing.assert_allclose(te, te_t.numpy(), rtol=1e-12)
    np.testing.assert_allclose(tx, tx_t.numpy(), rtol=1e-12)


# --------------------------------------------------------------------------------------------
# skip_box_near
# --------------------------------------------------------------------------------------------


def skip1(o, d, near, far, boxes=(UNIT,)):
    return float(skip_box_near(near, far, np.array([o], dtype=np.float64), unit([d]), list(boxes), dtype=np.float64)[0])


def test_skip_single_box_cases():
    assert skip1([-5, 2, 0], [1, 0, 0], 0.1, 20) == 0.1  # miss: unchanged
    assert skip1([-5, 0, 0], [1, 0, 0], 0.1, 20) == 6.0  # hit: moved to the exit
    assert skip1([0, 0, 0], [1, 0, 0], 0.0, 20) == 1.0  # camera inside: moved to the exit
    assert skip1([0.5, 0, 0], [-1, 0, 0], 0.05, 20) == 1.5  # inside, other direction
    assert skip1([-5, 0, 0], [1, 0, 0], 5.0, 20) == 6.0  # near point inside the box
    assert skip1([5, 0, 0], [1, 0, 0], 0.0, 20) == 0.0  # box behind the camera
    assert skip1([-5, 0, 0], [1, 0, 0], 7.0, 20) == 7.0  # near beyond the box
    assert skip1([-5, 0, 0], [1, 0, 0], 6.0, 20) == 6.0  # near exactly at the exit
    assert skip1([-5, 0, 0], [1, 0, 0], 0.1, 5.5) == 5.5  # exit clipped to far
    assert skip1([-5, 0, 0], [1, 0, 0], 0.1, 3.0) == 0.1  # box beyond far
    assert skip1([-5, 0, 0], [1, 0, 0], 0.1, 4.0) == 0.1  # box starts exactly at far
    assert skip1([-2, 0, 0], [1, 1, 0], 0.1, 20) == 0.1  # only touches an edge
    assert skip1([-5, 0, 0], [1, 0, 0], 9.0, 8.0) == 9.0  # empty segment left alone


def test_skip_vectorised_bounds_and_dtype():
    o = np.array([[-5.0, 0, 0], [-5.0, 0, 0], [-5.0, 3, 0]])
    d = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    out = skip_box_near(np.array([0.0, 7.0, 0.0]), np.array([10.0, 10.0, 10.0]), o, d, [UNIT])
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, [6.0, 7.0, 0.0])
    np.testing.assert_array_equal(skip_box_near(0.0, 10.0, o, d, []), [0.0, 0.0, 0.0])


def reference_iterative(near, far, o, d, boxes):
    """The rule applied literally, one box at a time, until nothing changes."""
    near = np.array(near, dtype=np.float64)
    while True:
        changed = False
        for box in boxes:
            te, tx, hit = ray_box_intersect(o, d, *box, dtype=np.float64)
            move = hit & (np.maximum(near, te) < tx) & (te < far) & (near < far)
            new = np.where(move, np.minimum(tx, far), near)
            if np.any(new != near):
                near, changed = new, True
        if not changed:
            return near


def test_skip_several_boxes_chain_and_gap():
    boxes = [
        UNIT,
        Box.from_bounds([0.5, -0.5, -0.5], [1.5, 0.5, 0.5]),  # overlaps UNIT, ends further
        Box.from_bounds([2.0, -1, -1], [3.0, 1, 1]),  # separated by a gap
    ]
    for order in (boxes, boxes[::-1], [boxes[1], boxes[2], boxes[0]]):
        assert skip1([-5, 0, 0], [1, 0, 0], 0.1, 20, order) == 8.0
        assert skip1([-5, 0, 0], [1, 0, 0], 0.1, 7.5, order) == 7.5
        assert skip1([-5, 0, 0], [1, 0, 0], 6.2, 20, order) == 8.0
        assert skip1([-5, 0.8, 0], [1, 0, 0], 0.1, 20, order) == 8.0  # misses box 1, hits 0 and 2


def test_skip_matches_literal_iteration_random():
    rng = np.random.default_rng(3)
    boxes = []
    for _ in range(5):
        axes = (rot("z", rng.uniform(0, 90)) @ rot("x", rng.uniform(0, 90))).T
        boxes.append(Box(rng.uniform(-2, 2, 3), axes, rng.uniform(0.2, 0.8, 3)))
    n = 500
    o = rng.uniform(-4, 4, size=(n, 3))
    d = unit(rng.uniform(-1, 1, size=(n, 3)) * 0.5 - o * 0.25)
    near = rng.uniform(0, 1, n)
    far = near + rng.uniform(0.5, 8, n)
    got = skip_box_near(near, far, o, d, boxes, dtype=np.float64)
    want = reference_iterative(near, far, o, d, boxes)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.sum(got != near) > 50
    assert np.all(got >= near) and np.all(got <= far)
    rev = skip_box_near(near, far, o, d, boxes[::-1], dtype=np.float64)
    np.testing.assert_array_equal(got, rev)


def test_skip_torch_matches_numpy():
    rng = np.random.default_rng(4)
    boxes = [Box(rng.uniform(-1, 1, 3), rot("y", 30).T, rng.uniform(0.3, 0.6, 3)) for _ in range(3)]
    boxes.append(UNIT)
    n = 400
    o = rng.uniform(-3, 3, size=(n, 3))
    d = unit(rng.normal(size=(n, 3)))
    d[:30, 1] = 0.0
    d = unit(d)
    near = rng.uniform(0, 0.5, n)
    far = near + 5.0
    want = skip_box_near(near, far, o, d, boxes, dtype=np.float64)
    got = skip_box_near_torch(
        torch.from_numpy(near), torch.from_numpy(far), torch.from_numpy(o), torch.from_numpy(d), boxes
    )
    assert got.dtype == torch.float64
    # to a few ulp, as test_intersect_torch_matches_numpy: torch and numpy may round a product or a
    # division differently (measured: 4.4e-16 apart on one ray of 400 with this session's venv)
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-12, atol=1e-12)
    # float32 tensors, scalar bounds, boxes given as tensors
    tboxes = [tuple(torch.as_tensor(x) for x in b) for b in boxes]
    got32 = skip_box_near_torch(0.1, 5.0, torch.from_numpy(o).float(), torch.from_numpy(d).float(), tboxes)
    want32 = skip_box_near(0.1, 5.0, o.astype(np.float32), d.astype(np.float32), boxes)
    assert got32.dtype == torch.float32
    np.testing.assert_allclose(got32.numpy(), want32, rtol=1e-6, atol=1e-6)
