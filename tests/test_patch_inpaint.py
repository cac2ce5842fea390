"""The patch-based inpainter (nerase.inpaint.patch): texture continued where Telea smears, taken
from the surface at the hole's depth when a depth guide is given, deterministic, and safe at the
image's edges."""

from __future__ import annotations

import numpy as np
import pytest

from nerase.inpaint.backends import inpaint
from nerase.inpaint.patch import patch_inpaint
from nerase.metrics import texture_ratio

H, W = 72, 96


def _stripes(h: int, w: int, period: int = 6, colours=((0.2, 0.5, 0.2), (0.5, 0.8, 0.4))) -> np.ndarray:
    cols = (np.arange(w) // (period // 2)) % 2
    img = np.asarray(colours, np.float32)[cols]
    return np.broadcast_to(img[None], (h, w, 3)).copy()


def _bricks(h: int, w: int) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w]
    mortar = (y % 6 == 0) | (((x + 6 * ((y // 6) % 2)) % 12) == 0)
    return np.where(mortar[..., None], np.float32([0.8, 0.8, 0.75]), np.float32([0.6, 0.27, 0.18])).astype(np.float32)


def test_texture_is_continued_where_telea_smears() -> None:
    truth = _stripes(H, W)
    hole = np.zeros((H, W), bool)
    hole[24:48, 30:66] = True
    filled = patch_inpaint(truth, hole)
    smear = inpaint(truth, hole, "telea")
    assert np.array_equal(filled[~hole], truth[~hole])
    assert 0.7 <= texture_ratio(filled, truth, hole) <= 1.3
    assert texture_ratio(smear, truth, hole) < 0.5
    # the stripes run on vertically: the fill varies along rows, hardly along columns
    g = filled[hole.any(axis=1)][:, 30:66].mean(axis=2)
    assert np.abs(np.diff(g, axis=1)).mean() > 4 * np.abs(np.diff(g, axis=0)).mean()


def test_with_depth_the_hole_takes_the_texture_of_the_surface_at_its_depth() -> None:
    """A hedge (stripes, depth 3) above a bench top (bricks, depth 1); behind the object the bench
    ends, so inside the hole the hedge reaches down to row 45 while beside it the bench starts at
    row 20. From colour alone the hole's hidden hedge band takes bricks from the bench beside it;
    with the depth it takes the hedge's stripes, and the bench part below keeps bricks."""
    hedge, bench = _stripes(H, W), _bricks(H, W)
    rows, cols = np.mgrid[0:H, 0:W]
    hole = (rows >= 14) & (rows < 56) & (cols >= 34) & (cols < 62)
    is_hedge = (rows < 20) | (hole & (rows < 45))
    truth = np.where(is_hedge[..., None], hedge, bench)
    depth = np.where(is_hedge, 3.0, 1.0)
    band, low = hole & (rows >= 20) & (rows < 45), hole & (rows >= 45)

    def brick_red(img):
        return (img[..., 0] > 0.55) & (img[..., 1] < 0.35)

    blind, guided = brick_red(patch_inpaint(truth, hole)), brick_red(patch_inpaint(truth, hole, depth=depth, depth_weight=10.0))
    assert blind[band].mean() > 0.4  # colour alone continues the bench beside it
    assert guided[band].mean() < 0.05 and guided[low].mean() > 0.4


def test_patches_come_only_from_the_sources_given() -> None:
    """Bricks on the left half, the hedge's stripes on the right, a hole across both: restricted to
    the right half, every hole pixel takes the stripes (no brick red); unrestricted, the left half
    of the hole takes bricks; a restriction to fewer than MIN_SOURCES centres is dropped."""
    from nerase.inpaint.patch import MIN_SOURCES

    rows, cols = np.mgrid[0:H, 0:W]
    truth = np.where((cols < W // 2)[..., None], _bricks(H, W), _stripes(H, W))
    hole = (rows >= 20) & (rows < 50) & (cols >= 30) & (cols < 66)

    def brick_red(img):
        return (img[..., 0] > 0.55) & (img[..., 1] < 0.35)

    right = cols >= W // 2 + 4
    assert brick_red(patch_inpaint(truth, hole, source=right))[hole].mean() < 0.02
    assert brick_red(patch_inpaint(truth, hole))[hole & (cols < 40)].mean() > 0.3
    few = np.zeros((H, W), bool)
    few[60:62, 70:70 + MIN_SOURCES // 4] = True  # too few centres: as if unrestricted
    np.testing.assert_array_equal(patch_inpaint(truth, hole, source=few), patch_inpaint(truth, hole))


def test_the_same_inputs_give_the_same_fill_and_edges_are_safe() -> None:
    truth = _bricks(H, W)
    hole = np.zeros((H, W), bool)
    hole[0:20, 0:25] = True  # at the image's corner
    a, b = patch_inpaint(truth, hole, seed=3), patch_inpaint(truth, hole, seed=3)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(a)) and a.min() >= 0 and a.max() <= 1
    np.testing.assert_array_equal(patch_inpaint(truth, np.zeros((H, W), bool)), truth)
    tiny = _bricks(12, 14)
    small = np.zeros((12, 14), bool)
    small[4:8, 5:9] = True
    out = patch_inpaint(tiny, small)
    assert np.all(np.isfinite(out)) and np.array_equal(out[~small], tiny[~small])


@pytest.mark.parametrize("shape", [(H, W), (40, 200)])
def test_the_patch_backend_fills_only_the_hole(shape) -> None:
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 1, (*shape, 3)).astype(np.float32)
    hole = np.zeros(shape, bool)
    hole[shape[0] // 3: shape[0] // 2, shape[1] // 3: shape[1] // 2] = True
    out = inpaint(img, hole, "patch")
    assert out.dtype == np.float32 and np.array_equal(out[~hole], img[~hole])
