"""Depth from the COLMAP model a capture ships (depth_estimation method colmap): reading a full
model and a bare points3D.txt, aligning it, the depth at the observing pixels, and the refusals."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tiny_scene import simulate_and_import, tiny_spec

from nerase.camera import lift_depth, project_points
from nerase.colmap.points import find_model_points, read_model_points
from nerase.depth.model_points import MAX_OFFSET_PX, model_point_depths
from nerase.depth.neighbours import cameras_of
from nerase.io import InputError, read_json, write_json
from nerase.scene import Scene
from nerase.steps.depth import estimate_scene_depth

RNG = np.random.default_rng(5)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """A tiny simulated capture with depth (its truth) and its scene, all frames training frames."""
    root = tmp_path_factory.mktemp("model")
    scene = simulate_and_import(root, tiny_spec("pts", frames=10, size=(96, 72)), "pts")
    return root, scene


def surface_points(scene: Scene, n_per_frame: int = 60) -> np.ndarray:
    """World points on the true surfaces (lifted from the capture's exact depth)."""
    pts = []
    for i, f in enumerate(scene.frames):
        d = scene.depth(i)
        vs, us = np.nonzero(d > 0)
        pick = RNG.choice(len(vs), n_per_frame, replace=False)
        K = f.K
        pts.append(lift_depth(d[vs[pick], us[pick]], K, f.c2w_world, us[pick].astype(float), vs[pick].astype(float)))
    return np.concatenate(pts)


def observations(scene: Scene, pts: np.ndarray) -> list[list[tuple[int, float, float]]]:
    """Per point, the frames that see it (in front, inside, not hidden: the exact depth agrees)."""
    obs = [[] for _ in pts]
    for i, f in enumerate(scene.frames):
        uv, z = project_points(pts, f.K, f.c2w_world)
        d = scene.depth(i)
        for k, ((u, v), zz) in enumerate(zip(uv, z, strict=True)):
            iu, iv = int(round(u)), int(round(v))
            if zz > 0 and 0 <= iu < f.width and 0 <= iv < f.height and abs(d[iv, iu] - zz) < 0.01 * zz:
                obs[k].append((i, u, v))
    return obs


def write_full_model(folder: Path, scene: Scene, pts: np.ndarray, obs, sim, jitter_centres: float = 0.0,
                     k1: float = 0.0) -> None:
    """A COLMAP text model of the capture in a world ``x' = s R x + t`` of the scene's source world;
    with ``k1`` a SIMPLE_RADIAL camera whose keypoints are the projections distorted by it (the
    scene's photos being the undistorted ones)."""
    s, R, t = sim
    folder.mkdir(parents=True)
    f0 = scene.frames[0]
    fx, fy, cx, cy = f0.K[0, 0], f0.K[1, 1], f0.K[0, 2] + 0.5, f0.K[1, 2] + 0.5
    if k1:
        assert fx == fy
        (folder / "cameras.txt").write_text(f"1 SIMPLE_RADIAL {f0.width} {f0.height} {fx:.17g} {cx:.17g} {cy:.17g} {k1:.17g}\n")
    else:
        (folder / "cameras.txt").write_text(f"1 PINHOLE {f0.width} {f0.height} {fx:.17g} {fy:.17g} {cx:.17g} {cy:.17g}\n")

    def distort(u: float, v: float) -> tuple[float, float]:
        x, y = (u - cx) / fx, (v - cy) / fy
        g = 1.0 + k1 * (x * x + y * y)
        return fx * x * g + cx, fy * y * g + cy

    per_image: list[list[tuple[float, float, int]]] = [[] for _ in scene.frames]
    tracks = []
    for k, o in enumerate(obs):
        tr = []
        for i, u, v in o:
            tr.append((i + 1, len(per_image[i])))
            per_image[i].append((*distort(u + 0.5, v + 0.5), k + 1))
        tracks.append(tr)
    lines = []
    for i, f in enumerate(scene.frames):
        c2w = f.c2w_world.copy()
        c2w[:3, :3] = R @ c2w[:3, :3]
        c2w[:3, 3] = s * R @ c2w[:3, 3] + t + jitter_centres * RNG.normal(size=3)
        w2c = np.linalg.inv(c2w)
        x, y, z, w = Rotation.from_matrix(w2c[:3, :3]).as_quat()
        pose = " ".join(f"{float(a):.17g}" for a in (w, x, y, z, *w2c[:3, 3]))
        lines.append(f"{i + 1} {pose} 1 {f.name}.png")
        lines.append(" ".join(f"{u:.17g} {v:.17g} {pid}" for u, v, pid in per_image[i]))
    (folder / "images.txt").write_text("\n".join(lines) + "\n")
    xyz = s * pts @ R.T + t
    (folder / "points3D.txt").write_text("".join(
        f"{k + 1} {x:.17g} {y:.17g} {z:.17g} 128 128 128 0.5 " + " ".join(f"{a} {b}" for a, b in tr) + "\n"
        for k, ((x, y, z), tr) in enumerate(zip(xyz, tracks, strict=True)) if tr))


def depth_errors(scene: Scene, out: Path) -> tuple[float, int]:
    rel, n = [], 0
    for i, f in enumerate(scene.frames):
        est, true = np.load(out / "depth" / f"{f.name}.npy"), scene.depth(i)
        ok = est > 0
        n += int(ok.sum())
        rel.append(np.abs(est[ok] - true[ok]) / true[ok])
    return float(np.median(np.concatenate(rel))), n


def test_full_model_in_another_world_gives_the_true_depth_at_its_keypoints(capture, tmp_path) -> None:
    """A full model whose world is a similarity of the scene's (scale 3, turned, moved; as
    nerfstudio's exports are of COLMAP's) is aligned by its camera centres; each observation gives
    its photo the true depth at the keypoint (the keypoints are the exact projections, so only
    rounding to the pixel is left)."""
    root, scene = capture
    pts = surface_points(scene)
    obs = observations(scene, pts)
    sim = (3.0, Rotation.from_euler("xyz", [20, -35, 110], degrees=True).as_matrix(), np.array([5.0, -2.0, 40.0]))
    write_full_model(tmp_path / "model", scene, pts, obs, sim)
    rep = estimate_scene_depth(scene.root, tmp_path / "d", tmp_path / "s.png", {"method": "colmap",
                                                                                 "model": str(tmp_path / "model")})
    m = rep["model"]
    assert m["alignment"]["rms_rel"] < 1e-9 and abs(m["alignment"]["scale"] - 1 / 3) < 1e-9
    assert m["behind_or_outside"] == 0 and m["off_keypoint"] == 0
    assert m["used"] == m["observations"] - m["track_or_error"] > 0.9 * sum(len(o) for o in obs)
    med, n = depth_errors(scene, tmp_path / "d")
    assert med < 0.01 and n > 0.5 * m["used"], (med, n)
    # a distorted camera: the keypoints are undistorted before use (k1 = 0.1 moves them up to ~2.5 px)
    write_full_model(tmp_path / "radial", scene, pts, obs, sim, k1=0.1)
    rep = estimate_scene_depth(scene.root, tmp_path / "dr", tmp_path / "sr.png", {"method": "colmap",
                                                                                   "model": str(tmp_path / "radial")})
    assert rep["model"]["off_keypoint"] == 0 and rep["model"]["used"] == m["used"]
    assert depth_errors(scene, tmp_path / "dr") == depth_errors(scene, tmp_path / "d")
    # camera centres of other poses: refused, naming the model
    write_full_model(tmp_path / "other", scene, pts, obs, sim, jitter_centres=0.3)
    with pytest.raises(InputError, match=r"other: the model's camera centres align to the scene's only to"):
        estimate_scene_depth(scene.root, tmp_path / "d2", tmp_path / "s2.png", {"method": "colmap",
                                                                                "model": str(tmp_path / "other")})
    assert not (tmp_path / "d2").exists()


def test_bare_points_file_numbered_in_name_order(capture, tmp_path) -> None:
    """LLFF's bare points3D.txt (no images file): ids 1, 2, ... are the photos in name order. Found
    in the capture folder without any option; numbered otherwise (here reversed) its points land
    behind or outside the photos said to see them, and the step refuses."""
    root, scene = capture
    pts = surface_points(scene)
    obs = observations(scene, pts)
    order = np.argsort([f.name for f in scene.frames])
    rank = {int(i): r + 1 for r, i in enumerate(order)}
    # an LLFF-like capture: the photos alone in their folder (the simulator's holds depth and masks too)
    shutil.copytree(scene.root, tmp_path / "scene")
    source = tmp_path / "llff"
    (source / "images").mkdir(parents=True)
    meta = read_json(tmp_path / "scene" / "cameras.json")
    for f in meta["frames"]:
        shutil.copy(f["source_image"], source / "images" / Path(f["source_image"]).name)
        f["source_image"] = str(source / "images" / Path(f["source_image"]).name)
    meta["source"] = str(source)
    write_json(tmp_path / "scene" / "cameras.json", meta)
    scene = Scene(tmp_path / "scene")

    def write(path: Path, ids) -> None:
        path.write_text("# 3D point list\n" + "".join(
            f"{k + 1} {x:.17g} {y:.17g} {z:.17g} 1 2 3 0.4 " + " ".join(f"{ids[i]} 0" for i, _, _ in o) + "\n"
            for k, ((x, y, z), o) in enumerate(zip(pts, obs, strict=True)) if o))

    write(source / "points3D.txt", rank)
    assert find_model_points(source) == source / "points3D.txt"
    mp = read_model_points(source / "points3D.txt")
    assert not mp.named and np.isnan(mp.obs_uv).all() and mp.track_lengths().max() >= 3
    rep = estimate_scene_depth(scene.root, tmp_path / "d", tmp_path / "s.png", {"method": "colmap"})
    assert rep["model"]["observations_seen_share"] == 1.0
    med, n = depth_errors(scene, tmp_path / "d")
    assert med < 0.01 and n > 100, (med, n)
    # a photo in the folder the scene does not hold: the numbering would be off, refused
    shutil.copy(next((source / "images").iterdir()), source / "images" / "aaa_extra.png")
    with pytest.raises(InputError, match=r"the scene holds 10 of the 11 photos in .*images; COLMAP's numbering"):
        estimate_scene_depth(scene.root, tmp_path / "d1", tmp_path / "s1.png", {"method": "colmap"})
    (source / "images" / "aaa_extra.png").unlink()
    write(source / "points3D.txt", {i: len(scene) + 1 - r for i, r in rank.items()})
    with pytest.raises(InputError, match=r"observations of the training photos project in front of .*name order"):
        estimate_scene_depth(scene.root, tmp_path / "d2", tmp_path / "s2.png", {"method": "colmap"})
    (source / "points3D.txt").unlink()
    with pytest.raises(InputError, match=r"points3D.bin: a bare points file must be COLMAP's text points3D.txt"):
        (source / "points3D.bin").write_bytes(b"\x00\x01")
        estimate_scene_depth(scene.root, tmp_path / "d4", tmp_path / "s4.png", {"method": "colmap", "model": "points3D.bin"})
    with pytest.raises(InputError, match=r"method colmap: no COLMAP model there"):
        estimate_scene_depth(scene.root, tmp_path / "d3", tmp_path / "s3.png", {"method": "colmap"})


def test_model_point_depths_hard_cases(capture) -> None:
    """A keypoint its point does not project onto is dropped; a point seen once or with a large
    error gives nothing; a point behind the camera is counted, not drawn; two points in one pixel:
    the more confident stays; an observation of a photo not among the cameras (-1) is ignored."""
    _, scene = capture
    cams = cameras_of(scene)[:2]
    f = scene.frames[0]
    z = np.array([0.5, 0.5, 0.6, 0.5, 0.7])
    uvs = np.array([[20.0, 30.0], [40.0, 30.0], [40.2, 30.1], [60.0, 10.0], [70.0, 50.0]])
    xyz = lift_depth(z, f.K, f.c2w, uvs[:, 0], uvs[:, 1])
    xyz[3] = f.c2w[:3, 3] - 0.5 * f.c2w[:3, 2]  # behind camera 0
    error = np.array([0.1, 0.1, 1.5, 0.1, 3.0])
    # every point seen by both cameras (the second one's keypoints unknown), one photo not given
    obs_point = np.array([0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 0])
    obs_frame = np.array([0, 1, 0, 1, 0, 1, 0, 1, 0, 1, -1])
    kp = np.full((len(obs_point), 2), np.nan)
    kp[0] = uvs[0] + [MAX_OFFSET_PX + 1, 0]  # point 0's keypoint in camera 0 is elsewhere
    depths, confs, counts = model_point_depths(cams, xyz, error, obs_point, obs_frame, kp)
    d = depths[0]
    assert d[30, 20] == 0 and counts["off_keypoint"] == 1
    assert d[30, 40] == pytest.approx(0.5, rel=1e-6)  # point 1 (error 0.1) beats point 2 (error 1.5) in the pixel
    assert d[50, 70] == 0 and counts["track_or_error"] >= 1  # error 3 px > MAX_ERROR_PX
    assert counts["behind_or_outside"] >= 1 and counts["observations"] == 10
    assert np.all((confs[0] > 0) == (d > 0)) and confs[0].max() <= 1.0
