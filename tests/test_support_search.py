"""The support plane found in 3D around the object (nerase.geometry.support_search): the plane the
object touches among the surfaces next to it, on synthetic point clouds (a box on the end of a
bench above the ground, a plaque on a wall, a ball on a floor) and in the geometry step."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from nerase.geometry.plane import PlaneFit
from nerase.geometry.support_search import candidate_planes, contact, object_radius


def _sheet(n: int, origin, u, v, lo, hi, noise: float = 0.002) -> np.ndarray:
    # each sheet seeded by its own arguments: the same points whatever the tests run, in any order
    rng = np.random.default_rng([n, *np.round(np.asarray([*origin, *u, *v, *lo, *hi]) * 1000).astype(int) % 9973])
    a = rng.uniform(lo[0], hi[0], n)
    b = rng.uniform(lo[1], hi[1], n)
    normal = np.cross(u, v)
    return np.asarray(origin) + a[:, None] * np.asarray(u) + b[:, None] * np.asarray(v) + rng.normal(0, noise, (n, 1)) * normal


def _box_surface(center, half, n: int = 1500, faces=("top", "front", "right")) -> np.ndarray:
    """Visible faces of a box (the cameras in front, -y, a little above)."""
    c, h = np.asarray(center, float), np.asarray(half, float)
    out = []
    if "top" in faces:
        out.append(_sheet(n // 3, c + [0, 0, h[2]], [1, 0, 0], [0, 1, 0], -h[:2], h[:2]))
    if "front" in faces:
        out.append(_sheet(n // 3, c + [0, -h[1], 0], [1, 0, 0], [0, 0, 1], [-h[0], -h[2]], [h[0], h[2]]))
    if "right" in faces:
        out.append(_sheet(n // 3, c + [h[0], 0, 0], [0, 1, 0], [0, 0, 1], [-h[1], -h[2]], [h[1], h[2]]))
    return np.concatenate(out)


def _angle(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(np.dot(a, b)), 0.0, 1.0))))


def _choose(ring, obj, toward):
    radius = object_radius(obj)
    cands = candidate_planes(ring, obj, radius, np.asarray(toward, float))
    touching = [c for c in cands if c.contact.touches]
    return cands, (min(touching, key=lambda c: abs(c.contact.lowest)) if touching else None)


def test_the_box_on_the_end_of_a_bench_stands_on_the_bench_top_not_the_ground_or_the_front_face() -> None:
    """The ring next to a box on the end of a bench 0.45 high holds the bench top, the bench's front
    face, the ground in front and beside it, and the hedge behind: four planes. The box stands on
    the top; the ground is far below it, the front face has the box behind it, the hedge does not
    meet it."""
    obj = _box_surface([0.47, 0.0, 0.1], [0.11, 0.09, 0.1])
    ring = np.concatenate([
        _sheet(900, [0, 0, 0], [1, 0, 0], [0, 1, 0], [0.25, -0.2], [0.6, 0.2]),        # bench top
        _sheet(700, [0, -0.2, 0], [1, 0, 0], [0, 0, 1], [0.25, -0.45], [0.6, 0.0]),    # its front face
        _sheet(900, [0, 0, -0.45], [1, 0, 0], [0, 1, 0], [0.1, -0.6], [0.9, -0.2]),    # the ground in front
        _sheet(500, [0, 0, -0.45], [1, 0, 0], [0, 1, 0], [0.6, -0.2], [0.9, 0.3]),     # and beside the end
        _sheet(600, [0, 0.5, 0], [1, 0, 0], [0, 0, 1], [0.2, 0.0], [0.8, 0.5]),        # a hedge behind
    ])
    # only what lies within one object radius of the box is the ring (ring_points does this in 3D)
    from scipy.spatial import cKDTree
    d, _ = cKDTree(obj).query(ring)
    ring = ring[d <= object_radius(obj)]
    cands, best = _choose(ring, obj, toward=[0.45, -1.0, 0.3])
    normals = [c.plane.normal for c in cands]
    assert any(_angle(n, [0, 1, 0]) < 2 for n in normals), "the front face is a candidate"
    assert best is not None and _angle(best.plane.normal, [0, 0, 1]) < 1.0 and abs(best.plane.offset) < 0.01
    assert best.plane.normal[2] > 0  # toward the cameras, above the bench
    front = next(c for c in cands if _angle(c.plane.normal, [0, 1, 0]) < 2)
    assert not front.contact.touches and front.contact.behind > 0.5  # the box is behind the front face
    # the ground plane, had a fit found it, is several object radii below the box: no contact
    ground = PlaneFit(np.array([0.0, 0.0, 1.0]), 0.45, 0.0, 1.0, 1.0, 3)
    meets = contact(ground, obj, object_radius(obj))
    assert not meets.touches and meets.lowest > 2.0


def test_a_plaque_hangs_from_its_wall_and_a_ball_touches_its_floor() -> None:
    # a plaque 4 cm thick on a wall x = 0, seen from +x; a shelf below it that does not meet it
    plaque = np.concatenate([  # its front face 4 cm off the wall and its top edge
        _sheet(300, [0.04, 0, 1.2], [0, 1, 0], [0, 0, 1], [-0.12, -0.09], [0.12, 0.09]),
        _sheet(100, [0.0, 0, 1.29], [1, 0, 0], [0, 1, 0], [0.005, -0.12], [0.04, 0.12])])
    wall = _sheet(1500, [0, 0, 1.2], [0, 1, 0], [0, 0, 1], [-0.3, -0.25], [0.3, 0.25])
    cands, best = _choose(wall, plaque, toward=[1.5, 0.0, 1.3])
    assert best is not None and _angle(best.plane.normal, [1, 0, 0]) < 1.0 and best.plane.normal[0] > 0
    # a ball of radius 0.1 on the floor, seen from above: its lowest visible points are well above
    # the contact point, yet the floor is its support
    rng = np.random.default_rng(5)
    a = rng.uniform(0, 2 * np.pi, 3000)
    el = rng.uniform(np.radians(-20), np.radians(90), 3000)
    ball = np.stack([0.1 * np.cos(el) * np.cos(a), 0.1 * np.cos(el) * np.sin(a), 0.1 + 0.1 * np.sin(el)], 1)
    floor = _sheet(2000, [0, 0, 0], [1, 0, 0], [0, 1, 0], [-0.2, -0.2], [0.2, 0.2])
    floor = floor[np.hypot(floor[:, 0], floor[:, 1]) > 0.05]
    cands, best = _choose(floor, ball, toward=[0.0, -0.8, 0.6])
    assert best is not None and _angle(best.plane.normal, [0, 0, 1]) < 1.0 and best.contact.lowest > 0.1


def _bench(tmp_path: Path, frames: int, width: int, height: int):
    """config/sim/ff_bench.yaml small, imported, its true masks in ``tmp_path/masks``: the scene,
    the masks folder and the true support normal."""
    from tiny_scene import simulate_and_import

    from nerase.sim.spec import load_spec

    spec = load_spec(Path(__file__).resolve().parents[1] / "config" / "sim" / "ff_bench.yaml")
    spec.update(frames=frames, free_sweep=None)
    spec["image"].update(width=width, height=height)
    scene = simulate_and_import(tmp_path, spec, "bench")
    masks = tmp_path / "masks"
    masks.mkdir()
    for f in scene.frames:
        (masks / f"{f.name}.png").write_bytes((tmp_path / "gt" / "masks" / "box" / f"{f.name}.png").read_bytes())
    return scene, masks, json.loads((tmp_path / "gt" / "scene.json").read_text())["plane"]["normal"]


def test_the_geometry_step_searches_around_the_object_when_the_side_regions_give_a_plane_it_does_not_touch(
        tmp_path: Path, monkeypatch) -> None:
    """A forward-facing capture of a box on the end of a bench (config/sim/ff_bench.yaml, small):
    where the side-region fit gives the ground below the bench (as it may where the side region
    shows the bench's front and the ground), the step says so and takes the bench top found around
    the object in 3D, within a degree of the truth; plane.json records how."""
    import nerase.steps.geometry as step
    from nerase.geometry.plane import fit_plane

    scene, masks, truth = _bench(tmp_path, frames=10, width=96, height=72)

    def ground(points):  # the side regions' fit, moved down to the ground 0.45 m below
        p = fit_plane(points)
        return PlaneFit(p.normal, p.offset + np.sign(p.normal[2]) * 0.45 * scene.scale, p.inlier_residual,
                        p.inlier_fraction, p.confidence, p.n_points)

    monkeypatch.setattr(step, "fit_plane", ground)
    step.removal_geometry(scene.root, masks, tmp_path / "geo")
    rec = json.loads((tmp_path / "geo" / "plane.json").read_text())
    assert rec["search"] == "around the object in 3D" and "does not touch the object" in rec["side_regions"]
    assert rec["contact"]["touches"] and len(rec["candidates"]) >= 1
    assert _angle(rec["world"]["normal"], truth) < 1.0
    assert json.loads((tmp_path / "geo" / "box.json").read_text())["object_depth_inside"] > 0.9
    monkeypatch.undo()
    step.removal_geometry(scene.root, masks, tmp_path / "geo2")
    rec = json.loads((tmp_path / "geo2" / "plane.json").read_text())
    assert rec["search"] == "side regions" and rec["contact"]["touches"]
    assert _angle(rec["world"]["normal"], truth) < 1.0


@pytest.mark.parametrize("where", ["bench top", "box front"])
def test_a_clicked_plane_is_fitted_to_the_depth_of_the_region_the_clicks_span(tmp_path: Path, where) -> None:
    """Three clicks on the bench top give the bench top, agreeing with the plane through the
    clicks; one of them on the box's front instead tilts the plane through the clicks, but the
    region they span is mostly bench (the box's mask is left out): the fit is the bench top again
    and the disagreement is reported."""
    from nerase.steps.geometry import removal_geometry

    scene, masks, truth = _bench(tmp_path, frames=6, width=128, height=96)
    bench = [[4, 92], [80, 92], [10, 66]]  # the bench top in frame 0 (the box spans x 36-95, y 26-82)
    points = bench if where == "bench top" else [bench[0], bench[1], [60, 50]]
    removal_geometry(scene.root, masks, tmp_path / "geo", plane_mode={"frame": scene.names[0], "points": points})
    rec = json.loads((tmp_path / "geo" / "plane.json").read_text())
    assert rec["mode"] == "clicked" and rec["search"] == "clicked" and rec["region_points"] > 100
    assert _angle(rec["world"]["normal"], truth) < 1.5
    through = _angle(rec["through_clicks"]["normal"], truth)
    if where == "bench top":
        assert rec["disagreement_deg"] < 2.0 and through < 2.0
    else:
        assert rec["disagreement_deg"] > 10.0 and through > 10.0


def test_a_box_that_misses_the_object_is_reported(tmp_path: Path, caplog) -> None:
    """The geometry step's box check: the share of the object's depth points inside the box; a box
    moved off the object by its own width holds few of them, and the log says it misses."""
    import cv2
    from tiny_scene import red_box_spec, simulate_and_import

    from nerase.geometry.records import load_boxes
    from nerase.geometry.support_search import object_points
    from nerase.rays import Box
    from nerase.scene import load_masks
    from nerase.steps.geometry import box_holds_object, removal_geometry

    scene = simulate_and_import(tmp_path, red_box_spec(frames=6, size=(64, 48)), "hold")
    folder = tmp_path / "masks"
    folder.mkdir()
    for i, f in enumerate(scene.frames):
        cv2.imwrite(str(folder / f"{f.name}.png"), scene.mask(i).astype(np.uint8) * 255)
    removal_geometry(scene.root, folder, tmp_path / "geo")
    box = load_boxes(tmp_path / "geo" / "box.json")[0]
    masks = load_masks(scene, folder)
    obj = object_points(scene, masks, "sensor")
    assert box_holds_object(obj, [box], 0.0) > 0.9
    moved = Box(np.asarray(box.center) + 2.0 * np.asarray(box.half_extents)[1] * np.asarray(box.axes)[1], box.axes,
                box.half_extents)  # by its own width along its shorter side
    with caplog.at_level("WARNING", logger="nerase.geometry"):
        assert box_holds_object(obj, [moved], 0.0) < 0.5
    assert "misses the object" in caplog.text
