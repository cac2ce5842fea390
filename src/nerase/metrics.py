"""Image metrics: PSNR (whole image or inside an object mask), SSIM, texture energy, and a held-out
view's scores with a colour transform fitted on one half and scored on the other
(:func:`half_fitted_scores`: fair to per-photo appearance codes and to exposure drift).

Conventions:

* images are HxW (grayscale) or HxWxC arrays, channels last;
* float images must lie in [0, 1] (in [0, ``max_val``] / [0, ``data_range``] when those are set):
  a float value outside is a ``ValueError`` naming the range seen (an image on another scale, e.g.
  0-255 floats, would otherwise score as nonsense); NaN is not range-checked; ``uint8`` images are
  converted to [0, 1] by dividing by 255 (so keep ``max_val`` / ``data_range`` at 1.0 for them);
  other integer types are refused; torch tensors are accepted and converted to numpy; all
  arithmetic runs in float64;
* masks are boolean HxW (or any shape that is a leading part of the image shape, or the image
  shape itself); non-boolean masks count ``> 0`` as inside.

:func:`ssim` reproduces ``skimage.metrics.structural_similarity(a, b, gaussian_weights=True,
sigma=1.5, use_sample_covariance=False, channel_axis=-1, data_range=1.0)``: an 11x11 Gaussian
window (sigma 1.5, ``scipy.ndimage.gaussian_filter`` with ``truncate=3.5``, ``mode="reflect"``),
K1 = 0.01, K2 = 0.03, population (co)variances, the SSIM map cropped by ``(11 - 1) // 2 = 5``
pixels on every side before averaging, and the mean over channels. (skimage computes float32
inputs in float32; this module always uses float64, so the two agree to about 1e-6 there.)
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5
#: Side of the Gaussian window that ``SSIM_SIGMA`` and ``SSIM_TRUNCATE`` give in scipy (11).
SSIM_WIN = 2 * int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5) + 1
SSIM_K1 = 0.01
SSIM_K2 = 0.03


def _as_float_image(x, name: str, peak: float = 1.0) -> np.ndarray:
    """``x`` as float64: uint8 divided by 255; a float image as it is, its values (NaN aside) checked
    to lie in [0, ``peak``] (a ``ValueError`` naming the range seen)."""
    if hasattr(x, "detach") and hasattr(x, "cpu"):  # torch tensor, without importing torch
        x = x.detach().cpu().numpy()
    arr = np.asarray(x)
    if arr.dtype == np.uint8:
        return arr.astype(np.float64) / 255.0
    if np.issubdtype(arr.dtype, np.floating):
        if arr.size:
            lo, hi = float(np.fmin.reduce(arr, axis=None)), float(np.fmax.reduce(arr, axis=None))
            if lo < 0.0 or hi > peak:
                raise ValueError(f"{name}: float image values span [{lo:.6g}, {hi:.6g}], outside [0, {peak:g}]; "
                                 f"scale it to [0, {peak:g}] (or pass a uint8 image for 0-255 values)")
        return arr.astype(np.float64, copy=False)
    raise ValueError(f"{name}: expected a float image in [0, 1] or a uint8 image, got dtype {arr.dtype}")


def _pair(a, b, peak: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Both images as float64 of equal, non-empty shape (float inputs in [0, ``peak``])."""
    x = _as_float_image(a, "a", peak)
    y = _as_float_image(b, "b", peak)
    if x.shape != y.shape:
        raise ValueError(f"image shapes differ: {x.shape} vs {y.shape}")
    if x.size == 0:
        raise ValueError("images are empty")
    return x, y


def psnr(a, b, mask=None, max_val: float = 1.0) -> float:
    """Peak signal-to-noise ratio ``10 log10(max_val^2 / MSE)`` in dB (``inf`` for identical images).

    Args:
        a, b: images of equal shape (see the module docstring for dtypes).
        mask: optional mask restricting the MSE to the pixels inside it (all channels of those
            pixels); must match the image's leading dimensions and select at least one pixel.
        max_val: peak value of the (converted) images.

    Raises:
        ValueError: for differing shapes, float values outside [0, ``max_val``], a mask of the
            wrong shape or an empty mask.
    """
    x, y = _pair(a, b, max_val)
    sq = (x - y) ** 2
    if mask is None:
        mse = float(sq.mean())
    else:
        if hasattr(mask, "detach") and hasattr(mask, "cpu"):
            mask = mask.detach().cpu().numpy()
        m = np.asarray(mask)
        m = m if m.dtype == np.bool_ else m > 0
        if m.shape != x.shape[: m.ndim]:
            raise ValueError(f"mask shape {m.shape} does not match image shape {x.shape}")
        if not m.any():
            raise ValueError("mask is empty: no pixel to compute PSNR on")
        mse = float(sq[m].mean())
    if mse == 0.0:
        return float("inf")
    return float(10.0 * np.log10(max_val**2 / mse))


def masked_psnr(a, b, mask, max_val: float = 1.0) -> float:
    """Object-mask PSNR: :func:`psnr` over the pixels inside ``mask`` only (SPIn-NeRF style).

    In object-removal evaluation the mask marks the erased object's region, so this measures how
    well the inpainted content matches the ground truth there, undiluted by the (easy) rest of
    the image. The MSE averages over the masked pixels and all their channels.
    """
    if mask is None:
        raise ValueError("masked_psnr needs a mask")
    return psnr(a, b, mask=mask, max_val=max_val)


def _ssim_channel(x: np.ndarray, y: np.ndarray, data_range: float) -> float:
    def filt(img: np.ndarray) -> np.ndarray:
        return gaussian_filter(img, sigma=SSIM_SIGMA, truncate=SSIM_TRUNCATE, mode="reflect")

    ux, uy = filt(x), filt(y)
    vx = filt(x * x) - ux * ux
    vy = filt(y * y) - uy * uy
    vxy = filt(x * y) - ux * uy
    c1 = (SSIM_K1 * data_range) ** 2
    c2 = (SSIM_K2 * data_range) ** 2
    s = ((2.0 * ux * uy + c1) * (2.0 * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
    pad = (SSIM_WIN - 1) // 2
    return float(s[pad:-pad, pad:-pad].mean(dtype=np.float64))


def ssim(a, b, data_range: float = 1.0) -> float:
    """Mean structural similarity of two HxW or HxWxC images (channels averaged).

    Matches ``skimage.metrics.structural_similarity`` with ``gaussian_weights=True, sigma=1.5,
    use_sample_covariance=False, channel_axis=-1`` (see the module docstring).

    Raises:
        ValueError: for differing shapes, float values outside [0, ``data_range``], other ranks,
            or images smaller than 11x11.
    """
    x, y = _pair(a, b, data_range)
    if x.ndim == 2:
        x, y = x[..., None], y[..., None]
    if x.ndim != 3:
        raise ValueError(f"ssim expects HxW or HxWxC images, got shape {x.shape}")
    if x.shape[0] < SSIM_WIN or x.shape[1] < SSIM_WIN:
        raise ValueError(f"ssim needs images of at least {SSIM_WIN}x{SSIM_WIN} pixels, got {x.shape[:2]}")
    return float(np.mean([_ssim_channel(x[..., c], y[..., c], data_range) for c in range(x.shape[-1])]))


# --------------------------------------------------------------------------------------------
# scores of a fill: structure over the mask's box, texture inside the mask
# --------------------------------------------------------------------------------------------

#: Box SSIM: the mask's bounding box grown by the SSIM window's reach on every side, at least
#: SSIM_WIN pixels each way, within the image.
BOX_PAD = SSIM_WIN // 2
#: Texture: the luminance's gradient energy (squared central differences, per pixel) is compared
#: where the truth is textured: its local energy (Gaussian-weighted, sigma TEXTURE_SIGMA pixels) at
#: least TEXTURE_MIN_ENERGY (a gradient of 4/255 per pixel); a smooth truth says nothing of texture.
TEXTURE_SIGMA, TEXTURE_MIN_ENERGY = 2.0, (4.0 / 255.0) ** 2
#: Rec. 601 luma weights of R, G, B.
LUMA = np.array([0.299, 0.587, 0.114])


def mask_box(mask, shape: tuple[int, int], pad: int = BOX_PAD) -> tuple[slice, slice] | None:
    """The rows and columns of ``mask``'s bounding box grown by ``pad`` and to at least
    ``SSIM_WIN`` pixels each way (shifted to stay inside ``shape``); None for an empty mask."""
    m = np.asarray(mask) > 0
    if not m.any():
        return None
    out = []
    for axis, size in enumerate(shape[:2]):
        idx = np.nonzero(m.any(axis=1 - axis))[0]
        lo, hi = int(idx[0]) - pad, int(idx[-1]) + 1 + pad
        short = SSIM_WIN - (hi - lo)
        if short > 0:
            lo, hi = lo - short // 2, hi + short - short // 2
        lo, hi = max(lo, 0), min(hi, size)
        if hi - lo < SSIM_WIN:  # at an image edge: grow inward
            lo, hi = (0, min(SSIM_WIN, size)) if lo == 0 else (max(size - SSIM_WIN, 0), size)
        out.append(slice(lo, hi))
    return out[0], out[1]


def box_ssim(a, b, mask, data_range: float = 1.0) -> float:
    """SSIM (:func:`ssim`) over ``mask``'s bounding box (:func:`mask_box`): the structure of the
    filled region and its seam, not diluted by the rest of the image; NaN for an empty mask."""
    x, y = _pair(a, b, data_range)
    box = mask_box(mask, x.shape)
    if box is None:
        return float("nan")
    return ssim(x[box], y[box], data_range=data_range)


def gradient_energy(img) -> np.ndarray:
    """Per-pixel squared gradient magnitude of the luminance (central differences), float64 HxW."""
    x = _as_float_image(img, "image")
    lum = x @ LUMA if x.ndim == 3 and x.shape[-1] == 3 else (x.mean(axis=-1) if x.ndim == 3 else x)
    gy, gx = np.gradient(lum)
    return gx * gx + gy * gy


def texture_sums(pred, truth, mask) -> tuple[float, float, int]:
    """The gradient energy of ``pred`` and of ``truth`` summed over the pixels of ``mask`` where the
    truth is textured (local energy >= ``TEXTURE_MIN_ENERGY``), and those pixels counted: pooled
    over frames, the two sums give :func:`texture_ratio`'s ratio."""
    p, t = _pair(pred, truth)
    ep, et = gradient_energy(p), gradient_energy(t)
    region = (np.asarray(mask) > 0) & (gaussian_filter(et, TEXTURE_SIGMA, mode="reflect") >= TEXTURE_MIN_ENERGY)
    return float(ep[region].sum()), float(et[region].sum()), int(region.sum())


def texture_ratio(pred, truth, mask) -> float:
    """The fill's texture against the truth's inside ``mask``: the gradient energy of ``pred`` over
    that of ``truth`` where the truth is textured (:func:`texture_sums`). 1 is the truth's amount of
    texture, 0 a smear, above 1 noise or seams; NaN where the truth has no textured pixel there.
    Its distance from 1 (``abs(r - 1)``) scores a smear and as much noise alike."""
    return pooled_texture_ratio(*texture_sums(pred, truth, mask))


def pooled_texture_ratio(fill: float, truth: float, px: int) -> float:
    """The texture ratio of :func:`texture_sums`' sums (added over frames): ``fill / truth``, NaN
    without a textured pixel."""
    return fill / truth if px and truth > 0 else float("nan")


#: Ridge weight of :func:`fit_colour_transform` toward the identity, per pixel of the fit (a
#: nearly flat half image still gives a transform near the identity, not a wild one).
COLOUR_FIT_RIDGE = 1e-3


def fit_colour_transform(src, dst) -> tuple[np.ndarray, np.ndarray]:
    """The affine colour transform ``dst ~ src @ A.T + b`` (A 3x3, b 3) over pixels (..., 3),
    least squares with a small ridge toward the identity (:data:`COLOUR_FIT_RIDGE`)."""
    x = _as_float_image(src, "src").reshape(-1, 3)
    y = _as_float_image(dst, "dst").reshape(-1, 3)
    if len(x) != len(y):
        raise ValueError(f"src and dst hold {len(x)} and {len(y)} pixels")
    xh = np.concatenate([x, np.ones((len(x), 1))], axis=1)
    lam = COLOUR_FIT_RIDGE * len(x)
    prior = np.vstack([np.eye(3), np.zeros((1, 3))])  # the identity: A = I, b = 0
    w = np.linalg.solve(xh.T @ xh + lam * np.eye(4), xh.T @ y + lam * prior)
    return w[:3].T, w[3]


def half_fitted_scores(render, photo) -> dict[str, float]:
    """A held-out view scored fairly to a field with per-photo colour codes (or to a photo whose
    exposure drifted): the colour transform from ``render`` to ``photo`` fitted on the left half
    of the image and scored on the right half (``psnr``, ``ssim``), beside the right half's plain
    scores (``psnr_plain``, ``ssim_plain``). No pixel the scores read chose the transform."""
    r, p = _pair(render, photo)
    if r.ndim != 3 or r.shape[-1] != 3:
        raise ValueError(f"half_fitted_scores needs HxWx3 images, got {r.shape}")
    half = r.shape[1] // 2
    a, b = fit_colour_transform(r[:, :half], p[:, :half])
    right = np.clip(r[:, half:] @ a.T + b, 0.0, 1.0)
    return {"psnr": psnr(right, p[:, half:]), "ssim": ssim(right, p[:, half:]),
            "psnr_plain": psnr(r[:, half:], p[:, half:]), "ssim_plain": ssim(r[:, half:], p[:, half:])}
