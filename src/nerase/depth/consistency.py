"""Multi-view geometric consistency: keep a depth only where other views' depths agree with it.

For a valid pixel ``p`` of view ``i`` with z-depth ``z`` its world point ``X``
(:func:`nerase.camera.lift_depth`) is projected into each neighbour ``j`` (at pixel ``q``, z-depth
``z_j``). Neighbour ``j`` AGREES when ``q`` is on its image, its depth ``D_j`` at the nearest pixel
of ``q`` is valid (> 0), ``|D_j(q) - z_j| < rel_tol * z_j`` and -- the forward-backward check --
``D_j(q)`` lifted at ``q`` and projected back into ``i`` lands within ``max_reproj_px`` of ``p``.
A pixel with at least ``min(min_views, number of neighbours)`` agreeing neighbours keeps its depth
and confidence; any other gets depth 0 and confidence 0.

Depths are z-depths in the units of the poses (normalized units for a scene), 0 = no depth.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from nerase.camera import lift_depth, project_points
from nerase.depth.neighbours import cameras_of, choose_neighbours

#: Largest relative difference of the projected z-depth and the neighbour's depth there. 2 %, not
#: COLMAP's 1 %: on small images (96 x 72) one view's sweep is good to about 1 % (a tenth of a pixel
#: of disparity), so two good views often differ by more than 1 %; measured on the tiny simulated
#: orbit (tests/test_depth_estimation.py), 1 % keeps 42 % of the pixels and 2 % 54 %, with 98.7 %
#: and 97.6 % of them within 5 % of the truth.
REL_TOL = 0.02
#: Largest forward-backward reprojection error (pixels).
MAX_REPROJ_PX = 1.0
#: Agreeing neighbours a depth needs (fewer when the view has fewer neighbours; at least 1).
MIN_VIEWS = 2


def _agree(z_i: np.ndarray, cam_i, z_j: np.ndarray, cam_j, rel_tol: float, max_reproj_px: float) -> np.ndarray:
    """bool HxW: where neighbour j's depth agrees with view i's (module docstring)."""
    hh, ww = z_i.shape
    out = np.zeros((hh, ww), bool)
    vi, ui = np.nonzero(z_i > 0)
    if not len(vi):
        return out
    x = lift_depth(z_i[vi, ui], cam_i.K, cam_i.c2w, ui.astype(np.float64), vi.astype(np.float64))
    uv, zp = project_points(x, cam_j.K, cam_j.c2w)
    hj, wj = z_j.shape
    qu, qv = np.rint(uv[:, 0]), np.rint(uv[:, 1])
    on = (zp > 0) & (qu >= 0) & (qu <= wj - 1) & (qv >= 0) & (qv <= hj - 1)
    qu = np.where(on, qu, 0).astype(np.int64)
    qv = np.where(on, qv, 0).astype(np.int64)
    dj = z_j[qv, qu].astype(np.float64)
    ok = on & (dj > 0) & (np.abs(dj - zp) < rel_tol * np.maximum(zp, 1e-12))
    if max_reproj_px is not None and np.isfinite(max_reproj_px):
        xb = lift_depth(dj, cam_j.K, cam_j.c2w, uv[:, 0], uv[:, 1])
        back, zb = project_points(xb, cam_i.K, cam_i.c2w)
        err = np.hypot(back[:, 0] - ui, back[:, 1] - vi)
        ok &= (zb > 0) & (err <= max_reproj_px)
    out[vi[ok], ui[ok]] = True
    return out


def consistency_filter(
    depths: Sequence[np.ndarray],
    confs: Sequence[np.ndarray],
    cameras,
    neighbours: Sequence[Sequence[int]] | None = None,
    rel_tol: float = REL_TOL,
    min_views: int = MIN_VIEWS,
    max_reproj_px: float = MAX_REPROJ_PX,
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """Filtered ``(depths, confidences, agreeing-view counts)``, one HxW array each per view.

    Args:
        depths: per view HxW z-depth (0 = none); confs: per view HxW confidence.
        cameras: the views' cameras (:func:`nerase.depth.neighbours.cameras_of`: a scene or
            ``(K, c2w, width, height)`` tuples), aligned with ``depths``.
        neighbours: per view the indices (into ``depths``) to check against; default
            :func:`~nerase.depth.neighbours.choose_neighbours` among these views.
        rel_tol, min_views, max_reproj_px: :data:`REL_TOL`, :data:`MIN_VIEWS`, :data:`MAX_REPROJ_PX`.

    A view without neighbours keeps nothing. The counts are uint8 (saturating at 255).
    """
    cams = cameras_of(cameras)
    if not (len(cams) == len(depths) == len(confs)):
        raise ValueError("consistency_filter: depths, confs and cameras differ in length")
    out_d, out_c, out_n = [], [], []
    for i, (z, c) in enumerate(zip(depths, confs, strict=True)):
        z = np.nan_to_num(np.asarray(z, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        nb = choose_neighbours(cams, i) if neighbours is None else [int(j) for j in neighbours[i] if int(j) != i]
        count = np.zeros(z.shape, np.int32)
        for j in nb:
            zj = np.nan_to_num(np.asarray(depths[j], np.float32), nan=0.0, posinf=0.0, neginf=0.0)
            count += _agree(z, cams[i], zj, cams[j], rel_tol, max_reproj_px)
        need = max(1, min(int(min_views), len(nb)))
        keep = (count >= need) & (z > 0) & bool(nb)
        out_d.append(np.where(keep, z, 0.0).astype(np.float32))
        out_c.append(np.where(keep, np.asarray(c, np.float32), 0.0).astype(np.float32))
        out_n.append(np.minimum(count, 255).astype(np.uint8))
    return out_d, out_c, out_n
