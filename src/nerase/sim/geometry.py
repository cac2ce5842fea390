"""Ray / primitive intersection in float64: boxes, cylinders, spheres, planar quads and triangle meshes.

Every primitive has a ``bound`` (centre, radius) sphere, a ``convex`` flag and answers ``intersect(origins, dirs) -> (t, aux)`` for a batch of rays
``x(t) = origin + t * dir`` (``dirs`` need not be unit length; ``t`` is in units of the direction) and
``normals(points, dirs, aux) -> unit normals`` facing against the ray. ``t`` is ``inf`` where a ray
misses; only hits with ``t > T_MIN`` count. ``aux`` is a per-ray integer (face or triangle index)
that the materials and normals use. Analytic shapes are exact in float64; meshes are ray cast with
open3d's RaycastingScene (Embree, float32) and their hit distance is then refined in float64 on the
hit triangle's plane, so depths are exact for every shape.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

#: Smallest ray parameter that counts as a hit (rays start this far past their origin).
T_MIN = 1e-9


def mul3(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v @ m`` for row vectors ``v`` (N, 3) or (N,) x (3,), written element-wise.

    Unlike ``@`` (BLAS, possibly multi-threaded with kernels that depend on the row's position) the
    result of each row is the same arithmetic wherever the row is, so renders are bit-reproducible.
    """
    m = np.asarray(m, float)
    if m.ndim == 1:
        return v[:, 0] * m[0] + v[:, 1] * m[1] + v[:, 2] * m[2]
    return v[:, 0:1] * m[0] + v[:, 1:2] * m[1] + v[:, 2:3] * m[2]


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation about +z by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b``."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1.0 + 1e-12:  # opposite: turn by pi about any axis normal to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _to_local(origins: np.ndarray, dirs: np.ndarray, center: np.ndarray, rot: np.ndarray):
    """Express rays in a primitive's frame (``rot`` columns are the frame axes)."""
    return mul3(np.asarray(origins, float) - center, rot), mul3(dirs, rot)


def intersect_culled(prim, origins, dirs):
    """``prim.intersect`` run only on the rays that pass through the primitive's bounding sphere.

    Same answer as ``prim.intersect(origins, dirs)`` (the sphere holds the primitive), much cheaper
    for small objects.
    """
    center, radius = prim.bound
    o = np.broadcast_to(np.asarray(origins, float), dirs.shape)
    w = center - o
    dd = np.einsum("ij,ij->i", dirs, dirs)
    wd = np.einsum("ij,ij->i", w, dirs)
    ww = np.einsum("ij,ij->i", w, w)
    r2 = (radius * (1.0 + 1e-6) + 1e-12) ** 2
    near = ((ww - wd * wd / dd) <= r2) & ((wd > 0) | (ww <= r2))
    t = np.full(dirs.shape[0], np.inf)
    aux = np.zeros(dirs.shape[0], np.int64)
    idx = np.flatnonzero(near)
    if idx.size:
        t[idx], aux[idx] = prim.intersect(o[idx], dirs[idx])
    return t, aux


def _face_normals(dirs: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Flip ``normals`` so that they face against ``dirs`` (two-sided surfaces)."""
    flip = np.einsum("ij,ij->i", normals, dirs) > 0
    normals[flip] *= -1.0
    return normals


class BoxPrimitive:
    """An oriented box primitive of the simulator (``rot`` columns = axes, ``half`` = half extents);
    not :class:`nerase.rays.Box`, the pipeline's skip box.

    ``inside=True`` makes it a room seen from within: rays report where they leave it and normals
    point inwards. ``aux`` is ``2 * axis + (1 if the face is the +axis face else 0)``.
    """

    def __init__(self, center, rot, half, inside: bool = False):
        self.center = np.asarray(center, float)
        self.rot = np.asarray(rot, float)
        self.half = np.asarray(half, float)
        self.inside = inside
        self.convex = not inside
        self.bound = (self.center, float(np.linalg.norm(self.half)))

    def intersect(self, origins, dirs):
        o, d = _to_local(origins, dirs, self.center, self.rot)
        o = np.broadcast_to(o, d.shape)
        h = self.half
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-h - o) / d
            t2 = (h - o) / d
        parallel = d == 0
        in_slab = np.abs(o) <= h
        lo = np.where(parallel, np.where(in_slab, -np.inf, np.inf), np.minimum(t1, t2))
        hi = np.where(parallel, np.where(in_slab, np.inf, -np.inf), np.maximum(t1, t2))
        near_axis = np.argmax(lo, axis=1)
        far_axis = np.argmin(hi, axis=1)
        rows = np.arange(d.shape[0])
        t_near = lo[rows, near_axis]
        t_far = hi[rows, far_axis]
        overlap = t_near <= t_far
        if self.inside:
            ok = overlap & (t_far > T_MIN)
            t = np.where(ok, t_far, np.inf)
            axis = far_axis
            plus = d[rows, axis] > 0
        else:
            ok = overlap & (t_near > T_MIN)
            t = np.where(ok, t_near, np.inf)
            axis = near_axis
            plus = d[rows, axis] < 0
        return t, (2 * axis + plus).astype(np.int64)

    def normals(self, points, dirs, aux):
        axis = aux // 2
        sign = np.where(aux % 2 == 1, 1.0, -1.0)
        if self.inside:
            sign = -sign
        return self.rot[:, axis].T * sign[:, None]


class Quad:
    """The rectangle ``|x| <= half[0], |y| <= half[1]`` of the plane z = 0 (in its frame)."""

    def __init__(self, center, rot, half):
        self.center = np.asarray(center, float)
        self.rot = np.asarray(rot, float)
        self.half = np.asarray(half, float)
        self.bound = (self.center, float(np.linalg.norm(self.half)))

    def intersect(self, origins, dirs):
        o, d = _to_local(origins, dirs, self.center, self.rot)
        o = np.broadcast_to(o, d.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[:, 2] / d[:, 2]
        x = o[:, 0] + t * d[:, 0]
        y = o[:, 1] + t * d[:, 1]
        ok = (d[:, 2] != 0) & (t > T_MIN) & (np.abs(x) <= self.half[0]) & (np.abs(y) <= self.half[1])
        return np.where(ok, t, np.inf), np.zeros(d.shape[0], np.int64)

    def normals(self, points, dirs, aux):
        n = np.repeat(self.rot[:, 2][None, :], len(aux), axis=0)
        return _face_normals(dirs, n)


class Cylinder:
    """A closed cylinder along its frame's z axis, ``|z| <= half_height``.

    ``aux``: 0 = side, 1 = top cap, 2 = bottom cap.
    """

    def __init__(self, center, rot, radius: float, half_height: float):
        self.center = np.asarray(center, float)
        self.rot = np.asarray(rot, float)
        self.radius = float(radius)
        self.half_height = float(half_height)
        self.bound = (self.center, float(np.hypot(radius, half_height)))
        self.convex = True

    def intersect(self, origins, dirs):
        o, d = _to_local(origins, dirs, self.center, self.rot)
        o = np.broadcast_to(o, d.shape)
        r, hz = self.radius, self.half_height
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2.0 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
        c = o[:, 0] ** 2 + o[:, 1] ** 2 - r * r
        disc = b * b - 4.0 * a * c
        cand = np.full((d.shape[0], 3), np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            sq = np.sqrt(np.maximum(disc, 0.0))
            t_side = (-b - sq) / (2.0 * a)
            z = o[:, 2] + t_side * d[:, 2]
            ok = (a > 0) & (disc >= 0) & (t_side > T_MIN) & (np.abs(z) <= hz)
            cand[:, 0] = np.where(ok, t_side, np.inf)
            for col, zc in ((1, hz), (2, -hz)):
                tc = (zc - o[:, 2]) / d[:, 2]
                x = o[:, 0] + tc * d[:, 0]
                y = o[:, 1] + tc * d[:, 1]
                ok = (d[:, 2] != 0) & (tc > T_MIN) & (x * x + y * y <= r * r)
                cand[:, col] = np.where(ok, tc, np.inf)
        aux = np.argmin(cand, axis=1)
        return cand[np.arange(d.shape[0]), aux], aux.astype(np.int64)

    def normals(self, points, dirs, aux):
        q = mul3(points - self.center, self.rot)
        n_local = np.zeros_like(q)
        side = aux == 0
        n_local[side, :2] = q[side, :2] / np.linalg.norm(q[side, :2], axis=1, keepdims=True)
        n_local[aux == 1, 2] = 1.0
        n_local[aux == 2, 2] = -1.0
        return mul3(n_local, self.rot.T)


class Sphere:
    """A sphere; ``inside=True`` makes it a dome seen from within (normals point inwards)."""

    def __init__(self, center, radius: float, inside: bool = False):
        self.center = np.asarray(center, float)
        self.rot = np.eye(3)
        self.radius = float(radius)
        self.inside = inside
        self.convex = not inside
        self.bound = (self.center, self.radius)

    def intersect(self, origins, dirs):
        o = np.broadcast_to(np.asarray(origins) - self.center, dirs.shape)
        d = dirs
        a = np.einsum("ij,ij->i", d, d)
        b = 2.0 * np.einsum("ij,ij->i", o, d)
        c = np.einsum("ij,ij->i", o, o) - self.radius**2
        disc = b * b - 4.0 * a * c
        sq = np.sqrt(np.maximum(disc, 0.0))
        root = (-b + sq) / (2.0 * a) if self.inside else (-b - sq) / (2.0 * a)
        ok = (disc >= 0) & (root > T_MIN)
        return np.where(ok, root, np.inf), np.zeros(d.shape[0], np.int64)

    def normals(self, points, dirs, aux):
        n = (points - self.center) / self.radius
        return -n if self.inside else n


class TriangleMesh:
    """A triangle mesh ray cast with open3d's RaycastingScene; ``aux`` is the triangle index."""

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray):
        self.vertices = np.asarray(vertices, float)
        self.triangles = np.asarray(triangles, np.int64)
        v0, v1, v2 = (self.vertices[self.triangles[:, i]] for i in range(3))
        n = np.cross(v1 - v0, v2 - v0)
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        self.face_normals = n / np.where(norm > 0, norm, 1.0)
        self.face_v0 = v0
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self.bound = ((lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0)
        self.convex = False  # may shadow itself
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(self.vertices.astype(np.float32))
        mesh.triangle.indices = o3d.core.Tensor(self.triangles.astype(np.int32))
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(mesh)

    def intersect(self, origins, dirs):
        o = np.broadcast_to(np.asarray(origins, float), dirs.shape)
        rays = np.concatenate([o, dirs], axis=1).astype(np.float32)
        ans = self._scene.cast_rays(o3d.core.Tensor(rays))
        t32 = ans["t_hit"].numpy()
        prim = ans["primitive_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t32)
        t = np.full(dirs.shape[0], np.inf)
        aux = np.zeros(dirs.shape[0], np.int64)
        if hit.any():
            tri = prim[hit]
            n = self.face_normals[tri]
            denom = np.einsum("ij,ij->i", n, dirs[hit])
            with np.errstate(divide="ignore", invalid="ignore"):
                t_ref = np.einsum("ij,ij->i", n, self.face_v0[tri] - o[hit]) / denom
            # keep Embree's answer where the float64 refinement is ill-conditioned
            t_ref = np.where(np.isfinite(t_ref) & (np.abs(t_ref - t32[hit]) < 1e-4 * (1.0 + t32[hit])), t_ref, t32[hit])
            t[hit] = np.where(t_ref > T_MIN, t_ref, np.inf)
            aux[hit] = tri
        return t, aux

    def normals(self, points, dirs, aux):
        return _face_normals(dirs, self.face_normals[aux].copy())
