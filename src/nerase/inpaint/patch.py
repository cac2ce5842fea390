"""Patch-based image completion with a depth term: texture copied from the right surfaces.

Wexler, Shechtman and Irani's completion (2007), its nearest-neighbour fields found by PatchMatch
(Barnes et al. 2009), coarse to fine:

* every patch (``PATCH`` x ``PATCH`` pixels) that overlaps the hole looks for the most similar patch
  lying wholly outside it: the sum over the patch of the squared colour difference plus, where a
  depth guide is given, ``depth_weight`` times the squared difference of log depth (a hole pixel
  at the hedge's depth takes hedge patches, one on the bench's plane bench patches: the hole's
  depth comes from the skip render and the plane, the photo's from the capture's depth);
* PatchMatch finds those neighbours: a random start (or the coarser level's, doubled), then
  ``passes`` sweeps of propagation from the left and upper neighbours (right and lower on
  alternate sweeps) and a random search around the best match at halving radii;
* each hole pixel becomes the mean of what the patches covering it propose, weighted by how well
  each patch matches (``exp(-d / (2 sigma^2))`` with sigma the 75th percentile of the distances);
  this, repeated ``iterations`` times per level, makes the patches of the filled hole coherent;
* the pyramid halves the image until the hole is a few patches wide; the coarsest level starts
  from a smooth fill (OpenCV Telea).

The kernels are numba (``parallel=True``, deterministic: each pixel's random search has its own
seeded stream). :func:`patch_inpaint` fills one frame; the ``patch`` method of
:func:`~nerase.inpaint.backends.inpaint` calls it without depth.
"""

from __future__ import annotations

import cv2
import numba as nb
import numpy as np

#: Patch side (pixels, odd).
PATCH = 7
#: Coarsest level: the hole's bounding box at most this many patches across.
COARSE_PATCHES = 4
#: PatchMatch sweeps and completion iterations per level.
PASSES, ITERATIONS = 4, 4
#: The fewest source patch centres a ``source`` restriction may leave at a level.
MIN_SOURCES = 64
#: Weight of the squared log-depth difference against the squared colour difference (colours in
#: [0, 1]; 10 makes a 10 % depth difference cost like a colour difference of 0.03 per channel).
#: 0 (colour alone) by default: weights 1 and 10 filled the tuned forward-facing sims' erased
#: frames 0.6-2.6 dB worse in masked PSNR (docs/results/fill/ff_fill_sweep.json, docs/method.md#fill);
#: the config's ``removal.inpaint.depth_weight`` sets it.
DEPTH_WEIGHT = 0.0


@nb.njit(cache=True)
def _dist(img, dep, use_depth, w_depth, ty, tx, sy, sx, half, best):
    """Patch distance between the target patch at (ty, tx) and the source one at (sy, sx); stops
    early above ``best``."""
    h, w = img.shape[0], img.shape[1]
    d = 0.0
    n = 0
    for dy in range(-half, half + 1):
        y1, y2 = ty + dy, sy + dy
        if y1 < 0 or y1 >= h:
            continue
        for dx in range(-half, half + 1):
            x1, x2 = tx + dx, sx + dx
            if x1 < 0 or x1 >= w or y2 < 0 or y2 >= h or x2 < 0 or x2 >= w:
                continue
            for c in range(3):
                e = img[y1, x1, c] - img[y2, x2, c]
                d += e * e
            if use_depth:
                e = dep[y1, x1] - dep[y2, x2]
                d += w_depth * e * e
            n += 1
        if best < 1e29 and d > best:  # the partial sum is already past the best (final >= partial)
            return 1e30
    return d / max(n, 1) * (2 * half + 1) ** 2


@nb.njit(cache=True)
def _valid_source(ok, sy, sx):
    return 0 <= sy < ok.shape[0] and 0 <= sx < ok.shape[1] and ok[sy, sx]


@nb.njit(parallel=True, cache=True)
def _patchmatch(img, dep, use_depth, w_depth, targets, ok, nnf, cost, half, passes, seed):
    """Improve the nearest-neighbour field ``nnf`` (per target pixel its source centre) of the
    ``targets`` (N, 2) pixels in place; ``ok``: valid source centres (patch wholly outside the hole)."""
    n = targets.shape[0]
    h, w = img.shape[0], img.shape[1]
    for k in nb.prange(n):
        ty, tx = targets[k, 0], targets[k, 1]
        cost[k] = _dist(img, dep, use_depth, w_depth, ty, tx, nnf[k, 0], nnf[k, 1], half, 1e30)
    index = -np.ones((h, w), np.int64)
    for k in range(n):
        index[targets[k, 0], targets[k, 1]] = k
    for p in range(passes):
        step = 1 if p % 2 == 0 else -1
        order = np.arange(n) if step == 1 else np.arange(n)[::-1].copy()
        # propagation, in scan order (sequential: a pixel takes its neighbours' improved matches)
        for kk in range(n):
            k = order[kk]
            ty, tx = targets[k, 0], targets[k, 1]
            for dy, dx in ((-step, 0), (0, -step)):
                j = index[ty + dy, tx + dx] if 0 <= ty + dy < h and 0 <= tx + dx < w else -1
                if j < 0:
                    continue
                sy, sx = nnf[j, 0] - dy, nnf[j, 1] - dx
                if _valid_source(ok, sy, sx):
                    d = _dist(img, dep, use_depth, w_depth, ty, tx, sy, sx, half, cost[k])
                    if d < cost[k]:
                        cost[k], nnf[k, 0], nnf[k, 1] = d, sy, sx
        # random search around the best match, at halving radii (parallel: independent pixels)
        for k in nb.prange(n):
            np.random.seed(seed + 7919 * p + k)
            ty, tx = targets[k, 0], targets[k, 1]
            r = max(h, w)
            while r >= 1:
                sy = nnf[k, 0] + np.random.randint(-r, r + 1)
                sx = nnf[k, 1] + np.random.randint(-r, r + 1)
                if _valid_source(ok, sy, sx):
                    d = _dist(img, dep, use_depth, w_depth, ty, tx, sy, sx, half, cost[k])
                    if d < cost[k]:
                        cost[k], nnf[k, 0], nnf[k, 1] = d, sy, sx
                r //= 2


@nb.njit(cache=True)
def _vote(img, hole, targets, nnf, cost, half, sigma2):
    """Each hole pixel the weighted mean of the colours the patches covering it propose."""
    h, w = img.shape[0], img.shape[1]
    acc = np.zeros((h, w, 3))
    wsum = np.zeros((h, w))
    for k in range(targets.shape[0]):
        ty, tx = targets[k, 0], targets[k, 1]
        sy, sx = nnf[k, 0], nnf[k, 1]
        wt = np.exp(-cost[k] / (2.0 * sigma2))
        for dy in range(-half, half + 1):
            y, ys = ty + dy, sy + dy
            if y < 0 or y >= h:
                continue
            for dx in range(-half, half + 1):
                x, xs = tx + dx, sx + dx
                if x < 0 or x >= w or not hole[y, x] or ys < 0 or ys >= h or xs < 0 or xs >= w:
                    continue
                for c in range(3):
                    acc[y, x, c] += wt * img[ys, xs, c]
                wsum[y, x] += wt
    out = img.copy()
    for y in range(h):
        for x in range(w):
            if hole[y, x] and wsum[y, x] > 0:
                for c in range(3):
                    out[y, x, c] = acc[y, x, c] / wsum[y, x]
    return out


def _level(img: np.ndarray, hole: np.ndarray, dep: np.ndarray | None, nnf_prev: np.ndarray | None,
           prev_targets: np.ndarray | None, depth_weight: float, passes: int, iterations: int,
           seed: int, source: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    half = PATCH // 2
    h, w = hole.shape
    kernel = np.ones((PATCH, PATCH), np.uint8)
    near_hole = cv2.dilate(hole.astype(np.uint8), kernel) > 0  # patches that overlap the hole
    ok = ~near_hole  # source centres: the whole patch outside the hole, and inside the image
    ok[:half], ok[h - half:], ok[:, :half], ok[:, w - half:] = False, False, False, False
    if not ok.any():  # a tiny image: any pixel outside the hole
        ok = ~hole
    if source is not None and int((ok & source).sum()) >= MIN_SOURCES:  # else: too few to copy from
        ok = ok & source
    targets = np.argwhere(near_hole).astype(np.int64)
    src = np.argwhere(ok).astype(np.int64)
    rng = np.random.default_rng(seed)
    nnf = src[rng.integers(0, len(src), len(targets))].copy()
    if nnf_prev is not None and prev_targets is not None and len(prev_targets):
        # the coarser level's matches, doubled, where they are still valid sources
        look = {(int(y), int(x)): k for k, (y, x) in enumerate(prev_targets)}
        for k, (y, x) in enumerate(targets):
            j = look.get((int(y) // 2, int(x) // 2))
            if j is not None:
                cand = nnf_prev[j] * 2 + np.array([y % 2, x % 2])
                if 0 <= cand[0] < h and 0 <= cand[1] < w and ok[cand[0], cand[1]]:
                    nnf[k] = cand
    use = dep is not None
    d = dep.astype(np.float64) if use else np.zeros((1, 1))
    cost = np.zeros(len(targets))
    out = img.astype(np.float64)
    for it in range(iterations):
        _patchmatch(out, d, use, depth_weight, targets, ok, nnf, cost, half, passes, seed + 104729 * it)
        sigma2 = max(float(np.percentile(cost, 75)), 1e-8) if len(cost) else 1.0
        out = _vote(out, hole, targets, nnf, cost, half, sigma2)
    return out, nnf, targets


def patch_inpaint(image: np.ndarray, hole: np.ndarray, depth: np.ndarray | None = None,
                  depth_weight: float = DEPTH_WEIGHT, passes: int = PASSES, iterations: int = ITERATIONS,
                  seed: int = 0, source: np.ndarray | None = None) -> np.ndarray:
    """``image`` (HxWx3 float in [0, 1]) with ``hole`` (HxW bool) completed from patches of the
    rest of the image (module docstring); ``depth`` (HxW, > 0 where known, the hole's included) adds
    the log-depth term; ``source`` (HxW bool) restricts the patches to those centred on it (at a
    level where fewer than :data:`MIN_SOURCES` centres are left, the restriction is dropped there).
    Returns float32, equal to ``image`` outside the hole."""
    img = np.asarray(image, np.float32)
    hole = np.asarray(hole, bool)
    if not hole.any():
        return img.copy()
    dep = None
    if depth is not None and depth_weight > 0:  # weight 0: colour alone, the depth unread
        z = np.asarray(depth, np.float64)
        good = z > 0
        dep = np.where(good, np.log(np.where(good, z, 1.0)), 0.0)
        if good.any():
            dep[~good] = float(np.median(dep[good]))
    # the pyramid: halve until the hole's box is a few patches across
    rows, cols = np.nonzero(hole.any(axis=1))[0], np.nonzero(hole.any(axis=0))[0]
    extent = max(rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1)
    levels = 0
    while extent >> levels > COARSE_PATCHES * PATCH and min(img.shape[:2]) >> (levels + 1) >= 3 * PATCH:
        levels += 1
    src = None if source is None else np.asarray(source, bool)
    pyr = [(img, hole, dep, src)]
    for _ in range(levels):
        im, ho, de, so = pyr[-1]
        h2, w2 = im.shape[0] // 2, im.shape[1] // 2
        im2 = cv2.resize(im, (w2, h2), interpolation=cv2.INTER_AREA)
        ho2 = cv2.resize(ho.astype(np.float32), (w2, h2), interpolation=cv2.INTER_AREA) > 0
        de2 = cv2.resize(de.astype(np.float32), (w2, h2), interpolation=cv2.INTER_AREA) if de is not None else None
        so2 = cv2.resize(so.astype(np.float32), (w2, h2), interpolation=cv2.INTER_AREA) > 0.5 if so is not None else None
        pyr.append((im2, ho2, de2, so2))
    im, ho, de, _ = pyr[-1]
    u8 = (np.clip(im, 0, 1) * 255).round().astype(np.uint8)
    cur = cv2.inpaint(u8, ho.astype(np.uint8), 3, cv2.INPAINT_TELEA).astype(np.float64) / 255.0
    nnf = targets = None
    for lvl in range(levels, -1, -1):
        im, ho, de, so = pyr[lvl]
        if lvl != levels:  # the coarser result, upsampled, starts the hole
            up = cv2.resize(cur.astype(np.float32), (im.shape[1], im.shape[0]), interpolation=cv2.INTER_LINEAR)
            cur = np.where(ho[..., None], up, im).astype(np.float64)
        else:
            cur = np.where(ho[..., None], cur, im).astype(np.float64)
        cur, nnf, targets = _level(cur, ho, de, nnf, targets, depth_weight, passes, ITERATIONS if lvl else iterations,
                                   seed + lvl, so)
    return np.where(hole[..., None], np.clip(cur, 0.0, 1.0), img).astype(np.float32)
