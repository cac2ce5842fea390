"""Torch versions of :mod:`nerase.rays`' ray/box intersection and box skipping: the same semantics,
on the rays' device (float64 geometry), for the torch field's CUDA path."""

from __future__ import annotations

import torch

from nerase.rays import _SKIP_RULE, PARALLEL_EPS, _box_arrays


def _box_tensors(box, device, dtype):
    c, a, h = _box_arrays(*(x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else x for x in box))
    return (torch.as_tensor(v, dtype=dtype, device=device) for v in (c, a, h))


def ray_box_intersect_torch(origins, dirs, center, axes, half_extents):
    """Torch version of :func:`nerase.rays.ray_box_intersect` (same semantics, float64 result on the rays' device)."""
    dev = origins.device
    c, a, h = _box_tensors((center, axes, half_extents), dev, torch.float64)
    t_enter, t_exit = _slabs_torch(origins.reshape(-1, 3).double(), dirs.reshape(-1, 3).double(), c, a, h)
    hit = (t_enter <= t_exit) & (t_exit >= 0.0)
    inf = torch.full_like(t_enter, float("inf"))
    return torch.where(hit, t_enter, inf), torch.where(hit, t_exit, inf), hit


def _slabs_torch(o, d, c, a, h):
    o_local = (o - c) @ a.T
    d_local = d @ a.T
    parallel = d_local.abs() <= PARALLEL_EPS
    safe_d = torch.where(parallel, torch.ones_like(d_local), d_local)
    t1 = (-h - o_local) / safe_d
    t2 = (h - o_local) / safe_d
    lo = torch.minimum(t1, t2)
    hi = torch.maximum(t1, t2)
    inside = o_local.abs() <= h
    inf = torch.full_like(lo, float("inf"))
    lo = torch.where(parallel, torch.where(inside, -inf, inf), lo)
    hi = torch.where(parallel, torch.where(inside, inf, -inf), hi)
    return lo.amax(dim=-1), hi.amin(dim=-1)


def skip_box_near_torch(near, far, origins, dirs, boxes):
    """Torch version of :func:`nerase.rays.skip_box_near` with identical semantics, on the rays' device.

    ``near``/``far`` are Python floats or tensors (scalar or [N]); ``origins``/``dirs`` are [N, 3]
    tensors; boxes may hold numpy arrays or tensors. Geometry runs in float64 on the rays' device;
    the result has ``near``'s dtype when ``near`` is a floating tensor, else the rays' dtype.
    No gradient flows through the result (bounds are not differentiable).
    """
    with torch.no_grad():
        dev = origins.device
        o = origins.reshape(-1, 3).double()
        d = dirs.reshape(-1, 3).double()
        n = o.shape[0]
        out_dtype = near.dtype if isinstance(near, torch.Tensor) and near.is_floating_point() else origins.dtype
        near64 = torch.as_tensor(near, dtype=torch.float64, device=dev).reshape(-1).expand(n)
        far64 = torch.as_tensor(far, dtype=torch.float64, device=dev).reshape(-1).expand(n)
        target = torch.full((n,), -float("inf"), dtype=torch.float64, device=dev)
        for box in boxes:
            c, a, h = _box_tensors(box, dev, torch.float64)
            t_enter, t_exit = _slabs_torch(o, d, c, a, h)
            overlaps = (t_enter <= t_exit) & (torch.maximum(near64, t_enter) < t_exit) & (t_enter < far64)
            target = torch.where(overlaps, torch.maximum(target, t_exit), target)
        moved = (target > -float("inf")) & (near64 < far64)
        new_near = torch.where(moved, torch.minimum(torch.maximum(near64, target), far64), near64)
        return new_near.to(out_dtype)


if skip_box_near_torch.__doc__:
    skip_box_near_torch.__doc__ += _SKIP_RULE
