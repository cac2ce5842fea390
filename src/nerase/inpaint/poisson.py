"""Poisson image editing (Perez et al. 2003): a region of one image replaced by another's
gradients, matched to the first at the region's edge.

Inside the region the result keeps the source's gradients (its texture) while its boundary values
come from the target, so a patch painted under one frame's lighting meets another frame's own
colours without a seam. :func:`poisson_blend` solves that sparse system directly (one
factorisation for the three channels), which, unlike ``cv2.seamlessClone``, works for regions that
touch the image border (the border pixels get a zero-gradient condition). The never-seen area's
carry (:mod:`nerase.inpaint.carry`) and the carry by depth (:mod:`nerase.inpaint.depth_carry`)
blend with it.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def poisson_blend(target: np.ndarray, source: np.ndarray, region: np.ndarray) -> np.ndarray:
    """``target`` with ``region`` replaced by ``source``'s gradients, matched to ``target`` at the edge.

    Solves ``laplacian(f) = laplacian(source)`` inside ``region`` with ``f = target`` on the pixels
    around it; at the image border a missing neighbour is dropped (Neumann condition). Float images
    in [0, 1]; the result is clipped to [0, 1].
    """
    tgt = np.asarray(target, np.float64)
    src = np.asarray(source, np.float64)
    reg = np.asarray(region, bool)
    if tgt.shape != src.shape or reg.shape != tgt.shape[:2]:
        raise ValueError(f"poisson_blend: shapes differ: target {tgt.shape}, source {src.shape}, region {reg.shape}")
    out = tgt.copy()
    if not reg.any():
        return out.astype(np.float32)
    h, w = reg.shape
    vs, us = np.nonzero(reg)
    idx = -np.ones((h, w), np.int64)
    idx[vs, us] = np.arange(len(vs))
    n = len(vs)
    chans = tgt.shape[2] if tgt.ndim == 3 else 1
    tgt3 = tgt.reshape(h, w, chans)
    src3 = src.reshape(h, w, chans)
    rows, cols, vals = [], [], []
    b = np.zeros((n, chans))
    diag = np.zeros(n)
    for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        nv, nu = vs + dv, us + du
        inside = (nv >= 0) & (nv < h) & (nu >= 0) & (nu < w)
        k = np.flatnonzero(inside)
        diag[k] += 1.0
        b[k] += src3[vs[k], us[k]] - src3[nv[k], nu[k]]  # the guidance field
        j = idx[nv[k], nu[k]]
        unknown = j >= 0
        rows.append(k[unknown])
        cols.append(j[unknown])
        vals.append(-np.ones(int(unknown.sum())))
        known = k[~unknown]
        b[known] += tgt3[nv[known], nu[known]]
    if not np.any(diag > 0):
        return out.astype(np.float32)
    a = sp.csc_matrix(
        (np.concatenate([diag, *vals]), (np.concatenate([np.arange(n), *rows]), np.concatenate([np.arange(n), *cols]))),
        shape=(n, n),
    )
    # a region that touches no known pixel (the whole image) has no boundary values: anchor its mean
    if not _has_boundary(reg):
        return src.astype(np.float32)
    solve = spla.factorized(a)
    x = np.stack([solve(b[:, c]) for c in range(chans)], axis=1)
    res = out.reshape(h, w, chans)
    res[vs, us] = x
    return np.clip(res.reshape(tgt.shape), 0.0, 1.0).astype(np.float32)


def _has_boundary(region: np.ndarray) -> bool:
    return bool((cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0).sum() > region.sum())
