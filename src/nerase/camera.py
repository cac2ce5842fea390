"""Camera math, the ground floor every package builds on: pixel-to-ray lift, z-depth lift,
projection (world to camera to pixels), image sampling, plane-induced homographies, rotations
(the cross-product matrix, Rodrigues' formula, the rotation between two directions), look-at
poses, smoothed camera paths, the default ray bounds and whether cameras all face one way.

Conventions (those of :mod:`nerase.scene`):

* camera axes are OpenCV's: x right, y down, z forward; ``c2w`` is the 4x4 camera-to-world
  matrix and the camera centre is ``c2w[:3, 3]``;
* pixel coordinates have the CENTRE of the top-left pixel at (0, 0): pixel (u, v) looks along
  ``K^-1 (u, v, 1) = ((u - cx) / fx, (v - cy) / fy, 1)`` in camera coordinates (without skew);
* a ray is ``x(t) = origin + t * dir`` with ``dir`` a UNIT vector, so ``t`` is a distance in world
  units. Two depth conventions appear in this project:

  - **ray distance** ``t``: the distance from the camera centre along the ray (what samplers,
    near/far bounds and :func:`nerase.rays.ray_box_intersect` use);
  - **z-depth**: the distance along the camera's forward (z) axis, as stored in ``depth/*.npy``.

  They differ by the per-ray factor ``zscale = dir . forward`` returned by :func:`camera_rays`:
  ``z_depth = ray_distance * zscale`` and ``ray_distance = z_depth / zscale``.

All geometry is computed in float64; results are float32 unless another ``dtype`` is asked for.

Nothing here imports another ``nerase`` module.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation, Slerp

#: Default ray bounds (normalized units) of training and rendering: rays start NEAR_T from the
#: camera centre and end at FAR_T (the contracted field covers all of space).
NEAR_T, FAR_T = 0.05, 1e4

#: Points closer than this (normalized units) along the camera axis count as behind the camera.
NEAR = 1e-6

#: A plane closer to a camera than this (normalized units) gives no usable homography.
MIN_PLANE_DIST = 1e-6


def camera_rays(
    K: np.ndarray,
    c2w: np.ndarray,
    width: int,
    height: int,
    pixels: np.ndarray | None = None,
    dtype: np.dtype | type = np.float32,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-space rays through pixel centres.

    Args:
        K: 3x3 pinhole intrinsics (OpenCV pixel convention, see the module docstring).
        c2w: 4x4 (or 3x4) camera-to-world matrix with OpenCV camera axes.
        width, height: image size; used when ``pixels`` is None.
        pixels: optional [N, 2] array of (u, v) pixel coordinates (integers address pixel
            centres; fractional values are accepted). Default: every pixel in row-major order,
            i.e. ray ``v * width + u`` goes through pixel (u, v).
        dtype: dtype of the returned arrays.

    Returns:
        ``(origins [N, 3], dirs [N, 3], zscale [N])``: origins are the camera centre, ``dirs``
        are unit vectors, and ``zscale = dirs . forward`` (forward = the camera's +z axis in
        world) converts ray distance to z-depth: ``z_depth = t * zscale``.
    """
    K64 = np.asarray(K, dtype=np.float64)
    m = np.asarray(c2w, dtype=np.float64)
    if K64.shape != (3, 3):
        raise ValueError(f"K must be 3x3, got shape {K64.shape}")
    if m.shape not in ((4, 4), (3, 4)):
        raise ValueError(f"c2w must be 4x4 or 3x4, got shape {m.shape}")
    if pixels is None:
        v, u = np.meshgrid(np.arange(height, dtype=np.float64), np.arange(width, dtype=np.float64), indexing="ij")
        uv = np.stack([u.ravel(), v.ravel()], axis=-1)
    else:
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    homog = np.concatenate([uv, np.ones((uv.shape[0], 1))], axis=1)
    d_cam = np.linalg.solve(K64, homog.T).T  # K^-1 (u, v, 1), z component = 1 for a pinhole K
    rot = m[:3, :3]
    d_world = d_cam @ rot.T
    dirs = d_world / np.linalg.norm(d_world, axis=1, keepdims=True)
    forward = rot[:, 2] / np.linalg.norm(rot[:, 2])
    zscale = dirs @ forward
    origins = np.broadcast_to(m[:3, 3], dirs.shape)
    return origins.astype(dtype), dirs.astype(dtype), zscale.astype(dtype)


def lift_depth(
    z: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    u: np.ndarray | None = None,
    v: np.ndarray | None = None,
) -> np.ndarray:
    """World points (float64) of pixels at the given z-depths: the inverse of :func:`project_points`.

    Args:
        z: z-depths (any float dtype, computed in float64). Without ``u`` and ``v``: a z-depth
            image [H, W], every pixel lifted. With them: one z per (u, v), any shape.
        K: 3x3 intrinsics; a skew ``K[0, 1]`` is honoured.
        c2w: 4x4 (or 3x4) camera-to-world matrix.
        u, v: pixel coordinates (integers or floats, pixel centres at integers), the shape of ``z``.

    Returns:
        ``z.shape + (3,)`` world points ``R (x, y, z) + C`` with ``x = (u - cx) / fx * z`` and
        ``y = (v - cy) / fy * z`` (less the skew's share ``K[0, 1] (v - cy) / fy`` in ``u`` when
        there is a skew). No validity test: a z <= 0 or NaN gives a meaningless point, callers mask.
    """
    k = np.asarray(K, dtype=np.float64)
    m = np.asarray(c2w, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if u is None and v is None:
        h, w = z.shape
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    elif u is None or v is None:
        raise ValueError("lift_depth: give both u and v, or neither")
    yn = (v - k[1, 2]) / k[1, 1]
    xu = u - k[0, 2]
    if k[0, 1] != 0.0:  # skew: K^-1 (u, v, 1) has x = (u - cx - s * yn) / fx
        xu = xu - k[0, 1] * yn
    cam = np.stack([xu / k[0, 0] * z, yn * z, z], axis=-1)
    return cam @ m[:3, :3].T + m[:3, 3]


def world_to_camera(points: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """Camera coordinates [N, 3] (float64) of world points: ``R^T (x - C)``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    m = np.asarray(c2w, dtype=np.float64)
    return (p - m[:3, 3]) @ m[:3, :3]  # rows: R^T (x - C)


def camera_to_pixels(cam: np.ndarray, K: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
    """Pixel coordinates [N, 2] (float64) of camera-space points [N, 3], divided by ``z``.

    ``z`` defaults to the points' own z (``cam[:, 2]``); there is no behind-camera test here
    (:func:`project_points` clamps ``z`` to :data:`NEAR`, polygon clipping clips to a near plane).
    """
    k = np.asarray(K, dtype=np.float64)
    z = cam[:, 2] if z is None else z
    u = (k[0, 0] * cam[:, 0] + k[0, 1] * cam[:, 1]) / z + k[0, 2]
    v = k[1, 1] * cam[:, 1] / z + k[1, 2]
    return np.stack([u, v], axis=1)


def project_points(points: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into a camera (float64).

    Returns ``(uv [N, 2], z [N])`` with ``z`` the z-depth along the camera axis. Points with
    ``z <= NEAR`` are behind the camera: their ``uv`` are finite but meaningless (never NaN).
    """
    cam = world_to_camera(points, c2w)
    z = cam[:, 2]
    return camera_to_pixels(cam, K, np.where(z > NEAR, z, NEAR)), z


def in_image(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Whether pixel coordinates fall on the image (pixel centres at integers: [-0.5, W - 0.5])."""
    return (uv[:, 0] >= -0.5) & (uv[:, 0] <= width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= height - 0.5)


def _corners(img: np.ndarray, uv: np.ndarray):
    h, w = img.shape[:2]
    u = np.clip(uv[:, 0], 0.0, w - 1.0)
    v = np.clip(uv[:, 1], 0.0, h - 1.0)
    u0 = np.minimum(np.floor(u).astype(np.int64), max(w - 2, 0))
    v0 = np.minimum(np.floor(v).astype(np.int64), max(h - 2, 0))
    u1 = np.minimum(u0 + 1, w - 1)
    v1 = np.minimum(v0 + 1, h - 1)
    return u - u0, v - v0, u0, v0, u1, v1


def sample_bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples of a 2D image at ``uv`` (clamped to the border), float64."""
    fu, fv, u0, v0, u1, v1 = _corners(img, uv)
    a, b = img[v0, u0].astype(np.float64), img[v0, u1].astype(np.float64)
    c, d = img[v1, u0].astype(np.float64), img[v1, u1].astype(np.float64)
    return (a * (1 - fu) + b * fu) * (1 - fv) + (c * (1 - fu) + d * fu) * fv


def _w2c(c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = np.asarray(c2w, dtype=np.float64)
    r = m[:3, :3].T
    return r, -r @ m[:3, 3]


def plane_homography(K1, c2w1, K2, c2w2, normal, offset: float) -> np.ndarray:
    """The 3x3 homography from camera 1's pixels to camera 2's for points on ``n . X + offset = 0``.

    ``n = normal / |normal|``: the normal need not be unit, ``offset`` is that of the unit normal.
    Raises ``ValueError`` when the plane passes through camera 1's centre (no homography).

    With world-to-camera maps ``X_k = R_k X + t_k`` the plane in camera 1 is ``n1 . X_1 + d1 = 0``
    with ``n1 = R_1 n``, ``d1 = offset - n1 . t_1``; the relative motion ``R = R_2 R_1^T``,
    ``t = t_2 - R t_1`` maps points of that plane by ``X_2 = (R - t n1^T / d1) X_1``, so
    ``H = K_2 (R - t n1^T / d1) K_1^-1`` (pixel centres at integer coordinates, as everywhere here).
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    r1, t1 = _w2c(c2w1)
    r2, t2 = _w2c(c2w2)
    n1 = r1 @ n
    d1 = float(offset) - n1 @ t1
    if abs(d1) < MIN_PLANE_DIST:
        raise ValueError("plane_homography: the plane passes through the first camera's centre")
    r = r2 @ r1.T
    t = t2 - r @ t1
    h = np.asarray(K2, np.float64) @ (r - np.outer(t, n1) / d1) @ np.linalg.inv(np.asarray(K1, np.float64))
    return h / h[2, 2] if abs(h[2, 2]) > 1e-12 else h


def skew(v) -> np.ndarray:
    """The cross-product matrix ``[v]_x`` of a 3-vector: ``skew(v) @ w == np.cross(v, w)``."""
    x, y, z = np.asarray(v, np.float64).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rodrigues(axis, angle: float) -> np.ndarray:
    """The rotation by ``angle`` (radians) about the unit ``axis``:
    ``I + sin(angle) [k]_x + (1 - cos(angle)) [k]_x^2`` (Rodrigues' formula)."""
    k = np.asarray(axis, np.float64).reshape(3)
    nk = np.linalg.norm(k)
    if not np.isfinite(nk) or nk < 1e-12:
        raise ValueError(f"rodrigues: the axis must be a finite non-zero vector, got {k.tolist()}")
    kx = skew(k / nk)
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * (kx @ kx)


def rotation_between(a, b) -> np.ndarray:
    """The smallest rotation taking the direction ``a`` onto the direction ``b`` (3x3, det +1).

    About the axis ``a x b`` by the angle between them (:func:`rodrigues`). Parallel directions
    give the identity; opposite ones (no unique axis) a half turn about an axis perpendicular to
    ``a``. Zero or non-finite directions are a ValueError."""
    a = np.asarray(a, np.float64).reshape(3)
    b = np.asarray(b, np.float64).reshape(3)
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if not (np.isfinite(na) and np.isfinite(nb)) or na < 1e-12 or nb < 1e-12:
        raise ValueError(f"rotation_between: directions must be finite and non-zero, got {a.tolist()}, {b.tolist()}")
    a, b = a / na, b / nb
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis)
    cos = float(np.clip(a @ b, -1.0, 1.0))
    if sin < 1e-9:
        if cos > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return rodrigues(perp, np.pi)
    return rodrigues(axis, float(np.arctan2(sin, cos)))


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0), roll_rad: float = 0.0) -> np.ndarray:
    """Camera-to-world 4x4 (OpenCV axes) at ``eye`` looking at ``target``, rolled about its z axis."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:  # looking straight along up
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    xr, yr = c * x + s * y, -s * x + c * y
    m = np.eye(4)
    m[:3, :3] = np.stack([xr, yr, z], axis=1)
    m[:3, 3] = eye
    return m


def smooth_path(c2ws: np.ndarray, n: int, smooth: float = 3.0) -> np.ndarray:
    """``n`` camera-to-world poses (n, 4, 4) along the smoothed trajectory of ``c2ws`` (m, 4, 4).

    Camera centres (in the given order) are smoothed with a Gaussian over the index (``smooth``
    poses wide) and resampled by a natural cubic spline; rotations are smoothed the same way in
    quaternion space (signs aligned to one hemisphere, then normalized) and interpolated by slerp.
    The smoothing moves the path off the input cameras, so every pose on it is a novel view.
    """
    c2ws = np.asarray(c2ws, float)
    m = len(c2ws)
    if m == 0 or n < 1:
        raise ValueError(f"smooth_path: needs cameras and n >= 1, got {m} cameras and n = {n}")
    if m == 1:
        return np.repeat(c2ws[:1], n, axis=0)
    centres = c2ws[:, :3, 3]
    quats = Rotation.from_matrix(c2ws[:, :3, :3]).as_quat()
    for k in range(1, m):  # one hemisphere, so that averaging neighbours is meaningful
        if quats[k] @ quats[k - 1] < 0:
            quats[k] = -quats[k]
    if smooth > 0 and m > 2:
        centres = gaussian_filter1d(centres, smooth, axis=0, mode="nearest")
        quats = gaussian_filter1d(quats, smooth, axis=0, mode="nearest")
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    s = np.linspace(0.0, m - 1.0, m)
    t = np.linspace(0.0, m - 1.0, n)
    pos = CubicSpline(s, centres, bc_type="natural")(t) if m > 2 else np.array([np.interp(t, s, c) for c in centres.T]).T
    rot = Slerp(s, Rotation.from_quat(quats))(t).as_matrix()
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = rot
    out[:, :3, 3] = pos
    return out


#: Cameras whose optical axes all lie within this angle of their mean axis face one way (a
#: forward-facing capture: LLFF's 10-20 degrees, a 30-40 degree sweep aimed at a point); an orbit
#: around an object spreads them over 90 degrees and more.
FORWARD_SPREAD_DEG = 45.0


def axis_spread_deg(c2ws) -> float:
    """The largest angle (degrees) between a camera's optical axis and the cameras' mean axis;
    180 when the axes cancel out (a closed orbit)."""
    axes = np.asarray([np.asarray(m, np.float64)[:3, 2] for m in c2ws])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    mean = axes.sum(axis=0)
    norm = np.linalg.norm(mean)
    if norm < 1e-9 * len(axes):
        return 180.0
    cos = np.clip(axes @ (mean / norm), -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def faces_forward(c2ws, spread_deg: float = FORWARD_SPREAD_DEG) -> bool:
    """Whether the cameras all face one way (:func:`axis_spread_deg` at most ``spread_deg``). The
    spread is the largest angle, so one camera turned away decides it (fox's half orbit: 53 degrees)."""
    return axis_spread_deg(c2ws) <= spread_deg
