"""The support plane (NeRaser section 3.4): a robust plane fit to the support points of every frame.

The points come from :func:`nerase.geometry.support_points.sample_support_points` (beside the
object, in every frame). This is the multi-view fit of the geometry step; the mask step's plane in
one depth image under a click (:func:`nerase.masks.support_plane.fit_support_plane`: RANSAC with a
relative inlier distance and a camera-side rule) is a different fit on purpose and gives different
planes.

The fit is ORTHOGONAL: it minimises (robustly) the distances of the points to the plane, the same in
every direction, unlike NeRaser's ``a x + b y + c z = -1`` Huber regression, which cannot represent a
plane through the origin and weighs the axes unequally. Steps, all in float64 after subtracting a
reference point (the coordinate-wise median), so world coordinates of 1e4 in float32 keep their
precision:

1. RANSAC initialisation scored by least median of squares: no inlier threshold is needed, and up to
   half the points may be gross outliers;
2. IRLS: weights from the orthogonal residuals (Huber or Tukey, scale from the median absolute
   residual), each step a weighted PCA: the normal is the eigenvector of the smallest eigenvalue of
   the weighted covariance around the weighted centroid;
3. checks that fail with a clear :class:`~nerase.io.InputError` rather than return a plane with an
   arbitrary normal: too few points, coincident or nearly collinear points, no consensus, or inliers
   as thick as they are wide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nerase.io import InputError

#: Fewest finite points a fit accepts.
MIN_POINTS = 3
#: Points are "nearly collinear" when the second in-plane spread (standard deviation) is below this
#: fraction of the first.
COLLINEAR_TOL = 1e-3
#: No plane when the inliers' thickness (standard deviation along the normal) exceeds this fraction
#: of their smaller in-plane spread.
MAX_THICKNESS = 0.1
#: No consensus when fewer than this fraction of the points are inliers.
MIN_INLIER_FRACTION = 0.3
#: Inliers lie within INLIER_SIGMAS robust standard deviations of the plane.
INLIER_SIGMAS = 3.0
#: Huber and Tukey tuning constants (95 % efficiency under Gaussian noise).
HUBER_K, TUKEY_C = 1.345, 4.685


@dataclass(frozen=True)
class PlaneFit:
    """A plane ``normal . x + offset = 0`` with unit ``normal``, and the quality of its fit.

    ``plane.json`` holds it (:meth:`as_dict`, :meth:`from_dict`; ``inliers`` are not stored).
    """

    normal: np.ndarray
    offset: float
    inlier_residual: float  # RMS orthogonal distance of the inliers
    inlier_fraction: float
    confidence: float  # in [0, 1]: inlier fraction x (1 - thickness / in-plane spread)
    n_points: int
    inliers: np.ndarray | None = None  # bool per input point (finite ones only can be True)

    def as_dict(self) -> dict:
        """The fit's fields of the ``plane.json`` record, in its order (the geometry step adds the
        depth source and the source-world copy)."""
        return {
            "normal": np.asarray(self.normal).tolist(),
            "offset": float(self.offset),
            "inlier_residual": float(self.inlier_residual),
            "inlier_fraction": float(self.inlier_fraction),
            "confidence": float(self.confidence),
            "n_points": int(self.n_points),
        }

    @classmethod
    def from_dict(cls, record: dict) -> PlaneFit:
        """The plane of a ``plane.json`` record with a plane (see :func:`~nerase.geometry.records.load_plane`
        for one without); other keys are ignored, ``inliers`` is None."""
        return cls(
            np.asarray(record["normal"], dtype=np.float64),
            float(record["offset"]),
            float(record["inlier_residual"]),
            float(record["inlier_fraction"]),
            float(record["confidence"]),
            int(record["n_points"]),
        )

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distances of (N, 3) points (positive on the normal's side), float64."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ref = self.point
        return (p - ref) @ self.normal

    @property
    def point(self) -> np.ndarray:
        """The point of the plane closest to the origin."""
        return -self.offset * self.normal

    def basis(self, hint: np.ndarray | None = None) -> np.ndarray:
        """(3, 3) rows ``u, v, n``: an orthonormal right-handed frame with ``n`` the normal.

        ``u`` is ``hint`` projected onto the plane when given (and not parallel to the normal).
        """
        n = self.normal
        if hint is not None:
            h = np.asarray(hint, dtype=np.float64) - (np.asarray(hint, dtype=np.float64) @ n) * n
        if hint is None or np.linalg.norm(h) < 1e-9:
            h = np.eye(3)[int(np.argmin(np.abs(n)))]
            h = h - (h @ n) * n
        u = h / np.linalg.norm(h)
        return np.stack([u, np.cross(n, u), n])

    def flipped(self) -> PlaneFit:
        return PlaneFit(-self.normal, -self.offset, self.inlier_residual, self.inlier_fraction, self.confidence,
                        self.n_points, self.inliers)

    def oriented_toward(self, point: np.ndarray) -> PlaneFit:
        """The same plane with its normal pointing to the side of ``point``."""
        return self.flipped() if float(self.signed_distance(point)[0]) < 0 else self


def _weighted_pca(x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted centroid, eigenvalues (ascending) and eigenvectors (columns) of the covariance."""
    sw = w.sum()
    c = (w[:, None] * x).sum(axis=0) / sw
    d = x - c
    cov = (w[:, None] * d).T @ d / sw
    evals, evecs = np.linalg.eigh(cov)
    return c, np.maximum(evals, 0.0), evecs


def _robust_sigma(r: np.ndarray, floor: float) -> float:
    """The residuals' standard deviation from their median absolute value (Gaussian consistent)."""
    return max(1.4826 * float(np.median(np.abs(r))), floor)


def _initial_scale(r: np.ndarray, floor: float) -> float:
    """Least-median-of-squares scale (with its small-sample factor), refined on the points within
    2.5 of it (Rousseeuw and Leroy's reweighted scale): the median alone over-estimates the scale
    when many points are outliers."""
    s0 = max(1.4826 * (1.0 + 5.0 / max(len(r) - 3, 1)) * float(np.median(np.abs(r))), floor)
    inl = np.abs(r) <= 2.5 * s0
    return max(float(np.sqrt(np.sum(r[inl] ** 2) / max(int(inl.sum()) - 3, 1))), floor)


def _ransac_lmeds(x: np.ndarray, iterations: int, rng: np.random.Generator, max_eval: int = 4000):
    """The plane through three points with the least median squared residual (least median of squares).

    The start of :func:`fit_plane`: no inlier threshold, so it needs no scale of the noise (the
    mask step's one-view RANSAC, :func:`nerase.masks.support_plane.fit_support_plane`, counts
    inliers within a distance relative to the clicked depth instead).
    """
    n = x.shape[0]
    ev = x if n <= max_eval else x[rng.choice(n, max_eval, replace=False)]
    idx = rng.integers(0, n, size=(iterations, 3))
    a, b, c = x[idx[:, 0]], x[idx[:, 1]], x[idx[:, 2]]
    nrm = np.cross(b - a, c - a)
    length = np.linalg.norm(nrm, axis=1)
    scale = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - a, axis=1)
    ok = length > 1e-6 * np.maximum(scale, 1e-300)  # not degenerate: the triangle has an angle
    if not ok.any():
        return None
    nrm = nrm[ok] / length[ok, None]
    a = a[ok]
    med = np.empty(len(nrm))
    for s in range(0, len(nrm), 64):  # (64, max_eval) residuals at a time
        r = (ev[None, :, :] - a[s : s + 64, None, :]) @ nrm[s : s + 64, :, None]
        med[s : s + 64] = np.median(r[..., 0] ** 2, axis=1)
    best = int(np.argmin(med))
    return nrm[best], a[best]


def fit_plane(
    points: np.ndarray,
    method: str = "irls",
    loss: str = "huber",
    threshold: float | None = None,
    iterations: int = 256,
    max_iter: int = 50,
    seed: int = 0,
) -> PlaneFit:
    """Fit a plane robustly to (N, 3) points (any float dtype; non-finite rows are ignored).

    Args:
        method: ``"irls"`` (RANSAC start, then iteratively reweighted weighted-PCA steps) or
            ``"ransac"`` (RANSAC start, then one least-squares PCA refit on its inliers).
        loss: IRLS weights, ``"huber"`` (with a final step on the inliers only, so gross outliers
            have no influence) or ``"tukey"`` (redescending).
        threshold: inlier distance; default INLIER_SIGMAS robust standard deviations.
        iterations: RANSAC samples; max_iter: IRLS steps at most.

    Returns:
        the :class:`PlaneFit`; its normal sign is arbitrary (see :meth:`PlaneFit.oriented_toward`).

    Raises:
        InputError: too few points, coincident / nearly collinear points, no consensus or no thin
            plane among the inliers (the message says which).
        ValueError: unknown ``method`` or ``loss``.
    """
    if method not in ("irls", "ransac"):
        raise ValueError(f"method must be 'irls' or 'ransac', got {method!r}")
    if loss not in ("huber", "tukey"):
        raise ValueError(f"loss must be 'huber' or 'tukey', got {loss!r}")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(p), axis=1)
    x_all = p[finite]
    n = x_all.shape[0]
    if n < MIN_POINTS:
        raise InputError(f"plane fit: {n} finite points, need at least {MIN_POINTS}")
    ref = np.median(x_all, axis=0)
    x = x_all - ref
    floor = _scale_floor(x, ref)
    rng = np.random.default_rng(seed)
    init = _ransac_lmeds(x, iterations, rng)
    if init is None:
        raise InputError(f"plane fit: the {n} points are nearly collinear (no non-degenerate triple)")
    normal, anchor = init
    r = (x - anchor) @ normal
    sigma = _initial_scale(r, floor)
    if method == "ransac":
        center, normal = _ransac_refit(x, r, sigma, threshold)
    else:
        center, normal = _irls(x, anchor, normal, sigma, floor, loss, threshold, max_iter)
    return _checked_fit(p, finite, x, ref, center, normal, floor, threshold)


def _inliers(r: np.ndarray, sigma: float, threshold: float | None) -> np.ndarray:
    """Residuals within ``threshold``, or INLIER_SIGMAS robust standard deviations without one."""
    return np.abs(r) <= (threshold if threshold is not None else INLIER_SIGMAS * sigma)


def _scale_floor(x: np.ndarray, ref: np.ndarray) -> float:
    """The smallest scale the fit uses (1e-12 of the points' largest spread), after checking that
    the points (around ``ref``) neither coincide nor lie on a line."""
    n = x.shape[0]
    _, evals, _ = _weighted_pca(x, np.ones(n))
    spread = np.sqrt(evals[::-1])  # descending standard deviations
    if spread[0] <= 1e-12 * max(1.0, float(np.abs(ref).max())):
        raise InputError(f"plane fit: all {n} points coincide")
    if spread[1] < COLLINEAR_TOL * spread[0]:
        raise InputError(f"plane fit: the {n} points are nearly collinear (spread ratio {spread[1] / spread[0]:.2g})")
    return 1e-12 * spread[0]


def _ransac_refit(x: np.ndarray, r: np.ndarray, sigma: float, threshold: float | None):
    """``method="ransac"``: one least-squares PCA refit on the RANSAC start's inliers (centre, normal)."""
    inl = _inliers(r, sigma, threshold)
    if inl.sum() < 3:
        raise InputError(f"plane fit: no consensus ({int(inl.sum())} of {x.shape[0]} points within the threshold)")
    center, _, evecs = _weighted_pca(x, inl.astype(np.float64))
    return center, evecs[:, 0]


def _irls(x: np.ndarray, anchor: np.ndarray, normal: np.ndarray, sigma: float, floor: float, loss: str,
          threshold: float | None, max_iter: int):
    """``method="irls"``: weighted-PCA steps from the RANSAC start (centre, normal)."""
    # The scale stays that of the initial fit: re-estimating it every step feeds back (a tilt
    # raises the residuals, a larger scale lets the outliers tilt the plane further). With a fixed
    # scale every step is a majorise-minimise step, so the robust cost never increases.
    center = anchor
    for _ in range(max_iter):
        r = (x - center) @ normal
        a = np.abs(r)
        if loss == "huber":
            k = HUBER_K * sigma
            w = np.where(a <= k, 1.0, k / np.maximum(a, 1e-300))
        else:
            c = TUKEY_C * sigma
            w = np.where(a < c, (1.0 - (a / c) ** 2) ** 2, 0.0)
        if w.sum() <= 0:
            break
        center, _, evecs = _weighted_pca(x, w)
        new = evecs[:, 0] * (1.0 if evecs[:, 0] @ normal >= 0 else -1.0)
        change = float(np.linalg.norm(new - normal))
        normal = new
        if change < 1e-12:
            break
    if loss == "huber":  # Huber keeps gross outliers with weight k / |r|: drop them for the final step
        r = (x - center) @ normal
        inl = _inliers(r, _robust_sigma(r, floor), threshold)
        if inl.sum() >= 3:
            center, _, evecs = _weighted_pca(x, inl.astype(np.float64))
            normal = evecs[:, 0] * (1.0 if evecs[:, 0] @ normal >= 0 else -1.0)
    return center, normal


def _checked_fit(p: np.ndarray, finite: np.ndarray, x: np.ndarray, ref: np.ndarray, center: np.ndarray,
                 normal: np.ndarray, floor: float, threshold: float | None) -> PlaneFit:
    """The :class:`PlaneFit` of the plane through ``center`` (relative to ``ref``) with ``normal``,
    after checking its inliers: a consensus, not on a line, thin."""
    n = x.shape[0]
    r = (x - center) @ normal
    sigma = _robust_sigma(r, floor)
    inl = _inliers(r, sigma, threshold)
    n_in = int(inl.sum())
    frac = n_in / n
    if n_in < 3 or frac < MIN_INLIER_FRACTION:
        raise InputError(f"plane fit: no consensus, only {n_in} of {n} points ({frac:.0%}) lie on the best plane")
    _, ev_in, _ = _weighted_pca(x, inl.astype(np.float64))
    s_in = np.sqrt(ev_in[::-1])
    if s_in[1] < COLLINEAR_TOL * s_in[0]:
        raise InputError(f"plane fit: the {n_in} inliers are nearly collinear (spread ratio {s_in[1] / s_in[0]:.2g})")
    thickness = float(np.sqrt(np.mean(r[inl] ** 2)))
    if thickness > MAX_THICKNESS * s_in[1]:
        raise InputError(
            f"plane fit: no plane, the inliers are {thickness / s_in[1]:.2g} times as thick as they are wide"
        )
    normal = normal / np.linalg.norm(normal)
    offset = -float(normal @ (center + ref))
    mask = np.zeros(p.shape[0], bool)
    mask[np.flatnonzero(finite)[inl]] = True
    confidence = float(frac * max(0.0, 1.0 - thickness / max(s_in[1], 1e-300)))
    return PlaneFit(normal, offset, thickness, float(frac), confidence, int(n), mask)


#: A clicked plane's three points must span a triangle whose smallest height is at least this
#: fraction of its longest side (three clicks nearly on a line give no reliable normal).
MIN_CLICK_HEIGHT = 0.05


def plane_through_points(points: np.ndarray) -> PlaneFit:
    """The plane through three points (3, 3): the last resort of a scene whose support plane no
    fit finds (scene option ``geometry.plane: {frame, points}``, three clicked pixels lifted by the
    depth). Its fit quality is that of an exact plane (residual 0, every point an inlier, confidence 1).

    Raises:
        InputError: not three finite points, or three points nearly on one line.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape != (3, 3) or not np.all(np.isfinite(p)):
        raise InputError(f"plane through clicks: need three finite 3D points, got {p.tolist()}")
    n = np.cross(p[1] - p[0], p[2] - p[0])
    area2 = float(np.linalg.norm(n))
    longest = max(float(np.linalg.norm(p[i] - p[j])) for i, j in ((0, 1), (1, 2), (0, 2)))
    if longest == 0.0 or area2 / longest < MIN_CLICK_HEIGHT * longest:
        raise InputError("plane through clicks: the three clicked points lie nearly on one line "
                         f"(triangle height {area2 / max(longest, 1e-300):.3g} for a longest side of {longest:.3g}); "
                         "click three points spread over the support, away from each other")
    n = n / area2
    return PlaneFit(n, -float(n @ p.mean(axis=0)), 0.0, 1.0, 1.0, 3, np.ones(3, bool))
