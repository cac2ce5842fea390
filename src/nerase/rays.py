"""Rays against oriented boxes: ray/box intersection and NeRaser's box skipping.

Rays are ``x(t) = origin + t * dir`` with ``dir`` a unit vector (see :mod:`nerase.camera` for the
camera conventions and the two depth conventions, ray distance ``t`` and z-depth). All geometry is
computed in float64; results are float32 unless another ``dtype`` is asked for.

Oriented boxes are given as ``(center [3], axes [3, 3], half_extents [3])`` where the ROWS of
``axes`` are the box's orthonormal unit axes in world coordinates; a world point ``x`` is inside
when ``|axes @ (x - center)| <= half_extents`` component-wise (the box is closed). :class:`Box`
is a named tuple of that layout; plain tuples work everywhere too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

#: A direction component (in the box frame, of a unit direction) at or below this magnitude
#: counts as parallel to the slab's faces. Larger components are divided by: the resulting
#: slab distances may be huge but stay finite.
PARALLEL_EPS = 1e-12

#: Largest tolerated deviation of ``axes @ axes.T`` from the identity.
AXES_TOL = 1e-5


class Box(NamedTuple):
    """An oriented box: ``center`` [3], ``axes`` [3, 3] (rows = unit axes in world), ``half_extents`` [3]."""

    center: np.ndarray
    axes: np.ndarray
    half_extents: np.ndarray

    @classmethod
    def from_bounds(cls, lo: Sequence[float], hi: Sequence[float]) -> Box:
        """The axis-aligned box ``[lo, hi]`` as a :class:`Box`."""
        lo64 = np.asarray(lo, dtype=np.float64)
        hi64 = np.asarray(hi, dtype=np.float64)
        return cls((lo64 + hi64) / 2.0, np.eye(3), (hi64 - lo64) / 2.0)

    @classmethod
    def from_dict(cls, d: dict) -> Box:
        """A box from ``{"center", "axes", "half_extents"}`` (``box.json``, checkpoints)."""
        return cls(*(np.asarray(d[k], dtype=np.float64) for k in ("center", "axes", "half_extents")))

    def as_dict(self) -> dict:
        """``{"center", "axes", "half_extents"}`` as plain lists (JSON)."""
        return {k: np.asarray(v, dtype=np.float64).tolist() for k, v in zip(("center", "axes", "half_extents"), self, strict=True)}


# --------------------------------------------------------------------------------------------
# ray / oriented box intersection
# --------------------------------------------------------------------------------------------


def _box_arrays(center, axes, half_extents) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c = np.asarray(center, dtype=np.float64).reshape(3)
    a = np.asarray(axes, dtype=np.float64).reshape(3, 3)
    h = np.asarray(half_extents, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(a)) and np.all(np.isfinite(h))):
        raise ValueError("box center, axes and half_extents must be finite")
    if np.any(h < 0):
        raise ValueError(f"box half_extents must be >= 0, got {h.tolist()}")
    if np.abs(a @ a.T - np.eye(3)).max() > AXES_TOL:
        raise ValueError("box axes must be orthonormal rows (unit axes of the box in world coordinates)")
    return c, a, h


def _slabs(o_local: np.ndarray, d_local: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line parameters ``(t_enter, t_exit)`` for rays already expressed in the box frame (float64).

    Components with ``|d| <= PARALLEL_EPS`` are parallel to that slab: inside it (closed) the
    slab does not constrain the ray (``-inf, +inf``), outside it the ray misses (``+inf, -inf``).
    No 0/0 or 0*inf is ever evaluated.
    """
    parallel = np.abs(d_local) <= PARALLEL_EPS
    safe_d = np.where(parallel, 1.0, d_local)
    t1 = (-h - o_local) / safe_d
    t2 = (h - o_local) / safe_d
    lo = np.minimum(t1, t2)
    hi = np.maximum(t1, t2)
    inside = np.abs(o_local) <= h
    lo = np.where(parallel, np.where(inside, -np.inf, np.inf), lo)
    hi = np.where(parallel, np.where(inside, np.inf, -np.inf), hi)
    return lo.max(axis=-1), hi.min(axis=-1)


def _box_line_params(origins, dirs, center, axes, half_extents) -> tuple[np.ndarray, np.ndarray]:
    c, a, h = _box_arrays(center, axes, half_extents)
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    # subtract the centre BEFORE rotating so that large world coordinates keep their precision
    o_local = (o - c) @ a.T
    d_local = d @ a.T
    return _slabs(o_local, d_local, h)


def ray_box_intersect(
    origins: np.ndarray,
    dirs: np.ndarray,
    center: np.ndarray,
    axes: np.ndarray,
    half_extents: np.ndarray,
    dtype: np.dtype | type = np.float32,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersect rays with a closed oriented box (slab method in the box frame, float64 inside).

    Args:
        origins, dirs: [N, 3] rays; ``dirs`` should be unit vectors so that the returned
            parameters are distances (any non-zero direction works, ``t`` is then in units of
            ``|dir|``).
        center, axes, half_extents: the box (see the module docstring).
        dtype: dtype of the returned distances.

    Returns:
        ``(t_enter [N], t_exit [N], hit [N] bool)``. ``hit`` is True when the RAY (``t >= 0``)
        meets the box, touching an edge or corner included (then ``t_enter == t_exit``). For
        hits, ``t_enter``/``t_exit`` are the line parameters of the first and second
        intersection; a ray starting inside the box has ``t_enter < 0 < t_exit``. For misses
        (including boxes entirely behind the origin) both are ``+inf``; no NaN is ever returned.
    """
    t_enter, t_exit = _box_line_params(origins, dirs, center, axes, half_extents)
    hit = (t_enter <= t_exit) & (t_exit >= 0.0)
    t_enter = np.where(hit, t_enter, np.inf)
    t_exit = np.where(hit, t_exit, np.inf)
    return t_enter.astype(dtype), t_exit.astype(dtype), hit


# --------------------------------------------------------------------------------------------
# NeRaser skip rendering
# --------------------------------------------------------------------------------------------

_SKIP_RULE = """
    Rule, per ray and box, on the ray segment ``[near, far]``: the box is skipped when it
    overlaps the segment with positive length, i.e. ``max(near, t_enter) < t_exit`` and
    ``t_enter < far`` (with ``near < far``); that covers a box ahead of ``near`` as well as
    ``near`` (or the camera) lying inside the box. The near bound then moves to the box's exit
    distance ``t_exit`` (its "second intersection"), clipped to ``far``. Everything in front of
    the box on that ray is dropped too, as in NeRaser. Rays that miss, boxes behind the camera
    or behind ``near``, boxes starting at or beyond ``far`` and rays that only touch an edge or
    corner leave ``near`` unchanged.

    Several boxes: the rule is applied until nothing changes, since leaving one box can put
    ``near`` inside, or in front of, another. Because every box that lies (partly) beyond the
    current ``near`` and before ``far`` is skipped, that fixed point is order independent and
    equals ``near' = max(near, max_b t_exit_b)`` over the boxes overlapping the ORIGINAL
    segment, clipped to ``far``; this closed form is what is computed (one pass, no loop).
"""


def _as_ray_vector(x, n: int, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    arr = arr.reshape(-1)
    if arr.shape[0] != n:
        raise ValueError(f"{name} must be a scalar or have one value per ray ({n}), got {arr.shape[0]}")
    return arr


def skip_box_near(
    near,
    far,
    origins: np.ndarray,
    dirs: np.ndarray,
    boxes: Sequence[tuple],
    dtype: np.dtype | type = np.float32,
) -> np.ndarray:
    """Move each ray's near bound past the boxes it crosses (NeRaser skip rendering), numpy version.

    Args:
        near, far: scalars or [N] ray-distance bounds.
        origins, dirs: [N, 3] rays with unit directions.
        boxes: list of ``(center, axes, half_extents)`` (or :class:`Box`).
        dtype: dtype of the result.

    Returns:
        the new near bounds [N].
    """
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    n = o.shape[0]
    near64 = _as_ray_vector(near, n, "near")
    far64 = _as_ray_vector(far, n, "far")
    target = np.full(n, -np.inf)
    for box in boxes:
        t_enter, t_exit = _box_line_params(o, dirs, *box)
        overlaps = (t_enter <= t_exit) & (np.maximum(near64, t_enter) < t_exit) & (t_enter < far64)
        target = np.where(overlaps, np.maximum(target, t_exit), target)
    moved = (target > -np.inf) & (near64 < far64)
    new_near = np.where(moved, np.minimum(np.maximum(near64, target), far64), near64)
    return new_near.astype(dtype)


if skip_box_near.__doc__:  # absent under python -OO
    skip_box_near.__doc__ += _SKIP_RULE
