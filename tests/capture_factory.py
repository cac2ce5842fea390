"""Write tiny captures in every supported input format from one set of cameras, for tests.

Each image shows Gaussian dots at the projections of known world points, so a test can check
that an imported scene's cameras project those points onto the dots: a check of every axis,
pose and principal-point convention at once.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

W, H = 64, 48
POINTS = np.array([[0.0, 0.0, 0.0], [0.7, -0.5, 0.3], [-0.6, 0.5, -0.3]])
SIGMA = 1.2


def look_at(center: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world, OpenCV axes (z forward, y down), looking from ``center`` at ``target``."""
    z = target - center
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = x, y, z, center
    return c2w


def cameras(n: int = 5, radius: float = 2.5, offset=(0.0, 0.0, 0.0)) -> list[np.ndarray]:
    off = np.asarray(offset, float)
    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        c = np.array([radius * np.cos(a), radius * np.sin(a), 0.8]) + off
        out.append(look_at(c, off))
    return out


def K_matrix(fx=60.0, fy=58.0, cx=W / 2 - 0.5 + 1.3, cy=H / 2 - 0.5 - 0.7) -> np.ndarray:
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def project(K: np.ndarray, c2w: np.ndarray, pts: np.ndarray) -> np.ndarray:
    w2c = np.linalg.inv(c2w)
    pc = pts @ w2c[:3, :3].T + w2c[:3, 3]
    uv = pc[:, :2] / pc[:, 2:3]
    return uv * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]


def render_dots(K: np.ndarray, c2w: np.ndarray, pts: np.ndarray = POINTS, w: int = W, h: int = H) -> np.ndarray:
    """uint8 RGB image: each point a Gaussian dot in its own colour channel (at most 3 points)."""
    uv = project(K, c2w, pts)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.zeros((h, w, 3))
    for j, (pu, pv) in enumerate(uv):
        img[..., j] += np.exp(-((u - pu) ** 2 + (v - pv) ** 2) / (2 * SIGMA**2))
    return np.clip(img * 255, 0, 255).round().astype(np.uint8)


def dot_centroids(img: np.ndarray) -> np.ndarray:
    """Sub-pixel centre of each colour channel's dot (intensity-weighted, above a threshold)."""
    v, u = np.mgrid[0 : img.shape[0], 0 : img.shape[1]].astype(np.float64)
    out = []
    for j in range(3):
        c = img[..., j].astype(np.float64)
        c = np.where(c > 0.1 * c.max(), c, 0.0)
        out.append([(c * u).sum() / c.sum(), (c * v).sum() / c.sum()])
    return np.array(out)


def depth_map(K: np.ndarray, c2w: np.ndarray, plane_z: float = -0.5, w: int = W, h: int = H, far: float = 6.0) -> np.ndarray:
    """Metric z-depth of the world plane z = plane_z seen by the camera (0 where not hit or beyond ``far``)."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    d_w = d_cam @ c2w[:3, :3].T
    o = c2w[:3, 3]
    t = (plane_z - o[2]) / np.where(np.abs(d_w[..., 2]) < 1e-12, np.nan, d_w[..., 2])
    t = np.nan_to_num(t, nan=0.0)
    return np.where((t > 0) & (t < far), t, 0.0)  # z-depth equals t because d_cam has unit z


def _gl(c2w: np.ndarray) -> np.ndarray:
    out = c2w.copy()
    out[:3, 1:3] *= -1
    return out


def write_transforms(root: Path, cams, K, rgba=False, dist=None) -> Path:
    (root / "images").mkdir(parents=True, exist_ok=True)
    frames = []
    for i, c2w in enumerate(cams):
        img = render_dots(K, c2w)
        if rgba:
            alpha = np.full((H, W, 1), 255, np.uint8)
            alpha[:8] = 0
            img = np.concatenate([img, alpha], -1)
        if dist is not None:
            img = distort(img, K, dist)
        Image.fromarray(img).save(root / "images" / f"{i:04d}.png")
        frames.append({"file_path": f"images/{i:04d}.png", "transform_matrix": _gl(c2w).tolist()})
    meta = {"fl_x": K[0, 0], "fl_y": K[1, 1], "cx": K[0, 2] + 0.5, "cy": K[1, 2] + 0.5, "w": W, "h": H}
    if dist is not None:
        meta.update(k1=dist[0], k2=dist[1], p1=dist[2], p2=dist[3])
    meta["frames"] = frames
    (root / "transforms.json").write_text(json.dumps(meta))
    return root


def distort(img: np.ndarray, K: np.ndarray, dist) -> np.ndarray:
    """The image a lens with OpenCV distortion ``dist`` would record of the pinhole image ``img``."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    pts = np.stack([u.ravel(), v.ravel()], -1)[:, None, :]
    und = cv2.undistortPoints(pts, K, np.asarray(dist, float), P=K).reshape(H, W, 2)
    return cv2.remap(img, und[..., 0], und[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def write_llff(root: Path, cams, K) -> Path:
    (root / "images").mkdir(parents=True, exist_ok=True)
    rows = []
    for i, c2w in enumerate(cams):
        Image.fromarray(render_dots(K, c2w)).save(root / "images" / f"img_{i:03d}.png")
        r = c2w[:3, :3]
        llff = np.stack([r[:, 1], r[:, 0], -r[:, 2], c2w[:3, 3], [H, W, K[0, 0]]], 1)
        rows.append(np.concatenate([llff.ravel(), [1.0, 5.0]]))
    np.save(root / "poses_bounds.npy", np.array(rows))
    return root


def _quat(r: np.ndarray) -> np.ndarray:

    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return np.array([w, x, y, z])


def write_colmap(root: Path, cams, K) -> Path:
    (root / "images").mkdir(parents=True, exist_ok=True)
    sparse = root / "sparse" / "0"
    sparse.mkdir(parents=True)
    (sparse / "cameras.txt").write_text(
        f"1 PINHOLE {W} {H} {' '.join(repr(float(x)) for x in (K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5))}\n"
    )
    lines = []
    for i, c2w in enumerate(cams):
        Image.fromarray(render_dots(K, c2w)).save(root / "images" / f"v{i}.png")
        w2c = np.linalg.inv(c2w)
        q, t = _quat(w2c[:3, :3]), w2c[:3, 3]
        vals = " ".join(repr(float(x)) for x in (*q, *t))
        lines.append(f"{i + 1} {vals} 1 v{i}.png\n\n")
    (sparse / "images.txt").write_text("".join(lines))
    (sparse / "points3D.txt").write_text("")
    return root


def write_polycam(root: Path, cams, K, depth_factor: int = 4) -> Path:
    kf = root / "keyframes"
    for sub in ("images", "cameras", "depth", "confidence"):
        (kf / sub).mkdir(parents=True, exist_ok=True)
    for i, c2w in enumerate(cams):
        ts = f"{1000 + i}"
        Image.fromarray(render_dots(K, c2w)).save(kf / "images" / f"{ts}.jpg", quality=100, subsampling=0)
        gl = _gl(c2w)
        cam = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "width": W, "height": H, "blur_score": 1.0}
        cam.update({f"t_{r}{c}": gl[r, c] for r in range(3) for c in range(4)})
        (kf / "cameras" / f"{ts}.json").write_text(json.dumps(cam))
        f = depth_factor
        k_lidar = K.copy()
        k_lidar[:2, :2] /= f
        k_lidar[:2, 2] = (K[:2, 2] + 0.5) / f - 0.5
        d = depth_map(k_lidar, c2w, w=W // f, h=H // f)
        cv2.imwrite(str(kf / "depth" / f"{ts}.png"), np.round(d * 1000).astype(np.uint16))
        conf = np.full(d.shape, 2, np.uint8)
        conf[0] = 0
        cv2.imwrite(str(kf / "confidence" / f"{ts}.png"), conf)
    return root


def write_rgbd(
    root: Path, cams, K, depth_unit: float = 1e-4, mask: bool = True, plane_z: float = -0.5, points=POINTS
) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "intrinsics.json").write_text(
        json.dumps({"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "width": W, "height": H,
                    "depth_scale": depth_unit})
    )
    for i, c2w in enumerate(cams):
        p = root / f"frame-{i:06d}"
        Image.fromarray(render_dots(K, c2w, np.asarray(points))).save(f"{p}.color.png")
        cv2.imwrite(f"{p}.depth.png", np.round(depth_map(K, c2w, plane_z) / depth_unit).astype(np.uint16))
        np.savetxt(f"{p}.pose.txt", c2w, fmt="%.17g")
        if mask:
            m = np.zeros((H, W), np.uint8)
            m[10:20, 10:30] = 255
            cv2.imwrite(f"{p}.mask.png", m)
    return root
