"""Image metrics: PSNR (whole image or inside an object mask) and SSIM.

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
