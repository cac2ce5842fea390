"""The simulator's truth of an edit (:class:`nerase.placement.Edit`): the spec with the edited
object moved, turned, mirrored, copied or taken away, rendered from any cameras.

The edit's placements are taken about the object's TRUE centre (its box centre) and the support's
true normal, so an edited field, whose placements come from the isolated object and the fitted
plane, is scored with its estimates' errors included.
"""

from __future__ import annotations

import copy

import numpy as np

from nerase.io import InputError
from nerase.placement import Edit
from nerase.sim.render import look_at_center, render_views
from nerase.sim.scene import build_scene

#: how far (m, rad) an edited placement may leave the support's plane and upright pose
ON_PLANE_TOL = 1e-6


def edited_spec(spec: dict, name: str, edit: Edit) -> tuple[dict, list[str]]:
    """``spec`` (validated) with ``edit`` applied to its object ``name``, and the names of the
    object's copies in it (none for a removal; a duplicate's copy is ``NAME_copy``)."""
    names = [o["name"] for o in spec["objects"]]
    if name not in names:
        raise InputError(f"edit {edit.name}: the simulator spec {spec['name']!r} has no object {name!r} "
                         f"(it has {', '.join(names)})")
    k = names.index(name)
    scene = build_scene(spec)
    frame, obj = scene.frame, scene.objects[k]
    world_from_local = frame.matrix
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = obj.rot, obj.center
    mats, _ = edit.matrices(frame.point(obj.center), frame.rot[:, 2], where=f"{spec['name']}: ")
    out = copy.deepcopy(spec)
    # the cameras look where they did (by default at the objects' mean centre, which the edit moves)
    out["path"]["look_at"] = look_at_center(spec, scene).tolist()
    # every object keeps its texture: the noise follows the place in the list, which the edit shifts
    for j, o in enumerate(out["objects"]):
        if o.get("texture_seed") is None:
            o["texture_seed"] = j
    entry = out["objects"].pop(k)
    placed = []
    for j, m in enumerate(mats):
        local = np.linalg.inv(world_from_local) @ m @ world_from_local @ pose
        rot, center = local[:3, :3], local[:3, 3]
        if np.abs(rot[:, 2] - [0.0, 0.0, 1.0]).max() > ON_PLANE_TOL or abs(center[2] - obj.center[2]) > ON_PLANE_TOL:
            raise InputError(f"edit {edit.name}: the placement leaves the support plane")
        mirrored = bool(np.linalg.det(rot) < 0)
        upright = rot @ np.diag([-1.0, 1.0, 1.0]) if mirrored else rot
        new = {**copy.deepcopy(entry), "position": [float(center[0]), float(center[1])],
               "yaw_deg": float(np.rad2deg(np.arctan2(upright[1, 0], upright[0, 0]))), "mirror": mirrored}
        if j:
            new["name"] = f"{name}_copy" if j == 1 else f"{name}_copy{j}"
            if new["name"] in names:
                raise InputError(f"edit {edit.name}: the copy's name {new['name']!r} is taken in {spec['name']!r}")
        placed.append(new)
    out["objects"][k:k] = placed
    return out, [p["name"] for p in placed]


def edit_truth(spec: dict, name: str, edit: Edit, poses_world: list[np.ndarray],
               old: list[np.ndarray] | None = None) -> list[dict[str, np.ndarray]]:
    """The edited scene seen from ``poses_world``: per pose ``rgb`` (8-bit), ``old`` (the object's
    pixels before the edit: rendered, or ``old`` when given, e.g. the capture's truth masks) and
    ``new`` (its copies' pixels after it), both bool."""
    edited, copies = edited_spec(spec, name, edit)
    if old is None:
        old = [v["masks"][name] for v in render_views(spec, poses_world)]
    after = render_views(edited, poses_world)
    out = []
    for o, a in zip(old, after, strict=True):
        new = np.zeros(a["rgb"].shape[:2], bool)
        for c in copies:
            new |= a["masks"][c]
        out.append({"rgb": a["rgb"], "old": np.asarray(o, bool), "new": new})
    return out
