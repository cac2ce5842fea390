"""Volume compositing (torch): the reference emission-absorption renderer fast kernels are tested against.

Model (emission-absorption quadrature, as in NeRF): a ray carries samples ``i = 0..S-1`` with
density ``sigma_i >= 0``, interval length ``delta_i >= 0`` (ray distance) and value ``c_i``
(colour, features, ...). With optical depth ``tau_i = sigma_i * delta_i``::

    alpha_i = 1 - exp(-tau_i)                     opacity of the interval
    T_i     = exp(-sum_{j<i} tau_j)               transmittance BEFORE sample i (T_0 = 1)
    w_i     = T_i * alpha_i                       weight
    acc     = sum_i w_i = 1 - T_final             accumulated opacity, in [0, 1]
    out     = sum_i w_i c_i + (1 - acc) * background

Numerical rules (forward AND backward stay finite):

* everything is computed in float64 and cast back to the inputs' dtype at the end;
* negative densities and negative deltas are clamped to 0; densities above :data:`SIGMA_MAX`
  (``+inf`` included) are clamped to it (zero gradient there), so ``tau`` never becomes NaN and a
  zero-length interval (``delta == 0``) always has zero weight, whatever its density; deltas
  above :data:`DELTA_MAX` are clamped to it;
* ``tau`` is clamped to :data:`TAU_MAX` before any ``exp``, which is exact in value
  (``exp(-TAU_MAX) == 0``): a huge density (1e30, inf) gives ``alpha == 1`` and zero transmittance
  behind it, with zero (not NaN) gradients through the saturated sample;
* ``alpha = -expm1(-tau)`` keeps precision for tiny ``tau`` (grazing rays, many short samples);
* ``T`` uses the exponent of an EXCLUSIVE cumulative sum of ``tau``, not a product of
  ``1 - alpha`` (no division, no cancellation).

NaN inputs are not masked: they propagate, so upstream bugs stay visible.

Depth: if the samples' ``t`` are ray distances (see :mod:`nerase.rays`), :func:`expected_depth`
returns a ray distance; multiply by the ray's ``zscale`` for z-depth.

The packed layout (:func:`composite_packed`) stores the samples of all rays in one flat array,
grouped by ray: ``ray_index`` [M] says which ray each sample belongs to and must be sorted
(non-decreasing), samples of a ray in their order along it.
"""

from __future__ import annotations

import torch

#: Optical depths are clamped to this before ``exp``: ``exp(-TAU_MAX)`` is exactly 0 in float64.
TAU_MAX = 1e4

#: Densities are clamped to this (``inf`` included). Any interval longer than
#: ``TAU_MAX / SIGMA_MAX = 1e-26`` is opaque either way, so values are unchanged; the cap keeps
#: ``d tau / d delta = sigma`` finite (in float32 too) for zero-length intervals.
SIGMA_MAX = 1e30

#: Interval lengths are clamped to this (``inf`` included, e.g. a last interval "to infinity");
#: it keeps ``d tau / d sigma = delta`` finite. 1e10 is NeRF's customary "infinite" last delta.
DELTA_MAX = 1e10


def _optical_depth(sigma: torch.Tensor, deltas: torch.Tensor) -> torch.Tensor:
    """``tau = clamp(sigma) * clamp(delta)`` in float64, finite and with finite gradients."""
    s = sigma.to(torch.float64).clamp(0.0, SIGMA_MAX)
    d = deltas.to(torch.float64).clamp(0.0, DELTA_MAX)
    # s * d <= 1e40 is finite in float64; where it exceeds TAU_MAX the clamp gives zero gradient
    # to both factors, and both factors are finite, so no 0 * inf arises in the backward pass.
    return (s * d).clamp(max=TAU_MAX)


def _out_dtype(*tensors: torch.Tensor) -> torch.dtype:
    dtype = tensors[0].dtype
    for t in tensors[1:]:
        dtype = torch.promote_types(dtype, t.dtype)
    return dtype if dtype.is_floating_point else torch.get_default_dtype()


def composite(
    sigma: torch.Tensor,
    deltas: torch.Tensor,
    values: torch.Tensor,
    background: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Composite dense, equally sized sample batches.

    Args:
        sigma: [R, S] densities (any leading batch shape ``[..., S]`` works).
        deltas: [R, S] interval lengths (ray distance).
        values: [R, S, C] per-sample values.
        background: None (black / nothing), [C], or [R, C]: added with weight ``1 - acc``.

    Returns:
        dict with ``weights`` [R, S], ``transmittance`` [R, S] (before each sample), ``acc`` [R]
        (= weights.sum(-1) = 1 - final transmittance) and ``out`` [R, C], in the inputs' dtype.
    """
    if sigma.shape != deltas.shape:
        raise ValueError(f"sigma {tuple(sigma.shape)} and deltas {tuple(deltas.shape)} must have the same shape")
    if values.shape[:-1] != sigma.shape:
        raise ValueError(f"values {tuple(values.shape)} must be sigma's shape {tuple(sigma.shape)} plus a channel axis")
    wdtype = _out_dtype(sigma, deltas)
    vdtype = _out_dtype(sigma, deltas, values)
    tau = _optical_depth(sigma, deltas)
    alpha = -torch.expm1(-tau)
    cum = torch.cumsum(tau, dim=-1)
    excl = torch.cat([torch.zeros_like(cum[..., :1]), cum], dim=-1)[..., :-1]
    trans = torch.exp(-excl)
    weights = trans * alpha
    acc = weights.sum(dim=-1)
    out = (weights.unsqueeze(-1) * values.to(torch.float64)).sum(dim=-2)
    return _result(weights, trans, acc, out, background, wdtype, vdtype)


def expected_depth(
    weights: torch.Tensor,
    t_mid: torch.Tensor,
    acc: torch.Tensor | None = None,
    normalize: bool = False,
    eps: float = 1e-10,
) -> torch.Tensor:
    """Expected ray distance ``sum_i w_i t_i`` over the last axis.

    With ``normalize=True`` the sum is divided by ``acc`` (default ``weights.sum(-1)``), giving
    the depth of the surface alone (not pulled towards 0 by transparency); rays with
    ``acc <= eps`` get 0, with finite gradients.
    """
    depth = (weights * t_mid).sum(dim=-1)
    if not normalize:
        return depth
    if acc is None:
        acc = weights.sum(dim=-1)
    ok = acc > eps
    return torch.where(ok, depth / torch.where(ok, acc, torch.ones_like(acc)), torch.zeros_like(depth))


def _check_packed(ray_index: torch.Tensor, m: int, n_rays: int) -> None:
    if ray_index.dtype != torch.int64:
        raise ValueError(f"ray_index must be int64, got {ray_index.dtype}")
    if ray_index.shape != (m,):
        raise ValueError(f"ray_index must have shape ({m},), got {tuple(ray_index.shape)}")
    if m == 0:
        return
    if bool((ray_index[1:] < ray_index[:-1]).any()):
        raise ValueError("ray_index must be sorted (non-decreasing): samples grouped by ray, in ray order")
    if int(ray_index[0]) < 0 or int(ray_index[-1]) >= n_rays:
        raise ValueError(f"ray_index values must lie in [0, {n_rays})")


def composite_packed(
    sigma: torch.Tensor,
    deltas: torch.Tensor,
    values: torch.Tensor,
    ray_index: torch.Tensor,
    n_rays: int,
    background: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Composite packed (ragged) samples; same quadrature and numerics as :func:`composite`.

    Args:
        sigma, deltas: [M] per-sample density and interval length.
        values: [M, C] per-sample values.
        ray_index: [M] int64, sorted, the ray of each sample (rays may have no samples).
        n_rays: number of rays.
        background: None, [C] or [n_rays, C].

    Returns:
        dict with ``weights`` [M], ``transmittance`` [M], ``acc`` [n_rays], ``out`` [n_rays, C].
        Rays without samples get ``acc == 0`` and ``out == background``.

    The per-ray exclusive cumulative optical depth is a global float64 cumulative sum minus the
    value at each ray's first sample; its rounding error is about 1e-16 times the running total
    of ``tau`` over ALL preceding rays (each sample contributes at most :data:`TAU_MAX`), far
    below float32 resolution for realistic batches.
    """
    m = sigma.shape[0]
    if sigma.shape != (m,) or deltas.shape != (m,):
        raise ValueError(
            f"sigma and deltas must both have shape ({m},), got {tuple(sigma.shape)}, {tuple(deltas.shape)}"
        )
    if values.ndim != 2 or values.shape[0] != m:
        raise ValueError(f"values must have shape ({m}, C), got {tuple(values.shape)}")
    _check_packed(ray_index, m, n_rays)
    wdtype = _out_dtype(sigma, deltas)
    vdtype = _out_dtype(sigma, deltas, values)
    tau = _optical_depth(sigma, deltas)
    alpha = -torch.expm1(-tau)
    cum = torch.cumsum(tau, dim=0)
    excl_global = torch.cat([cum.new_zeros(1), cum])[:-1]
    first = torch.searchsorted(ray_index, ray_index)  # index of each sample's ray's first sample
    excl = excl_global - excl_global[first]
    trans = torch.exp(-excl)
    weights = trans * alpha
    acc = torch.zeros(n_rays, dtype=torch.float64, device=sigma.device).index_add(0, ray_index, weights)
    out = torch.zeros(n_rays, values.shape[1], dtype=torch.float64, device=sigma.device).index_add(
        0, ray_index, weights.unsqueeze(-1) * values.to(torch.float64)
    )
    return _result(weights, trans, acc, out, background, wdtype, vdtype)


def expected_depth_packed(
    weights: torch.Tensor,
    t_mid: torch.Tensor,
    ray_index: torch.Tensor,
    n_rays: int,
    acc: torch.Tensor | None = None,
    normalize: bool = False,
    eps: float = 1e-10,
) -> torch.Tensor:
    """:func:`expected_depth` for packed samples: [M] weights and ``t_mid``, result [n_rays]."""
    depth = torch.zeros(n_rays, dtype=weights.dtype, device=weights.device).index_add(0, ray_index, weights * t_mid)
    if not normalize:
        return depth
    if acc is None:
        acc = torch.zeros(n_rays, dtype=weights.dtype, device=weights.device).index_add(0, ray_index, weights)
    ok = acc > eps
    return torch.where(ok, depth / torch.where(ok, acc, torch.ones_like(acc)), torch.zeros_like(depth))


def _result(weights, trans, acc, out, background, wdtype, vdtype) -> dict[str, torch.Tensor]:
    """Add the background behind the remaining transmittance; cast back to the input dtypes."""
    if background is not None:
        out = out + (1.0 - acc).unsqueeze(-1) * background.to(torch.float64)
    return {
        "weights": weights.to(wdtype),
        "transmittance": trans.to(wdtype),
        "acc": acc.to(wdtype),
        "out": out.to(vdtype),
    }
