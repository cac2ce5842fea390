"""The naive baseline of an edit: 2D cut-and-paste of the object in every photo.

Each frame's object pixels (its mask) are cut from the photo and pasted onto the removal chain's
erased frame, warped by the homography that best maps the object box's eight projected corners
at its old place onto their projections at each placement (least squares over the eight, so a
move, a turn and a mirror each get their per-frame 2D counterpart). The 3D edit changes one
thing against it: the object comes from the field, seen from where the camera sees its new place,
and the space it left from stage two, instead of pixels pushed across each photo. A placement
with a corner behind the camera (at either place) is not pasted in that frame, and counted.
"""

from __future__ import annotations

import cv2
import numpy as np

from nerase.camera import project_points


def paste_frame(photo: np.ndarray, mask: np.ndarray, background: np.ndarray, K: np.ndarray, c2w: np.ndarray,
                corners: np.ndarray, placements: list[np.ndarray], near: float = 1e-3) -> tuple[np.ndarray, np.ndarray, int]:
    """``background`` with the object of ``photo`` (inside ``mask``) pasted at every placement
    (4x4 maps of the box's ``corners``, in the camera's world): the image, the pasted pixels and
    the number of placements left out (a corner behind the camera)."""
    h, w = mask.shape
    out = background.astype(np.float32).copy()
    pasted = np.zeros((h, w), bool)
    uv0, z0 = project_points(corners, K, c2w)
    src = np.ascontiguousarray(photo.astype(np.float32))
    alpha = np.ascontiguousarray(mask.astype(np.float32))
    skipped = 0
    for m in placements:
        moved = corners @ m[:3, :3].T + m[:3, 3]
        uv1, z1 = project_points(moved, K, c2w)
        if (z0 <= near).any() or (z1 <= near).any():
            skipped += 1
            continue
        hmat, _ = cv2.findHomography(uv0.astype(np.float64), uv1.astype(np.float64), 0)
        if hmat is None or not np.all(np.isfinite(hmat)):
            skipped += 1
            continue
        warped = cv2.warpPerspective(src, hmat, (w, h), flags=cv2.INTER_LINEAR)
        a = cv2.warpPerspective(alpha, hmat, (w, h), flags=cv2.INTER_LINEAR) >= 0.5
        out[a] = warped[a]
        pasted |= a
    return out, pasted, skipped
