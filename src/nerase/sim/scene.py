"""Build the procedural scene of a spec: support, background and objects, with their materials.

Everything is built in the SUPPORT FRAME (x, y on the support plane, z along its normal, origin at the
centre of the support's top surface), which keeps ray casting well conditioned even when the world
coordinates are around 1e4 m. :class:`SupportFrame` maps that frame to the world in float64.

Surfaces are indexed: 0 = background, 1 = support, 2 + k = object k (spec order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d

from nerase.io import InputError
from nerase.sim.geometry import BoxPrimitive, Cylinder, Quad, Sphere, TriangleMesh, mul3, rot_z, rotation_between
from nerase.sim.textures import ValueNoise, albedo

BACKGROUND, SUPPORT, FIRST_OBJECT = 0, 1, 2


@dataclass(frozen=True)
class SupportFrame:
    """The support frame in the world: ``world = rot @ local + origin``."""

    rot: np.ndarray
    origin: np.ndarray

    @classmethod
    def from_spec(cls, support: dict) -> SupportFrame:
        normal = np.asarray(support["normal"], float)
        if np.linalg.norm(normal) < 1e-12:
            raise InputError("support.normal must not be the zero vector")
        tilt = np.deg2rad(support["tilt_deg"])
        c, s = np.cos(tilt), np.sin(tilt)
        rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        n = rx @ (normal / np.linalg.norm(normal))
        return cls(rotation_between(np.array([0.0, 0.0, 1.0]), n), np.asarray(support["origin"], float))

    @property
    def matrix(self) -> np.ndarray:
        """4x4 local-to-world transform."""
        m = np.eye(4)
        m[:3, :3] = self.rot
        m[:3, 3] = self.origin
        return m

    def point(self, p) -> np.ndarray:
        """Local points (..., 3) to world."""
        return np.asarray(p, float) @ self.rot.T + self.origin

    def vector(self, v) -> np.ndarray:
        """Local directions (..., 3) to world."""
        return np.asarray(v, float) @ self.rot.T

    def pose(self, c2w_local: np.ndarray) -> np.ndarray:
        """A local camera-to-frame 4x4 pose to camera-to-world."""
        return self.matrix @ c2w_local


@dataclass
class Surface:
    """One renderable thing: its primitive, its material and its role in the scene."""

    name: str
    role: str  # "background" | "support" | "object"
    prim: object
    albedo_fn: Callable[[np.ndarray, np.ndarray], np.ndarray]  # (points, aux) -> (N, 3)
    specular: float = 0.0


@dataclass
class SceneObject:
    """An object resting on the plane, with its exact oriented box (support frame)."""

    name: str
    shape: str
    center: np.ndarray  # box centre
    rot: np.ndarray  # columns: box axes (third = plane normal)
    half: np.ndarray  # half extents
    footprint: np.ndarray  # (M, 2) polygon of the vertical projection onto the plane
    footprint_area: float

    @property
    def height(self) -> float:
        return 2.0 * float(self.half[2])


@dataclass
class SimScene:
    """The simulator's procedural scene (not :class:`nerase.scene.Scene`, a normalized scene on disk):
    its support frame, renderable surfaces, objects and the support's half extents."""

    frame: SupportFrame
    surfaces: list[Surface]
    objects: list[SceneObject]
    support_half: np.ndarray  # half extents of the support top in x, y

    def object_index(self, k: int) -> int:
        return FIRST_OBJECT + k

    def on_support(self, xy: np.ndarray) -> np.ndarray:
        """Whether plane points (N, 2) lie on the support's top surface."""
        return (np.abs(xy[:, 0]) <= self.support_half[0]) & (np.abs(xy[:, 1]) <= self.support_half[1])


def _object_material(obj: dict, seed: int, index: int, center, rot):
    noise = ValueNoise((seed, 101, index))

    def fn(points, aux):
        coords = mul3(points - center, rot)  # texture moves with the object
        return albedo(obj["texture"], obj["color"], coords, obj["texture_scale"], noise)

    return fn


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _circle(center_xy, radius, n=128) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([center_xy[0] + radius * np.cos(a), center_xy[1] + radius * np.sin(a)], axis=1)


def _load_mesh(obj: dict):
    mesh = o3d.io.read_triangle_mesh(obj["mesh_path"])
    verts = np.asarray(mesh.vertices, float) * obj["mesh_scale"]
    tris = np.asarray(mesh.triangles, np.int64)
    if len(tris) == 0:
        raise InputError(f"{obj['mesh_path']}: object {obj['name']!r}: mesh has no triangles")
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    half = (hi - lo) / 2.0
    verts = verts - (lo + hi) / 2.0  # centred on its box: z in [-half_z, half_z]
    return verts, tris, half


def _build_object(obj: dict, seed: int, k: int) -> tuple[SceneObject, Surface]:
    px, py = obj["position"]
    lift = float(obj.get("elevation", 0.0))  # its base above the support: standing on another object
    rot = rot_z(np.deg2rad(obj["yaw_deg"]))
    if obj.get("mirror"):  # the object's mirror image: its local x reversed (a reflection, det -1)
        rot = rot @ np.diag([-1.0, 1.0, 1.0])
    shape = obj["shape"]
    if shape == "box":
        half = np.asarray(obj["size"], float) / 2.0
        center = np.array([px, py, lift + half[2]])
        prim = BoxPrimitive(center, rot, half)
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half[:2]
        footprint = corners @ rot[:2, :2].T + [px, py]
    elif shape == "cylinder":
        r, hz = float(obj["radius"]), float(obj["height"]) / 2.0
        half = np.array([r, r, hz])
        center = np.array([px, py, lift + hz])
        prim = Cylinder(center, rot, r, hz)
        footprint = _circle((px, py), r)
    elif shape == "sphere":
        r = float(obj["radius"])
        half = np.array([r, r, r])
        center = np.array([px, py, lift + r])
        prim = Sphere(center, r)
        footprint = _circle((px, py), r)
    elif shape == "mesh":
        verts, tris, half = _load_mesh(obj)
        center = np.array([px, py, lift + half[2]])
        world_verts = verts @ rot.T + center
        prim = TriangleMesh(world_verts, tris)
        hull = cv2.convexHull(world_verts[:, :2].astype(np.float32)).reshape(-1, 2)
        footprint = hull.astype(float)
    else:  # the schema forbids it
        raise InputError(f"object {obj['name']!r}: unknown shape {shape!r}")
    area = np.pi * float(half[0]) ** 2 if shape in ("cylinder", "sphere") else _polygon_area(footprint)
    sobj = SceneObject(obj["name"], shape, center, rot, half, footprint, area)
    texture = k if obj.get("texture_seed") is None else int(obj["texture_seed"])
    surf = Surface(obj["name"], "object", prim, _object_material(obj, seed, texture, center, rot), float(obj["specular"]))
    return sobj, surf


def _build_support(sup: dict, seed: int) -> tuple[Surface, np.ndarray]:
    half_xy = np.asarray(sup["size"], float) / 2.0
    noise = ValueNoise((seed, 102))
    side_color = np.asarray(sup["color"]) * 0.55
    if sup["kind"] == "table":
        th = sup["thickness"]
        prim = BoxPrimitive([0.0, 0.0, -th / 2.0], np.eye(3), [half_xy[0], half_xy[1], th / 2.0])
        top_face = 2 * 2 + 1  # +z face
    else:
        prim = Quad([0.0, 0.0, 0.0], np.eye(3), half_xy)
        top_face = 0

    def fn(points, aux):
        out = albedo(sup["texture"], sup["color"], points[:, :2], sup["texture_scale"], noise)
        out[aux != top_face] = side_color
        return out

    return Surface("support", "support", prim, fn), half_xy


def _build_background(bg: dict, sup: dict, seed: int):
    noise = ValueNoise((seed, 103))
    half = bg["size"] / 2.0
    if bg["kind"] == "dome":
        center = np.zeros(3)
        prim = Sphere(center, half, inside=True)

        def fn(points, aux):
            return albedo(bg["texture"], bg["color"], points, bg["texture_scale"], noise)

        return Surface("background", "background", prim, fn)
    # a room: its floor is under the table, or just under the floor-kind support plane
    floor_z = -sup["table_height"] if sup["kind"] == "table" else -1e-3
    room_c = np.array([0.0, 0.0, floor_z + bg["height"] / 2.0])
    room_h = np.array([half, half, bg["height"] / 2.0])
    prim = BoxPrimitive(room_c, np.eye(3), room_h, inside=True)
    floor_noise = ValueNoise((seed, 104))
    floor_face = 2 * 2  # the -z face

    def fn(points, aux):
        out = albedo(bg["texture"], bg["color"], points, bg["texture_scale"], noise)
        floor = aux == floor_face
        if floor.any():
            out[floor] = albedo(bg["floor_texture"], bg["floor_color"], points[floor], bg["floor_texture_scale"],
                                floor_noise)
        return out

    return Surface("background", "background", prim, fn)


def build_scene(spec: dict) -> SimScene:
    """The :class:`SimScene` of a validated spec (see :func:`nerase.sim.spec.load_spec`)."""
    seed = spec["seed"]
    frame = SupportFrame.from_spec(spec["support"])
    bg_surf = _build_background(spec["background"], spec["support"], seed)
    sup_surf, half_xy = _build_support(spec["support"], seed)
    objects, obj_surfs = [], []
    for k, obj in enumerate(spec["objects"]):
        sobj, surf = _build_object(obj, seed, k)
        objects.append(sobj)
        obj_surfs.append(surf)
    return SimScene(frame, [bg_surf, sup_surf, *obj_surfs], objects, half_xy)
