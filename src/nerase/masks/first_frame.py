"""One image, one prompt, one object mask: depth region growing, support-plane removal, GrabCut.

With depth (z-depth in any unit, with the frame's ``K`` and ``c2w``):

1. holes in the depth map up to :data:`FILL_PX` pixels wide are filled with the nearest valid depth
   (edge holes of phone depth, the dot pattern of structured-light sensors);
2. **region growing**: pixels are linked to their 4-neighbours when both have depth and their depths
   differ by less than :data:`REL_JUMP` of the depth (a depth discontinuity cuts the link); the
   region connected to the click is the object *plus whatever it stands on*;
3. **support plane**: a plane is fitted to that region's 3D points by RANSAC, among the planes
   that have the camera and the clicked point on the same side, with the click clearly off the
   plane. For a convex object every one of its own faces has the camera on the other side from
   the rest of the object, so the winner is the surface the object stands on (or leans against).
   Pixels within ``tau`` of the plane (``tau`` from the plane's fit residual) or behind it are
   dropped and the region is grown again from the click: now it stops at the object's foot;
4. **GrabCut** (``cv2.grabCut``) refines the region in a colour model: the region's interior is
   sure foreground, a band of :data:`BAND_PX` pixels on both sides of its outline and the pixels
   near the plane at its foot are "probable", everything further out is sure background. Depth is
   trusted where it is clear and colour decides where it is not (edges, holes, the contact line).

Without depth (or no depth near the click: dark, shiny, see-through objects): GrabCut from
rectangles around the clicks that grow where the result touches their sides; of the candidates,
the one whose colours differ most from a ring around it (:func:`ring_contrast`) wins. A box prompt
is GrabCut's rectangle itself (and, with depth, bounds the depth region).

Last, :func:`add_soft_edge` adds the outline pixels whose colour is a blend of the object's and
the background's (motion blur, anti-aliasing): removal must cover the object's soft edge.

An optional :class:`~nerase.masks.onnx_segmenter.OnnxSegmenter` replaces GrabCut: it is given the
region found so far as its prior mask, and its foreground, kept where it is connected to the
clicks, is the result.

All functions take the scene conventions (:mod:`nerase.scene`): OpenCV camera axes, the centre of
the top-left pixel at (0, 0), z-depth with 0 = unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from nerase.masks.prompt import Prompt, check_first_mask
from nerase.morphology import dilate, erode

#: Depth holes up to this many pixels from a valid depth are filled with the nearest valid depth.
FILL_PX = 2
#: Neighbouring pixels belong to one surface when their depths differ by less than this fraction.
REL_JUMP = 0.05
#: RANSAC inlier distance of the support plane, as a fraction of the clicked point's depth.
PLANE_REL = 0.01
#: The plane removal distance is at least this fraction of the depth (and 4 robust sigmas).
PLANE_MIN_REL = 0.0015
#: RANSAC hypotheses and the most points they are scored on.
RANSAC_ITERS = 300
RANSAC_POINTS = 4000
#: Width (pixels) of the "probable" band on each side of a depth region's outline.
BAND_PX = 2
#: GrabCut iterations.
GRABCUT_ITERS = 4
#: Without depth: the first rectangle's half size (fraction of the image's smaller side) and growth.
RECT_START = 0.08
RECT_GROWTH = 1.4
RECT_ROUNDS = 10
#: Without depth, candidates covering more of the image than this are not taken for the object.
RECT_MAX_SHARE = 0.6
#: Without depth, the rectangle search runs on a copy at most this many pixels wide or high.
SEARCH_SIZE = 320
#: Soft edge: rings of outline pixels examined and the least object share of their colour.
SOFT_RINGS = 2
SOFT_ALPHA = 0.3
#: Radius (pixels, at least) of the sure-foreground / sure-background disk at each click.
CLICK_RADIUS = 2


# --------------------------------------------------------------------------------------------
# depth geometry
# --------------------------------------------------------------------------------------------


def fill_depth(depth: np.ndarray, max_px: float = FILL_PX) -> np.ndarray:
    """Fill holes (depth <= 0 or not finite) within ``max_px`` pixels of valid depth with its nearest value."""
    d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    holes = d <= 0
    if not holes.any() or holes.all() or max_px <= 0:
        return d
    dist, (iy, ix) = ndimage.distance_transform_edt(holes, return_indices=True)
    out = d[iy, ix]
    out[dist > max_px] = 0.0
    return out


def backproject(depth: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """World points [H, W, 3] (float64) of every pixel's z-depth; NaN where there is no depth."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = depth.astype(np.float64)
    x = (u - K[0, 2]) / K[0, 0] * z
    y = (v - K[1, 2]) / K[1, 1] * z
    cam = np.stack([x, y, z], axis=-1)
    pts = cam @ np.asarray(c2w, np.float64)[:3, :3].T + np.asarray(c2w, np.float64)[:3, 3]
    pts[z <= 0] = np.nan
    return pts


def depth_components(depth: np.ndarray, candidate: np.ndarray, rel_jump: float = REL_JUMP) -> np.ndarray:
    """Label the 4-connected regions of ``candidate`` pixels that are continuous in depth.

    Two neighbours are linked when both are candidates with depth and
    ``|z1 - z2| < rel_jump * min(z1, z2)``. Returns int32 labels, 0 outside the candidates.
    """
    h, w = depth.shape
    z = depth.astype(np.float64)
    cand = candidate & (z > 0)
    idx = np.arange(h * w).reshape(h, w)

    def links(a, b, za, zb, ca, cb):
        ok = ca & cb & (np.abs(za - zb) < rel_jump * np.minimum(za, zb))
        return a[ok], b[ok]

    r1, c1 = links(idx[:, :-1], idx[:, 1:], z[:, :-1], z[:, 1:], cand[:, :-1], cand[:, 1:])
    r2, c2 = links(idx[:-1, :], idx[1:, :], z[:-1, :], z[1:, :], cand[:-1, :], cand[1:, :])
    rows = np.concatenate([r1, r2])
    cols = np.concatenate([c1, c2])
    graph = coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(h * w, h * w))
    _, lab = connected_components(graph, directed=False)
    lab = lab.reshape(h, w).astype(np.int32) + 1
    lab[~cand] = 0
    return lab


@dataclass
class Plane:
    """A plane ``normal . x + offset = 0`` with the camera on its positive side, and its removal distance."""

    normal: np.ndarray
    offset: float
    tau: float
    inliers: int

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        return points @ self.normal + self.offset


def _orient(normal: np.ndarray, offset: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    side = normal @ camera + offset
    flip = np.where(side < 0, -1.0, 1.0)
    return normal * flip[..., None], offset * flip


def _lsq_plane(points: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, float]:
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    n, d = _orient(n[None], np.array([-n @ c]), camera)
    return n[0], float(d[0])


def plane_tau(residuals: np.ndarray, depth_scale: float) -> float:
    """Removal distance from the inliers' residuals: 4 robust sigmas, at least :data:`PLANE_MIN_REL` of the depth."""
    sigma = 1.4826 * float(np.median(np.abs(residuals))) if residuals.size else 0.0
    return max(4.0 * sigma, PLANE_MIN_REL * depth_scale)


def _clicks_above(side: np.ndarray, above: float, behind: float, min_above: float) -> np.ndarray:
    """Per hypothesis (columns of ``side``, signed distances [M, H]): enough clicks above, few behind."""
    frac_above = (side > above).mean(axis=0)
    frac_behind = (side < -behind).mean(axis=0)
    return (frac_above >= min_above - 1e-9) & (frac_behind <= 0.05)


def fit_support_plane(
    points: np.ndarray,
    clicks: np.ndarray,
    camera: np.ndarray,
    depth_scale: float,
    min_above: float = 1.0,
    seed: int = 0,
) -> Plane | None:
    """RANSAC plane under the clicked points (see the module docstring for the rule).

    Args:
        points: [N, 3] world points of the region grown from the click (object and support).
        clicks: [M, 3] world points on the object: at least the fraction ``min_above`` of them
            must lie clearly (half the RANSAC distance) on the camera's side, and at most 5% of
            them behind the plane.
        camera: the camera centre.
        depth_scale: a typical depth (the clicks'), which sets the RANSAC inlier distance.
        min_above: see ``clicks`` (1.0 for clicks; less for a mask's points, whose foot touches
            the plane).

    Returns:
        the plane, or None when no plane with enough support (1/10 of the points, >= 30) exists.
    """
    pts = points[np.isfinite(points).all(axis=1)]
    if len(pts) < 30:
        return None
    rng = np.random.default_rng(seed)
    if len(pts) > RANSAC_POINTS:
        pts = pts[rng.choice(len(pts), RANSAC_POINTS, replace=False)]
    thr = PLANE_REL * depth_scale
    tri = pts[rng.integers(0, len(pts), (RANSAC_ITERS, 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-12
    n, tri = n[good] / norm[good, None], tri[good]
    d = -np.einsum("ij,ij->i", n, tri[:, 0])
    n, d = _orient(n, d, camera)
    allowed = _clicks_above(clicks @ n.T + d, 0.5 * thr, thr, min_above)
    if not allowed.any():
        return None
    n, d = n[allowed], d[allowed]
    score = (np.abs(pts @ n.T + d) < thr).sum(axis=0)
    best = int(np.argmax(score))
    if score[best] < max(30, len(pts) // 10):
        return None
    inl = pts[np.abs(pts @ n[best] + d[best]) < thr]
    normal, offset = _lsq_plane(inl, camera)
    res = inl @ normal + offset
    inl = inl[np.abs(res) < thr]
    normal, offset = _lsq_plane(inl, camera)
    res = inl @ normal + offset
    tau = plane_tau(res, depth_scale)
    if not _clicks_above((clicks @ normal + offset)[:, None], min(tau, 0.5 * thr), thr, min_above)[0]:
        return None
    return Plane(normal=normal, offset=offset, tau=tau, inliers=len(inl))


# --------------------------------------------------------------------------------------------
# GrabCut refinement
# --------------------------------------------------------------------------------------------


def trimap_from_region(region: np.ndarray, band_px: int = BAND_PX, unsure: np.ndarray | None = None) -> np.ndarray:
    """GrabCut mask (cv2.GC_*) from a region: interior sure FG, a band each side probable, outside sure BG.

    ``unsure`` marks extra pixels that are probable background (e.g. near the support plane at
    the object's foot) where they would otherwise be sure background.
    """
    tri = np.full(region.shape, cv2.GC_BGD, np.uint8)
    outer = dilate(region, band_px)
    tri[outer] = cv2.GC_PR_BGD
    if unsure is not None:
        tri[unsure & (tri == cv2.GC_BGD)] = cv2.GC_PR_BGD
    tri[region] = cv2.GC_PR_FGD
    tri[erode(region, band_px) & region] = cv2.GC_FGD
    return tri


def _crop(active: np.ndarray, margin_frac: float = 0.5, min_margin: int = 12) -> tuple[slice, slice]:
    vs, us = np.nonzero(active)
    h, w = active.shape
    v0, v1, u0, u1 = vs.min(), vs.max() + 1, us.min(), us.max() + 1
    mv = max(min_margin, int(margin_frac * (v1 - v0)))
    mu = max(min_margin, int(margin_frac * (u1 - u0)))
    return slice(max(0, v0 - mv), min(h, v1 + mv)), slice(max(0, u0 - mu), min(w, u1 + mu))


def grabcut(image: np.ndarray, trimap: np.ndarray, iters: int = GRABCUT_ITERS, frozen: bool = False) -> np.ndarray:
    """Run ``cv2.grabCut`` (mask initialisation) on a crop around the non-background part of ``trimap``.

    With ``frozen`` the colour models are learned once, the object's from the SURE foreground
    and the background's from the SURE background alone, and one graph cut with these fixed
    models labels the probable pixels (``cv2.GC_EVAL_FREEZE_MODEL``): the uncertain pixels teach
    neither model their colour, which keeps a mask handed on from frame to frame from creeping
    into a similar-looking background (or from giving up a face that turned into view).

    Returns the bool foreground. Falls back to the trimap's own foreground (sure + probable) when
    a colour model cannot be built (too few foreground or background pixels in the crop).
    """
    fg_init = (trimap == cv2.GC_FGD) | (trimap == cv2.GC_PR_FGD)
    active = trimap != cv2.GC_BGD
    unsure = (trimap == cv2.GC_PR_BGD) | (trimap == cv2.GC_PR_FGD)
    if not fg_init.any() or not unsure.any():
        return fg_init
    sv, su = _crop(active)
    sub = np.ascontiguousarray(trimap[sv, su])
    if frozen:
        fg_sample, bg_sample = sub == cv2.GC_FGD, sub == cv2.GC_BGD
    else:
        fg_sample = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
        bg_sample = ~fg_sample
    n_fg, n_bg = int(np.count_nonzero(fg_sample)), int(np.count_nonzero(bg_sample))
    if n_fg < 10 or n_bg < 10:
        if frozen:
            return grabcut(image, trimap, iters)
        return fg_init
    img = np.ascontiguousarray(image[sv, su, :3], dtype=np.uint8)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)
    if frozen:
        # learn the models from the sure pixels alone: a one-row image of them
        samples = np.ascontiguousarray(np.concatenate([img[fg_sample], img[bg_sample]])[None])
        learn = np.concatenate([np.full(n_fg, cv2.GC_FGD, np.uint8), np.full(n_bg, cv2.GC_BGD, np.uint8)])[None]
        cv2.grabCut(samples, np.ascontiguousarray(learn), None, bgd, fgd, 0, cv2.GC_INIT_WITH_MASK)
        cv2.grabCut(img, sub, None, bgd, fgd, 1, cv2.GC_EVAL_FREEZE_MODEL)
    else:
        cv2.grabCut(img, sub, None, bgd, fgd, iters, cv2.GC_INIT_WITH_MASK)
    out = np.zeros(trimap.shape, bool)
    out[sv, su] = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
    return out


def keep_connected(mask: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """The 8-connected components of ``mask`` that contain an ``anchors`` pixel."""
    if not anchors.any():
        return mask
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    keep = np.unique(lab[anchors & mask])
    keep = keep[keep > 0]
    return np.isin(lab, keep) if keep.size else np.zeros_like(mask)


def fill_small_holes(mask: np.ndarray, max_frac: float = 0.02) -> np.ndarray:
    """Fill enclosed holes smaller than ``max_frac`` of the mask's area."""
    holes = ndimage.binary_fill_holes(mask) & ~mask
    if not holes.any():
        return mask
    n, lab, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), connectivity=4)
    small = np.nonzero(stats[1:, cv2.CC_STAT_AREA] <= max_frac * mask.sum())[0] + 1
    return mask | np.isin(lab, small)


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


def click_disks(shape: tuple[int, int], points: np.ndarray, radius: int) -> np.ndarray:
    out = np.zeros(shape, np.uint8)
    for u, v in np.asarray(points, np.int64).reshape(-1, 2):
        cv2.circle(out, (int(u), int(v)), int(radius), 1, -1)
    return out > 0


# --------------------------------------------------------------------------------------------
# the depth region of a prompt
# --------------------------------------------------------------------------------------------


@dataclass
class DepthRegion:
    """What the depth tells about the prompted object in its frame."""

    region: np.ndarray  # bool: pixels continuous in depth with the click, off the support plane
    unsure: np.ndarray  # bool: pixels near the support plane next to the region (the object's foot)
    plane: Plane | None
    depth: np.ndarray  # the hole-filled depth


def _snap_to_depth(points: np.ndarray, valid: np.ndarray, radius: int = 6) -> np.ndarray:
    """Move each click to the nearest pixel with depth (within ``radius``); drop clicks with none near."""
    h, w = valid.shape
    out = []
    for u, v in points:
        if valid[v, u]:
            out.append((u, v))
            continue
        v0, v1, u0, u1 = max(0, v - radius), min(h, v + radius + 1), max(0, u - radius), min(w, u + radius + 1)
        vs, us = np.nonzero(valid[v0:v1, u0:u1])
        if len(vs):
            k = int(np.argmin((vs + v0 - v) ** 2 + (us + u0 - u) ** 2))
            out.append((int(us[k] + u0), int(vs[k] + v0)))
    return np.asarray(out, np.int64).reshape(-1, 2)


def depth_region(
    depth: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    clicks: np.ndarray,
    within: np.ndarray | None = None,
) -> DepthRegion | None:
    """Grow the clicked object's region in depth and cut it off its support plane.

    Args:
        depth: z-depth (0 = unknown).
        K, c2w: the frame's intrinsics and camera-to-world pose (any consistent world).
        clicks: [M, 2] (u, v) pixels on the object.
        within: optional bool mask the region must stay inside (a box prompt).

    Returns:
        the :class:`DepthRegion`, or None when no click has depth near it.
    """
    d = fill_depth(depth)
    valid = d > 0
    if within is not None:
        valid &= within
    clicks = _snap_to_depth(np.asarray(clicks, np.int64).reshape(-1, 2), valid)
    if len(clicks) == 0:
        return None
    pts = backproject(d, K, c2w)
    cu, cv_ = clicks[:, 0], clicks[:, 1]
    lab = depth_components(d, valid)
    grown = np.isin(lab, np.unique(lab[cv_, cu]))
    camera = np.asarray(c2w, np.float64)[:3, 3]
    plane = fit_support_plane(pts[grown], pts[cv_, cu], camera, float(np.median(d[cv_, cu])))
    if plane is None:
        return DepthRegion(region=grown, unsure=np.zeros_like(grown), plane=None, depth=d)
    sd = np.where(valid, plane.signed_distance(np.nan_to_num(pts)), -np.inf)
    off = valid & (sd > plane.tau)
    lab = depth_components(d, off)
    seeds = np.unique(lab[cv_, cu])
    seeds = seeds[seeds > 0]
    region = np.isin(lab, seeds) if seeds.size else np.zeros_like(off)
    # the object's foot: pixels close to the plane just next to the region
    foot = valid & (np.abs(sd) <= 3.0 * plane.tau) & dilate(region, 2 * BAND_PX) & ~region
    return DepthRegion(region=region, unsure=foot, plane=plane, depth=d)


# --------------------------------------------------------------------------------------------
# first-frame mask
# --------------------------------------------------------------------------------------------


def _box_mask(shape: tuple[int, int], box: tuple[int, int, int, int]) -> np.ndarray:
    m = np.zeros(shape, bool)
    u0, v0, u1, v1 = box
    m[v0 : v1 + 1, u0 : u1 + 1] = True
    return m


def _prompt_clicks(prompt: Prompt) -> np.ndarray:
    pts = prompt.points
    if prompt.kind == "box" and len(pts) == 0:
        u0, v0, u1, v1 = prompt.box
        pts = np.array([[(u0 + u1) // 2, (v0 + v1) // 2]], np.int64)
    return pts


def ring_contrast(image: np.ndarray, mask: np.ndarray) -> float:
    """How unlike its surroundings a region looks: 1 - Bhattacharyya coefficient of colour histograms.

    The histograms (8 bins per RGB channel) are of the region and of a ring around it as wide as
    a third of the region's equivalent radius (at least 3 pixels). An object differs from what
    surrounds it; a part of an object, or an object with a piece of its background, does less.
    """
    area = int(np.count_nonzero(mask))
    if area == 0:
        return 0.0
    ring = dilate(mask, max(3, int(0.33 * np.sqrt(area / np.pi)))) & ~mask
    if not ring.any():
        return 0.0
    q = (image[..., 0].astype(np.int32) >> 5) * 64 + (image[..., 1].astype(np.int32) >> 5) * 8 + (image[..., 2] >> 5)
    p_in = np.bincount(q[mask], minlength=512) / area
    p_out = np.bincount(q[ring], minlength=512) / np.count_nonzero(ring)
    return float(1.0 - np.sqrt(p_in * p_out).sum())


def _rect_search(image: np.ndarray, clicks: np.ndarray, negative: np.ndarray, radius: int) -> np.ndarray:
    """GrabCut from growing rectangles around the clicks; the candidate most unlike its surroundings.

    The rectangle starts at :data:`RECT_START` of the image's smaller side (half size) around
    the clicks. After each GrabCut, the sides that the result touches grow by
    :data:`RECT_GROWTH` (the object goes on there) and the others stay; a result touching no side
    (the object, or a finished-looking part of a textured one) or a trivial one (the click disks
    alone) grows all sides. The search ends at the whole image or after :data:`RECT_ROUNDS`. A
    rectangle inside the object yields a part of it, one far too large the object with pieces of
    its background; the candidate with the highest :func:`ring_contrast` wins. Candidates no
    larger than the click disks (GrabCut found nothing) or above :data:`RECT_MAX_SHARE` of the
    image do not count; with none left the result is empty.
    """
    h, w = image.shape[:2]
    u_lo, v_lo = clicks.min(axis=0)
    u_hi, v_hi = clicks.max(axis=0)
    sure = click_disks((h, w), clicks, radius)
    neg = click_disks((h, w), negative, radius)
    n_sure = np.count_nonzero(sure)
    grow = np.full(4, max(6.0, RECT_START * min(h, w)))  # left, top, right, bottom
    best, best_score = np.zeros((h, w), bool), -1.0  # nothing beyond the click disks: nothing found
    for _ in range(RECT_ROUNDS):
        box = (
            int(max(0, u_lo - grow[0])),
            int(max(0, v_lo - grow[1])),
            int(min(w - 1, u_hi + grow[2])),
            int(min(h - 1, v_hi + grow[3])),
        )
        if box == (0, 0, w - 1, h - 1):
            break
        tri = np.full((h, w), cv2.GC_BGD, np.uint8)
        tri[_box_mask((h, w), box)] = cv2.GC_PR_FGD
        tri[sure] = cv2.GC_FGD
        tri[neg] = cv2.GC_BGD
        mask = fill_small_holes(keep_connected(grabcut(image, tri), sure))
        n = np.count_nonzero(mask)
        if n <= n_sure + max(4, n_sure // 2) or n > RECT_MAX_SHARE * h * w:
            grow *= RECT_GROWTH
            continue
        score = ring_contrast(image, mask)
        if score > best_score:
            best, best_score = mask, score
        vs, us = np.nonzero(mask)
        touch = np.array(
            [
                box[0] > 0 and us.min() <= box[0] + 1,
                box[1] > 0 and vs.min() <= box[1] + 1,
                box[2] < w - 1 and us.max() >= box[2] - 1,
                box[3] < h - 1 and vs.max() >= box[3] - 1,
            ]
        )
        grow *= np.where(touch, RECT_GROWTH, 1.0) if touch.any() else RECT_GROWTH
    return best


def _rect_grabcut(image: np.ndarray, clicks: np.ndarray, negative: np.ndarray, radius: int) -> np.ndarray:
    """:func:`_rect_search` on a copy at most :data:`SEARCH_SIZE` pixels wide/high, refined at full size."""
    h, w = image.shape[:2]
    scale = min(1.0, SEARCH_SIZE / max(h, w))
    if scale >= 1.0:
        return _rect_search(image, clicks, negative, radius)
    small = cv2.resize(image, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
    sh, sw = small.shape[:2]
    to_small = lambda p: np.clip(np.round(p * scale), 0, [sw - 1, sh - 1]).astype(np.int64)  # noqa: E731
    coarse = _rect_search(small, to_small(clicks), to_small(negative).reshape(-1, 2), max(1, round(radius * scale)))
    if not coarse.any():
        return np.zeros((h, w), bool)
    region = cv2.resize(coarse.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
    band = int(np.ceil(1.0 / scale)) + 1
    tri = trimap_from_region(region, band)
    sure = click_disks((h, w), clicks, radius)
    tri[sure] = cv2.GC_FGD
    tri[click_disks((h, w), negative, radius)] = cv2.GC_BGD
    return fill_small_holes(keep_connected(grabcut(image, tri), sure))


def first_frame_mask(
    image: np.ndarray,
    prompt: Prompt,
    depth: np.ndarray | None = None,
    K: np.ndarray | None = None,
    c2w: np.ndarray | None = None,
    segmenter=None,
) -> np.ndarray:
    """The prompted object's bool mask in the prompt's frame.

    Args:
        image: HxWx3 uint8 RGB of the prompt's frame.
        prompt: a :class:`~nerase.masks.prompt.Prompt` (clicks, a box or a given mask).
        depth: optional z-depth of that frame (any unit, 0 = unknown); used with ``K`` and ``c2w``.
        K, c2w: the frame's intrinsics and camera-to-world pose (needed with ``depth``).
        segmenter: optional :class:`~nerase.masks.onnx_segmenter.OnnxSegmenter` to use instead of
            GrabCut (it gets the depth region, the box or the click disks as its prior).

    Returns:
        bool HxW mask. ``mask``/``provided`` prompts return their mask unchanged.

    Raises:
        InputError: the result is empty or covers more than 90% of the image.
    """
    if prompt.kind in ("mask", "provided"):
        return check_first_mask(prompt.mask.copy(), prompt)
    h, w = image.shape[:2]
    if (h, w) != (prompt.height, prompt.width):
        raise ValueError(f"image is {w}x{h} but the prompt's frame is {prompt.width}x{prompt.height}")
    clicks = _prompt_clicks(prompt)
    within = _box_mask((h, w), prompt.box) if prompt.kind == "box" else None
    click_r = max(CLICK_RADIUS, int(0.01 * min(h, w)))
    sure = click_disks((h, w), prompt.points, click_r)
    neg = click_disks((h, w), prompt.negative, click_r)
    found = None
    if depth is not None and K is not None and c2w is not None:
        found = depth_region(depth, K, c2w, clicks, within=within)
        if found is not None and not found.region.any():
            found = None
    anchors = click_disks((h, w), clicks, 0)
    keep = sure if sure.any() else None  # what the result must stay connected to (None: largest part)
    if prompt.kind == "points":
        keep = anchors

    if segmenter is not None:
        if found is not None:
            prior = found.region
        elif within is not None:
            prior = within
        else:
            prior = dilate(anchors, max(3, int(RECT_START * min(h, w))))
        mask = (segmenter.predict(image, prior) > 0.5) | sure
    elif found is not None:
        region = (found.region | (sure & (found.depth <= 0))) & ~neg
        tri = trimap_from_region(region, BAND_PX, unsure=found.unsure)
        tri[sure] = cv2.GC_FGD
        mask = grabcut(image, _with_clicks(tri, sure, neg, within))
        keep = region
    elif prompt.kind == "box":
        tri = np.full((h, w), cv2.GC_PR_FGD, np.uint8)
        mask = grabcut(image, _with_clicks(tri, sure, neg, within))
    else:
        mask = _rect_grabcut(image, clicks, prompt.negative, click_r)
    mask &= ~neg
    if within is not None:
        mask &= within
    mask = keep_connected(mask, keep) if keep is not None else _largest(mask)
    mask = add_soft_edge(image, fill_small_holes(mask))
    return check_first_mask(mask, prompt)


def _with_clicks(tri: np.ndarray, sure: np.ndarray, neg: np.ndarray, within: np.ndarray | None) -> np.ndarray:
    """A trimap with the positive clicks sure foreground, negatives and anything outside a box sure background."""
    tri = tri.copy()
    tri[sure] = cv2.GC_FGD
    tri[neg] = cv2.GC_BGD
    if within is not None:
        tri[~within] = cv2.GC_BGD
    return tri


def _largest(mask: np.ndarray) -> np.ndarray:
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return mask
    return lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
