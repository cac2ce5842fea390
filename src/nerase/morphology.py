"""Binary-mask morphology shared by the mask, geometry and erase steps: disks, dilation, erosion,
closing of splatted points, and the IoU of two masks."""

from __future__ import annotations

import cv2
import numpy as np


def disk(radius: int) -> np.ndarray:
    r = max(int(radius), 0)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two bool masks (1 when both are empty)."""
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def close_splat(shape: tuple[int, int], u: np.ndarray, v: np.ndarray, z: np.ndarray, voxel: float,
                fx: float) -> tuple[np.ndarray, int]:
    """Pixels ``(u, v)`` of points ``voxel`` apart seen at depths ``z``, closed over one voxel's
    footprint in pixels: ``(mask, radius)`` (radius 0 and an empty mask for no points)."""
    cover = np.zeros(shape, bool)
    if len(u) == 0:
        return cover, 0
    cover[v, u] = True
    r = int(np.ceil(voxel * fx / float(np.median(z)))) + 1
    return cv2.morphologyEx(cover.astype(np.uint8), cv2.MORPH_CLOSE, disk(r)) > 0, r


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Dilate a bool mask by a disk of ``radius`` pixels."""
    if radius <= 0:
        return mask.copy()
    return cv2.dilate(mask.astype(np.uint8), disk(radius)) > 0


def erode(mask: np.ndarray, radius: int) -> np.ndarray:
    if radius <= 0:
        return mask.copy()
    return cv2.erode(mask.astype(np.uint8), disk(radius), borderType=cv2.BORDER_REPLICATE) > 0
