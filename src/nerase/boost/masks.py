"""Accumulation ratios and low-accumulation masks (NeRF This!, section 2.2.1 and Algorithm 2).

The **accumulation ratio** of a view is the share of its pixels whose opacity (the field's
accumulated weight, ``acc``) is at least ``threshold`` (0.5 by default); the paper's "share of
white bytes" in a binarized accumulation map. The mean opacity is reported with it, so that the
threshold's effect is visible.

The **low-accumulation mask** of a rendered view, where inpainting may add what the field lacks:

* *k-means path* (the accumulation ratio at least ``min_ratio``): the inverted accumulation
  ``1 - acc``; the convex hull of each connected region below the threshold, filled (it draws the
  region's border and joins its pieces); then ``passes`` rounds of feathering (a Gaussian blur
  that only spreads the map outward) each followed by a two-cluster k-means of the map's values
  (:func:`two_means_threshold`), whose upper cluster is the mask; finally grown by ``grow`` pixels
  to take in the noise at the edge of the low-accumulation area;
* *Laplacian path* (the ratio below ``min_ratio``, or the k-means mask covering the whole image
  or none of it): the pixels where the magnitude of the render's Laplacian exceeds
  ``edge_threshold`` are its high-frequency edges (where the field converged; the paper's "noise
  would not have any above a certain threshold"); the same feathering and k-means on that edge
  map, inverted and grown by ``grow`` pixels, covers the smooth, unconverged areas.

A mask that still covers (almost) all of the image, or nothing, is not used: the view is skipped
with the reason (nothing to paint from, or nothing to paint).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from nerase.morphology import dilate


@dataclass(frozen=True)
class MaskConfig:
    """Algorithm 2's constants."""

    threshold: float = 0.5  # opacity at which a pixel counts as accumulated
    min_ratio: float = 0.5  # below this accumulation ratio the Laplacian path is taken
    feather: float = 2.0  # sigma (pixels) of one feathering blur
    passes: int = 3  # feathering + k-means rounds
    grow: int = 2  # pixels the final mask is grown by
    edge_threshold: float = 0.05  # |Laplacian| of the luminance in [0, 1] (4-neighbour) marking an edge
    max_cover: float = 0.95  # a mask covering more of the image than this counts as "all of it"
    min_cover: float = 5e-3  # ... and less than this as "none of it" (specks are not worth painting)

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"mask threshold must be in (0, 1), got {self.threshold!r}")
        if not 0.0 <= self.min_ratio <= 1.0 or not 0.0 <= self.min_cover < self.max_cover <= 1.0:
            raise ValueError(f"mask min_ratio must be in [0, 1] and 0 <= min_cover < max_cover <= 1, got "
                             f"{self.min_ratio!r}, {self.min_cover!r}, {self.max_cover!r}")
        if not self.feather > 0 or self.passes < 1 or self.grow < 0 or not self.edge_threshold > 0:
            raise ValueError(f"mask feather must be > 0, passes >= 1, grow >= 0, edge_threshold > 0, got "
                             f"{self.feather!r}, {self.passes!r}, {self.grow!r}, {self.edge_threshold!r}")


def _acc(acc) -> np.ndarray:
    a = np.asarray(acc, np.float64)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"an accumulation map must be a non-empty [H, W] array, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("an accumulation map must be finite (it has NaN or inf values)")
    return np.clip(a, 0.0, 1.0)


def accumulation_ratio(acc, threshold: float = 0.5) -> float:
    """The share of pixels with opacity at least ``threshold``."""
    return accumulation_stats(acc, threshold)["ratio"]


def accumulation_stats(acc, threshold: float = 0.5) -> dict:
    """``ratio`` (the share of pixels with opacity at least ``threshold``), ``mean`` opacity and the
    ``threshold`` used: the one place the ratio is computed."""
    a = _acc(acc)
    return {"ratio": float((a >= threshold).mean()), "mean": float(a.mean()), "threshold": float(threshold)}


def two_means_threshold(values: np.ndarray, iterations: int = 64) -> float | None:
    """The split of 1-D ``values`` into two clusters by k-means (k = 2, started at the extremes,
    so deterministic): the midpoint of the two means; None when the values are all equal."""
    v = np.asarray(values, np.float64).ravel()
    lo, hi = float(v.min()), float(v.max())
    if not hi > lo:
        return None
    t = 0.5 * (lo + hi)
    for _ in range(iterations):
        upper = v >= t
        if upper.all() or not upper.any():  # values apart only by rounding: no second cluster
            break
        new = 0.5 * (float(v[~upper].mean()) + float(v[upper].mean()))
        if abs(new - t) <= 1e-12 * max(1.0, abs(t)):
            break
        t = new
    return t


def _hulls(binary: np.ndarray) -> np.ndarray:
    """Each connected region of ``binary`` (8-connected) replaced by its filled convex hull: the
    hull of its outer contour."""
    out = np.zeros(binary.shape, np.uint8)
    contours, _ = cv2.findContours(binary.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    for c in contours:
        cv2.fillConvexPoly(out, cv2.convexHull(c), 1)
    return (out > 0) | binary.astype(bool)


def _feather_kmeans(soft: np.ndarray, cfg: MaskConfig) -> np.ndarray:
    """``passes`` rounds of a blur that only spreads ``soft`` outward, each followed by the
    two-means split whose upper cluster joins the map at full strength; the last split's mask."""
    c = np.asarray(soft, np.float64)
    mask = np.zeros(c.shape, bool)
    for _ in range(cfg.passes):
        c = np.maximum(c, cv2.GaussianBlur(c, (0, 0), cfg.feather))
        t = two_means_threshold(c)
        mask = c >= t if t is not None else np.full(c.shape, bool(c.flat[0] > 0.5))
        c = np.maximum(c, mask.astype(np.float64))
    return mask


def _laplacian_edges(rgb: np.ndarray, threshold: float) -> np.ndarray:
    """The render's high-frequency edges: where the magnitude of its luminance's Laplacian (the
    4-neighbour kernel, replicated border) is above ``threshold``."""
    img = np.asarray(rgb, np.float32)
    gray = img if img.ndim == 2 else img[..., :3] @ np.array([0.299, 0.587, 0.114], np.float32)
    lap = np.abs(cv2.Laplacian(gray, cv2.CV_32F, ksize=1, borderType=cv2.BORDER_REPLICATE))
    return (lap > threshold).astype(np.float64)


def low_accumulation_mask(rgb: np.ndarray, acc: np.ndarray, cfg: MaskConfig = MaskConfig()) -> tuple[np.ndarray | None, dict]:
    """The mask of what to inpaint in one rendered view (``rgb`` [H, W, 3] in [0, 1], ``acc``
    [H, W]). Returns ``(mask or None, info)``: ``info`` has ``path`` (``kmeans`` or ``laplacian``),
    the accumulation ``ratio`` and ``mean``, the mask's ``cover`` (share of the image), and with no
    mask the ``skip`` reason; ``fallback`` says why the Laplacian path was taken."""
    a = _acc(acc)
    img = np.asarray(rgb, np.float64)
    if img.shape[:2] != a.shape:
        raise ValueError(f"render {img.shape[:2]} and accumulation map {a.shape} differ in size")
    if not np.isfinite(img).all():
        raise ValueError("the render has NaN or inf values")
    stats = accumulation_stats(a, cfg.threshold)
    info = {"ratio": stats["ratio"], "mean": stats["mean"], "path": "kmeans"}

    def usable(m: np.ndarray) -> str:
        cover = float(m.mean())
        if cover > cfg.max_cover:
            return f"covers {cover:.3f} of the image (more than {cfg.max_cover})"
        if cover < cfg.min_cover:
            return f"covers {cover:.4f} of the image (less than {cfg.min_cover})"
        return ""

    fallback = ""
    mask = None
    if stats["ratio"] < cfg.min_ratio:
        fallback = f"accumulation ratio {stats['ratio']:.3f} below {cfg.min_ratio}"
    else:
        low = a < cfg.threshold
        soft = np.maximum(1.0 - a, _hulls(low).astype(np.float64))
        mask = dilate(_feather_kmeans(soft, cfg), cfg.grow) if low.any() else np.zeros(a.shape, bool)
        why = usable(mask)
        if why:
            fallback, mask = f"the k-means mask {why}", None
    if mask is None:
        info.update(path="laplacian", fallback=fallback)
        edges = _feather_kmeans(_laplacian_edges(img, cfg.edge_threshold), cfg)
        mask = dilate(~edges, cfg.grow)
    why = usable(mask)
    info["cover"] = float(mask.mean())
    if why:
        info["skip"] = f"the {info['path']} mask {why}"
        return None, info
    return mask, info
