"""The object's soft edge: outline pixels whose colour is a blend of the object's and the background's.

Motion blur and anti-aliasing leave a rim of mixed pixels around an object; removal must cover them,
so :func:`add_soft_edge` adds them to a mask (and leaves sharp, exact masks as they are).
"""

from __future__ import annotations

import cv2
import numpy as np

from nerase.morphology import dilate, erode

#: Soft edge: rings of outline pixels examined and the least object share of their colour.
SOFT_RINGS = 2
SOFT_ALPHA = 0.3


def _nearest_colour_distance(img: np.ndarray, sel: np.ndarray, vs: np.ndarray, us: np.ndarray, r: int) -> np.ndarray:
    """For pixels (vs, us): the smallest colour distance to a ``sel`` pixel within a (2r+1)^2 window."""
    h, w = sel.shape
    best = np.full(len(vs), np.inf, np.float32)
    for dv in range(-r, r + 1):
        for du in range(-r, r + 1):
            v2 = np.clip(vs + dv, 0, h - 1)
            u2 = np.clip(us + du, 0, w - 1)
            ok = sel[v2, u2]
            dist = np.linalg.norm(img[v2, u2] - img[vs, us], axis=-1)
            best = np.where(ok, np.minimum(best, dist), best)
    return best


def add_soft_edge(
    image: np.ndarray, mask: np.ndarray, rings: int = SOFT_RINGS, alpha_min: float = SOFT_ALPHA
) -> np.ndarray:
    """Add the outline pixels that are a mix of object and background colour (blur, anti-aliasing).

    For each pixel just outside the mask (up to ``rings`` one-pixel rings), the object colour is
    the mean of the mask's interior nearby and the background colour the mean of the pixels
    beyond the ring nearby (7x7 windows). The pixel joins the mask when (a) its colour lies on
    the segment between them at ``alpha >= alpha_min`` towards the object and close to that
    segment (within half the object/background contrast, which must exceed 24 levels), and (b)
    no background pixel nearby (5x5) has a colour like it (within a quarter of the contrast):
    a textured background's own colours never join, so sharp, exact masks stay exact.
    """
    img = image[..., :3].astype(np.float32)
    out = mask.copy()
    k = (7, 7)
    for _ in range(rings):
        ring = dilate(out, 1) & ~out
        if not ring.any():
            break
        inner = erode(out, 1)
        if not inner.any():
            inner = out
        beyond = ~dilate(out, 2)

        def local_mean(sel):
            wsum = cv2.boxFilter(sel.astype(np.float32), -1, k, normalize=False)
            acc = cv2.boxFilter(img * sel[..., None], -1, k, normalize=False)
            return acc / np.maximum(wsum, 1e-6)[..., None], wsum

        fg, wf = local_mean(inner)
        bg, wb = local_mean(beyond)
        vs, us = np.nonzero(ring & (wf > 0) & (wb > 0))
        if not len(vs):
            break
        p, f, b = img[vs, us], fg[vs, us], bg[vs, us]
        diff = f - b
        contrast = np.linalg.norm(diff, axis=-1)
        alpha = ((p - b) * diff).sum(axis=-1) / np.maximum(contrast**2, 1e-6)
        resid = np.linalg.norm(p - b - alpha[:, None] * diff, axis=-1)
        mixed = (contrast > 24.0) & (alpha >= alpha_min) & (alpha <= 1.2) & (resid < 0.5 * contrast)
        if mixed.any():
            d_bg = _nearest_colour_distance(img, beyond, vs[mixed], us[mixed], 2)
            mixed[mixed] = d_bg > 0.25 * contrast[mixed]
        if not mixed.any():
            break
        out[vs[mixed], us[mixed]] = True
    return out
