"""NeRF This! boosting's pieces: rotations, camera walking, accumulation ratios and masks, with the
hard cases (flat or missing depth, a camera already looking along the normal, all-high and all-low
accumulation, a mask over the whole image): a valid rotation or a clear skip, never NaN."""

from __future__ import annotations

import numpy as np
import pytest

from nerase.boost.masks import (
    MaskConfig,
    accumulation_ratio,
    accumulation_stats,
    low_accumulation_mask,
    two_means_threshold,
)
from nerase.boost.walk import WalkConfig, centre_surface, walk, walk_camera
from nerase.camera import look_at, rodrigues, rotation_between, skew

W, H = 64, 48
K = np.array([[50.0, 0.0, 31.0], [0.0, 50.0, 23.0], [0.0, 0.0, 1.0]])


def is_rotation(r: np.ndarray) -> bool:
    return bool(np.isfinite(r).all() and np.allclose(r.T @ r, np.eye(3), atol=1e-9)
                and np.isclose(np.linalg.det(r), 1.0, atol=1e-9))


def plane_depth(c2w: np.ndarray, normal, offset: float) -> np.ndarray:
    """The z-depth image of the plane normal . X + offset = 0 seen by (K, c2w)."""
    n = np.asarray(normal, float)
    v, u = np.mgrid[0:H, 0:W].astype(float)
    cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    d = cam @ c2w[:3, :3].T
    o = c2w[:3, 3]
    t = -(o @ n + offset) / (d @ n)  # z = t for the unnormalized (z = 1) ray
    return np.where(t > 0, t, 0.0)


def test_rotation_primitives_and_their_degenerate_cases() -> None:
    v = np.array([0.3, -1.2, 2.0])
    w = np.array([-0.7, 0.1, 0.4])
    assert np.allclose(skew(v) @ w, np.cross(v, w))
    r = rodrigues([0, 0, 1], np.pi / 2)
    assert is_rotation(r) and np.allclose(r @ [1, 0, 0], [0, 1, 0])
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        r = rotation_between(a, b)
        assert is_rotation(r) and np.allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b))
    assert np.allclose(rotation_between(v, 3 * v), np.eye(3))  # parallel: no turn
    r = rotation_between(v, -v)  # opposite: no unique axis, a half turn about a perpendicular one
    assert is_rotation(r) and np.allclose(r @ v, -v)
    for bad in (np.zeros(3), [np.nan, 0, 1]):
        with pytest.raises(ValueError, match="finite and non-zero"):
            rotation_between(bad, v)
    with pytest.raises(ValueError, match="axis"):
        rodrigues([0, 0, 0], 1.0)


def test_centre_surface_reads_a_tilted_plane_exactly() -> None:
    c2w = look_at(np.array([0.2, -1.5, 0.6]), np.array([0.0, 0.0, 0.0]))
    normal = np.array([0.2, -0.4, 1.0])
    depth = plane_depth(c2w, normal, 0.1)
    surf, why = centre_surface(depth, K, c2w)
    assert not why
    n = normal / np.linalg.norm(normal)
    n = n if n @ (c2w[:3, 3] - surf.point) > 0 else -n  # towards the camera
    assert np.allclose(surf.normal, n, atol=1e-9)
    assert abs(surf.point @ (normal / np.linalg.norm(normal)) + 0.1 / np.linalg.norm(normal)) < 1e-9


def test_flat_depth_and_a_camera_along_the_normal_give_valid_rotations() -> None:
    """A fronto-parallel plane (zero depth gradient): the normal is the camera's own axis, and a
    walk along it (no random part) leaves the rotation axis undefined: the identity, not NaN."""
    c2w = np.eye(4)
    c2w[:3, 3] = [0.0, 0.0, -0.8]
    depth = np.full((H, W), 0.8)
    surf, why = centre_surface(depth, K, c2w)
    assert not why and np.allclose(surf.normal, [0, 0, -1])
    new, why = walk_camera(c2w, surf, WalkConfig(step=0.1, jitter=0.0), np.random.default_rng(0))
    assert not why and is_rotation(new[:3, :3]) and np.allclose(new[:3, :3], np.eye(3))
    assert np.allclose(new[:3, 3], [0.0, 0.0, -0.9])


def test_missing_depth_at_the_centre_uses_a_neighbour_or_skips() -> None:
    c2w = look_at(np.array([0.0, -1.2, 0.5]), np.zeros(3))
    depth = plane_depth(c2w, [0, 0, 1], 0.0)
    cu, cv = int(K[0, 2]), int(K[1, 2])
    for hole in (np.nan, 0.0, -1.0, np.inf):
        d = depth.copy()
        d[cv, cu] = hole
        surf, why = centre_surface(d, K, c2w)
        assert not why and surf.pixel != (cu, cv) and np.isfinite(surf.point).all() and np.isfinite(surf.normal).all()
        assert max(abs(surf.pixel[0] - cu), abs(surf.pixel[1] - cv)) <= 2
    d = depth.copy()
    d[cv - 6 : cv + 7, cu - 6 : cu + 7] = np.nan
    surf, why = centre_surface(d, K, c2w, window=4)
    assert surf is None and "no pixel within 4" in why
    acc = np.zeros((H, W))  # depth everywhere, but no opacity: nothing there to look at
    surf, why = centre_surface(depth, K, c2w, acc=acc)
    assert surf is None and "opacity" in why
    surf, why = centre_surface(np.full((2, 2), 1.0), K, c2w)
    assert surf is None and "too small" in why
    edge = depth.copy()  # a depth edge through the centre: the normal would join two surfaces
    edge[:, cu:] *= 1.5
    surf, _ = centre_surface(edge, K, c2w, window=0 + 1)
    assert surf is None or surf.pixel[0] < cu - 1 or surf.pixel[0] > cu  # never astride the edge


def test_a_walk_stays_in_bounds_looks_at_the_surface_and_is_seeded() -> None:
    c2w = look_at(np.array([0.3, -1.0, 0.5]), np.array([0.0, 0.0, 0.0]))
    normal, offset = np.array([0.0, 0.0, 1.0]), 0.0  # the floor z = 0

    def render(pose):
        return {"depth": plane_depth(pose, normal, offset), "acc": np.ones((H, W))}

    cfg = WalkConfig(step=0.2, jitter=0.5, steps=3, bounds=1.5)
    a = walk(c2w, K, render, cfg, np.random.default_rng(3))
    b = walk(c2w, K, render, cfg, np.random.default_rng(3))
    assert a["steps"] == 3 and not a["reason"] and np.array_equal(a["c2w"], b["c2w"])
    new = a["c2w"]
    assert is_rotation(new[:3, :3]) and np.abs(new[:3, 3]).max() <= 1.5
    assert not np.allclose(new[:3, 3], c2w[:3, 3])
    to_point = a["surface"] - new[:3, 3]
    assert np.allclose(new[:3, 2], to_point / np.linalg.norm(to_point), atol=1e-9)  # looks at it
    assert np.isclose(a["surface"][2], 0.0, atol=1e-9)  # the point it looks at is on the floor
    # bounds that no move satisfies (the camera starts inside them; every move of 0.8 with this
    # jitter rises by at least 0.43 past z = 0.85): a clear stop, the pose not made up
    start = look_at(np.array([0.3, -0.8, 0.5]), np.array([0.0, 0.0, 0.0]))
    tight = walk(start, K, render, WalkConfig(step=0.8, jitter=0.3, bounds=0.85, tries=6), np.random.default_rng(3))
    assert tight["c2w"] is None and tight["steps"] == 0 and "stays inside" in tight["reason"]
    loose = walk(start, K, render, WalkConfig(step=0.8, jitter=0.3, bounds=1.5), np.random.default_rng(3))
    assert loose["steps"] == 1  # the same walk with room to move
    # a random part larger than the normal's may point through the surface: such moves are redrawn
    surf, _ = centre_surface(plane_depth(c2w, normal, offset), K, c2w)
    rng = np.random.default_rng(5)
    for _ in range(40):
        new, why = walk_camera(c2w, surf, WalkConfig(step=0.3, jitter=3.0, bounds=2.0, tries=50), rng)
        assert new is not None and surf.normal @ (new[:3, 3] - surf.point) > 0 and is_rotation(new[:3, :3])
    with pytest.raises(ValueError, match="step"):
        WalkConfig(step=0.0)


def test_accumulation_ratio_is_the_share_at_or_above_the_threshold() -> None:
    acc = np.array([[0.0, 0.49, 0.5, 1.0]])
    assert accumulation_ratio(acc) == 0.5 and accumulation_ratio(acc, 0.4) == 0.75
    s = accumulation_stats(acc)
    assert s == {"ratio": 0.5, "mean": pytest.approx(0.4975), "threshold": 0.5}
    with pytest.raises(ValueError, match="finite"):
        accumulation_ratio(np.array([[np.nan, 1.0]]))
    assert two_means_threshold(np.full(5, 0.3)) is None
    t = two_means_threshold(np.array([1.0, 1.0 + 2.0**-52, 1.0]))  # apart by rounding only: no NaN
    assert t is not None and np.isfinite(t)
    assert 0.2 < two_means_threshold(np.r_[np.zeros(50), np.ones(10)]) < 0.8


def textured(h=H, w=W, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).random((h, w, 3))


def test_low_accumulation_mask_covers_the_hole_and_its_edge() -> None:
    acc = np.ones((H, W))
    acc[10:22, 12:30] = 0.1  # a low-accumulation patch
    acc[30:34, 40:44] = 0.2  # and a small one
    mask, info = low_accumulation_mask(textured(), acc)
    assert info["path"] == "kmeans" and "skip" not in info
    low = acc < 0.5
    assert mask[low].all() and 0 < mask.mean() < 0.5
    assert mask.sum() > low.sum()  # grown past the patch's edge
    assert info["ratio"] == pytest.approx(1 - low.mean())


def test_all_high_and_all_low_accumulation_and_a_whole_image_mask() -> None:
    tex = textured()
    # all high: no low-accumulation area, so the k-means mask is empty -> the Laplacian path; on
    # a render sharp everywhere but one smooth patch it covers that patch
    img = tex.copy()
    img[5:25, 5:30] = 0.5
    mask, info = low_accumulation_mask(img, np.ones((H, W)))
    assert info["path"] == "laplacian" and "covers" in info["fallback"] and mask is not None
    assert mask[8:22, 8:27].all() and mask.mean() < 0.6
    # all low: ratio 0 -> the Laplacian path straight away
    mask, info = low_accumulation_mask(img, np.zeros((H, W)))
    assert info["path"] == "laplacian" and "below" in info["fallback"] and info["ratio"] == 0.0
    # a flat render with no accumulation: every mask covers the whole image -> a skip, no mask
    mask, info = low_accumulation_mask(np.full((H, W, 3), 0.5), np.zeros((H, W)))
    assert mask is None and "covers" in info["skip"] and np.isfinite(info["cover"])
    # a sharp render with full accumulation: nothing to paint (the Laplacian mask is empty) -> a skip
    mask, info = low_accumulation_mask(tex, np.ones((H, W)), MaskConfig(grow=0))
    assert mask is None and "less than" in info["skip"] and info["path"] == "laplacian", info
    with pytest.raises(ValueError, match="differ in size"):
        low_accumulation_mask(tex, np.ones((H + 1, W)))


def test_accumulation_step_measures_every_view_of_a_render_set(tmp_path) -> None:
    import csv
    import json

    from PIL import Image

    from nerase.io import InputError
    from nerase.steps.accumulation import accumulation_table

    acc = tmp_path / "renders" / "acc"
    acc.mkdir(parents=True)
    full = np.full((4, 5), 255, np.uint8)
    half = full.copy()
    half[:2] = 0  # 10 of 20 pixels empty
    Image.fromarray(full).save(acc / "a.png")
    Image.fromarray(half).save(acc / "b.png")
    Image.fromarray(np.full((4, 5), 100, np.uint8)).save(acc / "c.png")  # opacity 0.39 everywhere
    (tmp_path / "renders" / "render_metrics.json").write_text(json.dumps(
        {"views": [{"name": "a", "split": "train"}, {"name": "b", "split": "eval"}]}))
    out = accumulation_table(acc, tmp_path / "t.csv", tmp_path / "t.json", 0.5, tmp_path / "renders" / "render_metrics.json")
    rows = list(csv.DictReader(open(tmp_path / "t.csv")))
    assert [(r["view"], r["split"], float(r["ratio"])) for r in rows] == [("a", "train", 1.0), ("b", "eval", 0.5),
                                                                          ("c", "path", 0.0)]
    assert float(rows[2]["mean"]) == pytest.approx(100 / 255)
    assert out["splits"]["all"]["views"] == 3 and out["splits"]["all"]["ratio_min"] == 0.0
    assert out["splits"]["eval"] == {"views": 1, "ratio_mean": 0.5, "ratio_min": 0.5, "ratio_max": 0.5,
                                     "mean_opacity": 0.5}
    assert json.loads((tmp_path / "t.json").read_text()) == out
    with pytest.raises(InputError, match="no accumulation maps"):
        accumulation_table(tmp_path / "nothing", tmp_path / "u.csv", tmp_path / "u.json")
    Image.fromarray(np.zeros((4, 5, 3), np.uint8)).save(acc / "d.png")
    with pytest.raises(InputError, match="d.png"):
        accumulation_table(acc, tmp_path / "u.csv", tmp_path / "u.json")
    assert not (tmp_path / "u.csv").exists()
