"""Tests for nerase.metrics: PSNR, masked PSNR and SSIM.

SSIM is checked against its defining properties, a hand-computed constant-image value, an
independent implementation with an explicit 11x11 window, and scikit-image's
``structural_similarity`` with the matching settings (scikit-image is a dev extra; that
cross-check is skipped only where it is not installed).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.ndimage import correlate, gaussian_filter

from nerase.metrics import SSIM_WIN, masked_psnr, psnr, ssim


def rng_image(seed=0, shape=(40, 48, 3)):
    rng = np.random.default_rng(seed)
    # smooth-ish content plus texture, in [0, 1]
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    base = 0.5 + 0.3 * np.sin(xx / 5.0)[..., None] * np.cos(yy / 7.0)[..., None] * np.ones(shape[2])
    return np.clip(base + 0.1 * rng.random(shape), 0, 1)


# --------------------------------------------------------------------------------------------
# PSNR
# --------------------------------------------------------------------------------------------


def test_psnr_known_values():
    a = np.zeros((8, 8, 3))
    assert psnr(a, a + 0.1) == pytest.approx(20.0)
    assert psnr(a, a + 0.01) == pytest.approx(40.0)
    assert psnr(a, a) == float("inf")
    assert psnr(a * 255, a * 255 + 25.5, max_val=255.0) == pytest.approx(20.0)
    # uint8 is converted to [0, 1]: 51 / 255 = 0.2 -> MSE 0.04
    u = np.zeros((4, 5, 3), dtype=np.uint8)
    assert psnr(u, u + 51) == pytest.approx(10 * np.log10(1 / 0.04))
    assert psnr(u, np.full((4, 5, 3), 0.2)) == pytest.approx(10 * np.log10(1 / 0.04))
    # grayscale and torch tensors
    assert psnr(np.zeros((6, 6)), np.full((6, 6), 0.1)) == pytest.approx(20.0)
    assert psnr(torch.zeros(6, 6, 3), torch.full((6, 6, 3), 0.1)) == pytest.approx(20.0, abs=1e-5)


def test_psnr_mask_restricts_pixels():
    a = np.zeros((10, 10, 3))
    b = a.copy()
    b[:5] = 0.1  # error only in the top half
    top = np.zeros((10, 10), dtype=bool)
    top[:5] = True
    assert psnr(a, b, mask=top) == pytest.approx(20.0)
    assert psnr(a, b, mask=~top) == float("inf")
    assert psnr(a, b) == pytest.approx(10 * np.log10(1 / 0.005))
    assert masked_psnr(a, b, top) == psnr(a, b, mask=top)
    # uint8 0/255 masks and full-shape masks work too
    assert psnr(a, b, mask=top.astype(np.uint8) * 255) == pytest.approx(20.0)
    assert psnr(a, b, mask=np.repeat(top[..., None], 3, axis=2)) == pytest.approx(20.0)


def test_psnr_errors():
    a = np.zeros((8, 8, 3))
    with pytest.raises(ValueError, match="shapes differ"):
        psnr(a, np.zeros((8, 9, 3)))
    with pytest.raises(ValueError, match="empty"):
        psnr(a, a, mask=np.zeros((8, 8), dtype=bool))
    with pytest.raises(ValueError, match="mask shape"):
        psnr(a, a, mask=np.ones((8, 7), dtype=bool))
    with pytest.raises(ValueError, match="mask"):
        masked_psnr(a, a, None)
    with pytest.raises(ValueError, match="uint8"):
        psnr(a.astype(np.uint16), a.astype(np.uint16))


def test_float_images_outside_the_unit_range_are_refused():
    """A float image on another scale (0-255 floats, a signed residual) is a ValueError naming the
    range seen, for PSNR and SSIM alike; uint8 images, in-range floats (the end points included)
    and an explicit ``max_val`` / ``data_range`` score as before."""
    a = rng_image(10)
    a[0, 0], a[0, 1] = 0.0, 1.0  # the full range
    with pytest.raises(ValueError, match=r"b: float image values span \[0, 255\], outside \[0, 1\]"):
        psnr(a, np.round(a * 255))
    with pytest.raises(ValueError, match=r"a: float image values span \[-0\.5, 0\.5\], outside \[0, 1\]"):
        psnr(a - 0.5, a)
    with pytest.raises(ValueError, match=r"b: float image values span \[1\.5, 1\.5\], outside \[0, 1\]"):
        psnr(np.zeros((4, 4)), np.full((4, 4), 1.5), mask=np.ones((4, 4), bool))
    with pytest.raises(ValueError, match=r"a: float image values span \[\S+, 255\], outside \[0, 1\]"):
        ssim(a * 255, a)
    with pytest.raises(ValueError, match=r"outside \[0, 2\]"):
        ssim(a * 3, a * 2, data_range=2.0)
    with pytest.raises(ValueError, match="outside"):
        psnr(torch.full((6, 6, 3), 2.0), torch.zeros(6, 6, 3))
    edge = np.zeros((12, 12, 3))
    edge[::2] = 1.0
    assert np.isfinite(psnr(edge, np.zeros_like(edge))) and np.isfinite(ssim(edge, np.zeros_like(edge)))
    u = (a * 200).round().astype(np.uint8)
    assert psnr(u, u + 1) == pytest.approx(psnr(u / 255.0, (u + 1) / 255.0))  # uint8: converted, not refused
    assert psnr(a * 200, a * 200 + 25.5, max_val=255.0) == pytest.approx(20.0)  # in [0, max_val]: accepted


# --------------------------------------------------------------------------------------------
# SSIM
# --------------------------------------------------------------------------------------------


def reference_ssim(a, b, data_range=1.0):
    """Independent version: explicit normalised 11x11 Gaussian window (sigma 1.5), valid crop."""
    r = (SSIM_WIN - 1) // 2
    x = np.arange(-r, r + 1)
    g = np.exp(-(x**2) / (2 * 1.5**2))
    win = np.outer(g, g)
    win /= win.sum()
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    vals = []
    for ch in range(a.shape[2]):
        x_, y_ = a[..., ch], b[..., ch]

        def f(img):
            return correlate(img, win, mode="reflect")

        mx, my = f(x_), f(y_)
        sxx, syy, sxy = f(x_ * x_) - mx**2, f(y_ * y_) - my**2, f(x_ * y_) - mx * my
        m = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx**2 + my**2 + c1) * (sxx + syy + c2))
        vals.append(m[r:-r, r:-r].mean())
    return float(np.mean(vals))


def test_window_is_11x11():
    assert SSIM_WIN == 11


def test_ssim_identical_is_one_and_symmetric():
    a = rng_image(0)
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    b = np.clip(a + np.random.default_rng(1).normal(0, 0.05, a.shape), 0, 1)
    assert ssim(a, b) == pytest.approx(ssim(b, a), abs=1e-14)


def test_ssim_decreases_with_noise():
    a = rng_image(2)
    rng = np.random.default_rng(3)
    noise = rng.normal(0, 1, a.shape)
    scores = [ssim(a, np.clip(a + s * noise, 0, 1)) for s in (0.0, 0.01, 0.03, 0.1, 0.3)]
    assert all(x > y for x, y in zip(scores, scores[1:], strict=False))
    assert scores[-1] < 0.5


def test_ssim_constant_images_hand_computed():
    c1 = 0.01**2
    for p, q in ((0.2, 0.7), (0.5, 0.5), (0.0, 1.0)):
        a = np.full((16, 20, 3), p)
        b = np.full((16, 20, 3), q)
        # zero variances: SSIM = (2pq + C1) C2 / ((p^2 + q^2 + C1) C2)
        expect = (2 * p * q + c1) / (p * p + q * q + c1)
        assert ssim(a, b) == pytest.approx(expect, rel=1e-9)


def test_ssim_matches_explicit_window_reference():
    a = rng_image(4, (33, 29, 3))
    b = np.clip(a + np.random.default_rng(5).normal(0, 0.08, a.shape), 0, 1)
    assert ssim(a, b) == pytest.approx(reference_ssim(a, b), abs=1e-12)
    assert ssim(a * 2, b * 2, data_range=2.0) == pytest.approx(ssim(a, b), abs=1e-12)


def test_ssim_channels_gray_and_uint8():
    a = rng_image(6)
    b = np.clip(a + np.random.default_rng(7).normal(0, 0.05, a.shape), 0, 1)
    per_channel = [ssim(a[..., c], b[..., c]) for c in range(3)]
    assert ssim(a, b) == pytest.approx(np.mean(per_channel), abs=1e-14)
    assert ssim(a[..., 0], b[..., 0]) == pytest.approx(ssim(a[..., :1], b[..., :1]), abs=1e-14)
    au, bu = (a * 255).round().astype(np.uint8), (b * 255).round().astype(np.uint8)
    assert ssim(au, bu) == pytest.approx(ssim(au / 255.0, bu / 255.0), abs=1e-14)


def test_ssim_errors():
    with pytest.raises(ValueError, match="shapes differ"):
        ssim(np.zeros((20, 20, 3)), np.zeros((20, 21, 3)))
    with pytest.raises(ValueError, match="at least 11x11"):
        ssim(np.zeros((10, 20, 3)), np.zeros((10, 20, 3)))
    with pytest.raises(ValueError, match="HxW"):
        ssim(np.zeros((12, 12, 3, 2)), np.zeros((12, 12, 3, 2)))


def skimage_ssim(a, b, data_range=1.0):
    """scikit-image's SSIM with the settings :func:`nerase.metrics.ssim` reproduces (Wang et al.'s:
    Gaussian window, sigma 1.5, population covariances, explicit data range, channels last)."""
    metrics = pytest.importorskip("skimage.metrics", reason="scikit-image (a dev extra) is not installed")
    return float(
        metrics.structural_similarity(
            a,
            b,
            gaussian_weights=True,
            sigma=1.5,
            use_sample_covariance=False,
            channel_axis=-1 if a.ndim == 3 else None,
            data_range=data_range,
        )
    )


def _disk(shape, centre, radius):
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    return (yy - centre[0]) ** 2 + (xx - centre[1]) ** 2 <= radius**2


def _noisy(a, sigma, seed):
    return np.clip(a + np.random.default_rng(seed).normal(0, sigma, a.shape), 0, 1)


def _fill_inside(seed):
    """The removal table's case: a prediction equal to the truth outside an object mask, a flat
    fill (the truth's mean there) inside it."""
    truth = rng_image(seed, (48, 64, 3))
    m = _disk(truth.shape[:2], (24, 30), 10)
    pred = truth.copy()
    pred[m] = truth[m].mean(axis=0)
    return truth, pred


#: (a, b, data_range) per case: textured pairs, constant images, the smallest images, masks.
SKIMAGE_CASES = {
    "textured, light noise": lambda: (rng_image(8), _noisy(rng_image(8), 0.05, 9), 1.0),
    "textured, heavy noise": lambda: (rng_image(10), _noisy(rng_image(10), 0.3, 11), 1.0),
    "unrelated textures": lambda: (rng_image(12), np.random.default_rng(13).random((40, 48, 3)), 1.0),
    "constant pair": lambda: (np.full((16, 20, 3), 0.2), np.full((16, 20, 3), 0.7), 1.0),
    "constant identical": lambda: (np.full((16, 20, 3), 0.5), np.full((16, 20, 3), 0.5), 1.0),
    "black vs white": lambda: (np.zeros((14, 15, 3)), np.ones((14, 15, 3)), 1.0),
    "constant vs textured": lambda: (np.full((40, 48, 3), 0.5), rng_image(14), 1.0),
    "tiny 11x11 (one window)": lambda: (rng_image(15, (11, 11, 3)), _noisy(rng_image(15, (11, 11, 3)), 0.1, 16), 1.0),
    "tiny 11x17 gray": lambda: (
        rng_image(17, (11, 17, 1))[..., 0],
        _noisy(rng_image(17, (11, 17, 1)), 0.1, 18)[..., 0],
        1.0,
    ),
    "tiny 13x11x1": lambda: (rng_image(19, (13, 11, 1)), _noisy(rng_image(19, (13, 11, 1)), 0.1, 20), 1.0),
    "binary masks, shifted": lambda: (
        _disk((32, 40), (16, 20), 8).astype(np.float64),
        _disk((32, 40), (17, 22), 8).astype(np.float64),
        1.0,
    ),
    "binary mask vs empty": lambda: (_disk((24, 24), (12, 12), 6).astype(np.float64), np.zeros((24, 24)), 1.0),
    "fill inside a mask": lambda: (*_fill_inside(21), 1.0),
    "four channels, range 255": lambda: (
        255 * rng_image(22, (20, 30, 4)),
        255 * _noisy(rng_image(22, (20, 30, 4)), 0.1, 23),
        255.0,
    ),
}


@pytest.mark.parametrize("case", list(SKIMAGE_CASES))
def test_ssim_matches_skimage(case):
    a, b, data_range = SKIMAGE_CASES[case]()
    want = skimage_ssim(a, b, data_range)
    assert ssim(a, b, data_range=data_range) == pytest.approx(want, abs=1e-10), case
    assert ssim(b, a, data_range=data_range) == pytest.approx(skimage_ssim(b, a, data_range), abs=1e-10), case


def test_ssim_matches_skimage_for_uint8_masks_and_float32():
    # uint8 0/255 masks: nerase divides by 255, skimage keeps the values with data_range 255
    a = np.where(_disk((30, 36), (15, 18), 9), 255, 0).astype(np.uint8)
    b = np.where(_disk((30, 36), (14, 16), 9), 255, 0).astype(np.uint8)
    assert ssim(a, b) == pytest.approx(skimage_ssim(a, b, 255.0), abs=1e-10)
    img = (rng_image(24) * 255).round().astype(np.uint8)
    noisy = (_noisy(rng_image(24), 0.05, 25) * 255).round().astype(np.uint8)
    assert ssim(img, noisy) == pytest.approx(skimage_ssim(img, noisy, 255.0), abs=1e-10)
    # float32: skimage computes in float32, nerase in float64 (the module docstring's 1e-6)
    a32, b32 = rng_image(26).astype(np.float32), _noisy(rng_image(26), 0.05, 27).astype(np.float32)
    assert ssim(a32, b32) == pytest.approx(skimage_ssim(a32, b32), abs=1e-6)
    # both reject an image smaller than the 11x11 window
    with pytest.raises(ValueError):
        skimage_ssim(np.zeros((10, 20, 3)), np.zeros((10, 20, 3)))
    with pytest.raises(ValueError, match="at least 11x11"):
        ssim(np.zeros((10, 20, 3)), np.zeros((10, 20, 3)))


# ---------------------------------------------------------------------------------------------
# box SSIM and texture: the scores of a fill
# ---------------------------------------------------------------------------------------------


def _textured(h: int = 64, w: int = 80, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    from scipy.ndimage import gaussian_filter as gf

    return np.clip(0.5 + 2.5 * gf(rng.normal(0, 0.1, (h, w, 3)), (1.0, 1.0, 0)), 0, 1)


def test_box_ssim_sees_a_smear_the_whole_image_ssim_dilutes() -> None:
    from scipy.ndimage import gaussian_filter as gf

    from nerase.metrics import box_ssim

    truth = _textured()
    mask = np.zeros(truth.shape[:2], bool)
    mask[28:40, 30:46] = True
    smear = truth.copy()
    smear[mask] = gf(truth, (4, 4, 0))[mask]
    assert box_ssim(truth, truth, mask) == pytest.approx(1.0)
    whole, boxed = ssim(smear, truth), box_ssim(smear, truth, mask)
    assert boxed < whole - 0.2 and boxed < 0.75
    assert np.isnan(box_ssim(smear, truth, np.zeros_like(mask)))


@pytest.mark.parametrize("where", [(0, 0), (63, 79), (30, 0)])
def test_the_mask_box_is_at_least_a_window_and_inside_the_image(where) -> None:
    from nerase.metrics import SSIM_WIN, mask_box

    mask = np.zeros((64, 80), bool)
    mask[where] = True
    rows, cols = mask_box(mask, mask.shape)
    assert rows.stop - rows.start >= SSIM_WIN and cols.stop - cols.start >= SSIM_WIN
    assert 0 <= rows.start and rows.stop <= 64 and 0 <= cols.start and cols.stop <= 80
    assert mask[rows, cols].any()
    assert mask_box(np.zeros((64, 80), bool), (64, 80)) is None
    tiny = np.ones((8, 9), bool)  # an image smaller than the window: the whole image
    assert mask_box(tiny, tiny.shape) == (slice(0, 8), slice(0, 9))


def test_the_texture_ratio_scores_a_smear_and_as_much_noise_alike_and_a_shifted_texture_well() -> None:
    from scipy.ndimage import gaussian_filter as gf

    from nerase.metrics import texture_ratio

    truth = _textured(seed=1)
    mask = np.zeros(truth.shape[:2], bool)
    mask[16:48, 20:60] = True
    assert texture_ratio(truth, truth, mask) == pytest.approx(1.0)
    smear = gf(truth, (4, 4, 0))
    r_smear = texture_ratio(smear, truth, mask)
    assert r_smear < 0.15  # distance from 1 above 0.85
    rng = np.random.default_rng(2)
    noisy = np.clip(truth + rng.normal(0, 0.06, truth.shape), 0, 1)
    assert texture_ratio(noisy, truth, mask) > 1.85  # noise added: a distance from 1 like the smear's
    other = _textured(seed=3)  # the same kind of texture, not aligned: PSNR is poor, texture right
    assert abs(texture_ratio(other, truth, mask) - 1.0) < 0.25 and psnr(other, truth, mask) < 25
    flat = np.full_like(truth, 0.4)  # a smooth truth says nothing of texture
    assert np.isnan(texture_ratio(smear, flat, mask))
    assert np.isnan(texture_ratio(truth, truth, np.zeros_like(mask)))
    u8 = (truth * 255).round().astype(np.uint8)
    assert texture_ratio(u8, u8, mask) == pytest.approx(1.0)


def test_a_colour_transform_fitted_on_one_half_scores_the_other() -> None:
    """A photo whose exposure and white balance drifted from the render scores low plainly and
    high once the transform fitted on the left half is put on the right; without drift the fit
    changes next to nothing; a flat left half (nothing to fit) keeps the transform near the
    identity, finite, instead of a wild one."""
    from nerase.metrics import fit_colour_transform, half_fitted_scores

    rng = np.random.default_rng(3)
    render = np.clip(gaussian_filter(rng.random((60, 80, 3)), (2, 2, 0)) * 1.6 - 0.3, 0.0, 1.0)
    a = np.diag([0.8, 0.85, 0.75]) + 0.02
    photo = np.clip(render @ a.T + [0.03, 0.0, 0.05], 0.0, 1.0)
    got = half_fitted_scores(render, photo)
    assert got["psnr_plain"] < 28.0 and got["psnr"] > 40.0 and got["ssim"] > got["ssim_plain"], got
    same = half_fitted_scores(render, render)
    assert same["psnr"] > 50.0 and same["ssim"] == pytest.approx(same["ssim_plain"], abs=1e-3)
    flat = render.copy()
    flat[:, :40] = 0.4
    fa, fb = fit_colour_transform(flat[:, :40], photo[:, :40])
    assert np.isfinite(fa).all() and np.abs(fa - np.eye(3)).max() < 0.5 and np.isfinite(half_fitted_scores(flat, photo)["psnr"])
    with pytest.raises(ValueError, match="HxWx3"):
        half_fitted_scores(render[..., 0], photo[..., 0])
