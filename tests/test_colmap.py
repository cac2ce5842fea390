"""Tests of nerase.colmap (model, sfm): COLMAP model reading (conventions), input errors and a real SfM run."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pycolmap
import pytest
from PIL import Image

from nerase.align import pose_errors
from nerase.colmap.model import SUPPORTED_CAMERA_MODELS, reconstruction_to_cameras
from nerase.colmap.sfm import run_sfm
from nerase.io import InputError, read_json

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
FOX = SHARED_DATA / "fox"

W, H = 640, 480
# One camera per supported model: COLMAP parameter lists (principal point in COLMAP pixels).
CAMERAS = {
    "SIMPLE_PINHOLE": [500.0, 320.0, 240.0],
    "PINHOLE": [510.0, 490.0, 330.5, 235.25],
    "SIMPLE_RADIAL": [500.0, 321.0, 241.0, 0.05],
    "RADIAL": [505.0, 318.0, 242.0, 0.04, -0.02],
    "OPENCV": [520.0, 515.0, 322.0, 238.0, 0.06, -0.08, 0.001, -0.002],
    "FULL_OPENCV": [520.0, 515.0, 322.0, 238.0, 0.06, -0.08, 0.001, -0.002, 0.01, 0.002, -0.001, 0.003],
}
EXPECTED_DIST = {
    "SIMPLE_PINHOLE": [0, 0, 0, 0],
    "PINHOLE": [0, 0, 0, 0],
    "SIMPLE_RADIAL": [0.05, 0, 0, 0],
    "RADIAL": [0.04, -0.02, 0, 0],
    "OPENCV": [0.06, -0.08, 0.001, -0.002],
    "FULL_OPENCV": [0.06, -0.08, 0.001, -0.002, 0.01, 0.002, -0.001, 0.003],
}


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (for the test's images.txt)."""
    w = np.sqrt(max(0.0, 1.0 + np.trace(R))) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return np.array([w, x, y, z])


def w2c_for(i: int) -> np.ndarray:
    """A camera at a distinct position looking roughly at the origin."""
    rvec = np.array([0.1 * i, -0.2 + 0.05 * i, 0.3], dtype=np.float64)
    R, _ = cv2.Rodrigues(rvec)
    t = np.array([0.2 * i, -0.1, 4.0 + 0.1 * i])
    w2c = np.eye(4)
    w2c[:3, :3], w2c[:3, 3] = R, t
    return w2c


def write_text_model(folder: Path, cameras: dict[str, list[float]]) -> dict[str, np.ndarray]:
    """Write cameras.txt / images.txt / points3D.txt; image ``<model>.png`` uses camera ``model``."""
    folder.mkdir(parents=True, exist_ok=True)
    cam_lines, img_lines, w2cs = [], [], {}
    for i, (model, params) in enumerate(cameras.items(), start=1):
        cam_lines.append(f"{i} {model} {W} {H} " + " ".join(f"{p:.17g}" for p in params))
        w2c = w2c_for(i)
        q = quat_wxyz(w2c[:3, :3])
        t = w2c[:3, 3]
        name = f"{model.lower()}.png"
        pose = " ".join(f"{v:.17g}" for v in (*q, *t))
        img_lines.append(f"{i} {pose} {i} {name}")
        img_lines.append("100.0 200.0 -1")  # one 2D point without a 3D point
        w2cs[name] = w2c
    (folder / "cameras.txt").write_text("# Camera list\n" + "\n".join(cam_lines) + "\n")
    (folder / "images.txt").write_text("# Image list\n" + "\n".join(img_lines) + "\n")
    (folder / "points3D.txt").write_text("# 3D point list\n")
    return w2cs


def test_reconstruction_to_cameras_conventions(tmp_path):
    w2cs = write_text_model(tmp_path / "model", CAMERAS)
    cams = reconstruction_to_cameras(tmp_path / "model")
    assert [c["name"] for c in cams] == sorted(w2cs)
    rec = pycolmap.Reconstruction(tmp_path / "model")
    rng = np.random.default_rng(0)
    world_pts = rng.uniform(-0.5, 0.5, size=(20, 3))

    for cam in cams:
        model = cam["model"]
        params = CAMERAS[model]
        assert cam["width"] == W and cam["height"] == H
        assert cam["params"] == pytest.approx(params)
        # Principal point: COLMAP pixel centres are at +0.5, OpenCV's at integers.
        if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
            f, cx, cy = params[:3]
            fx = fy = f
        else:
            fx, fy, cx, cy = params[:4]
        np.testing.assert_allclose(cam["K"], [[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1]])
        np.testing.assert_allclose(cam["dist"], EXPECTED_DIST[model])

        # c2w is the inverse of the written world-to-camera pose.
        w2c = w2cs[cam["name"]]
        np.testing.assert_allclose(cam["c2w"] @ w2c, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(cam["c2w"][:3, 3], -w2c[:3, :3].T @ w2c[:3, 3], atol=1e-12)
        np.testing.assert_allclose(cam["c2w"][3], [0, 0, 0, 1])

        # End to end: OpenCV projection with (K, dist, inverse of c2w) equals COLMAP's own
        # projection shifted by half a pixel.
        image = rec.find_image_with_name(cam["name"])
        colmap_px = np.array([image.project_point(p) for p in world_pts]).reshape(-1, 2)
        c2w = cam["c2w"]
        R_w2c = c2w[:3, :3].T
        t_w2c = -R_w2c @ c2w[:3, 3]
        rvec, _ = cv2.Rodrigues(R_w2c)
        cv_px, _ = cv2.projectPoints(world_pts, rvec, t_w2c, cam["K"], np.asarray(cam["dist"]))
        np.testing.assert_allclose(cv_px.reshape(-1, 2), colmap_px - 0.5, atol=1e-6, err_msg=model)


def test_reconstruction_to_cameras_binary_model(tmp_path):
    write_text_model(tmp_path / "text", {"PINHOLE": CAMERAS["PINHOLE"]})
    (tmp_path / "bin").mkdir()
    pycolmap.Reconstruction(tmp_path / "text").write_binary(tmp_path / "bin")
    text, binary = reconstruction_to_cameras(tmp_path / "text"), reconstruction_to_cameras(tmp_path / "bin")
    np.testing.assert_allclose(binary[0]["c2w"], text[0]["c2w"], atol=1e-12)
    np.testing.assert_allclose(binary[0]["K"], text[0]["K"])


def test_reconstruction_to_cameras_unsupported_model(tmp_path):
    write_text_model(tmp_path / "m", {"OPENCV_FISHEYE": [500.0, 500.0, 320.0, 240.0, 0.1, 0.0, 0.0, 0.0]})
    with pytest.raises(InputError, match="OPENCV_FISHEYE is not supported"):
        reconstruction_to_cameras(tmp_path / "m")


def test_reconstruction_to_cameras_missing_folder(tmp_path):
    with pytest.raises(InputError, match="not found"):
        reconstruction_to_cameras(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="empty"):
        reconstruction_to_cameras(tmp_path / "empty")


def _noise_images(folder: Path, n: int, *, flat: bool = False) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(n):
        if flat:
            arr = np.full((120, 160, 3), 128, np.uint8)
        else:
            arr = rng.integers(0, 255, size=(120, 160, 3), dtype=np.uint8)
        Image.fromarray(arr).save(folder / f"{i:04d}.png")


def test_run_sfm_needs_three_images(tmp_path):
    _noise_images(tmp_path / "two", 2)
    with pytest.raises(InputError, match=r"two.*at least 3 images, found 2"):
        run_sfm(tmp_path / "two", tmp_path / "work")
    with pytest.raises(InputError, match="not found"):
        run_sfm(tmp_path / "missing", tmp_path / "work")


def test_run_sfm_missing_listed_image(tmp_path):
    _noise_images(tmp_path / "imgs", 3)
    with pytest.raises(InputError, match="1 listed image.*nope.png"):
        run_sfm(tmp_path / "imgs", tmp_path / "work", image_names=["0000.png", "0001.png", "nope.png"])


def test_run_sfm_bad_options(tmp_path):
    _noise_images(tmp_path / "imgs", 3)
    with pytest.raises(ValueError, match="camera_model"):
        run_sfm(tmp_path / "imgs", tmp_path / "work", camera_model="FOV")
    with pytest.raises(ValueError, match="matcher"):
        run_sfm(tmp_path / "imgs", tmp_path / "work", matcher="vocabtree")


def test_run_sfm_nothing_registered(tmp_path):
    _noise_images(tmp_path / "flat", 4, flat=True)  # no texture: no features, no matches
    with pytest.raises(InputError, match="flat.*could not reconstruct"):
        run_sfm(tmp_path / "flat", tmp_path / "work")
    assert not (tmp_path / "work" / "model").exists()


def test_supported_models_listed():
    assert set(SUPPORTED_CAMERA_MODELS) == set(CAMERAS)


# --- real data --------------------------------------------------------------------------------

FOX_SUBSET = 12
# Measured on this subset (first 12 images, 270x480): 12/12 registered, rotation
# error mean 1.2 / max 1.5 deg, position error max 0.3 % of the path extent.  About 0.65 deg of
# the rotation error is a constant offset: COLMAP keeps the principal point at the image centre
# while the reference's is 15 px (full resolution) off it.  Thresholds leave a 2-3x margin.
MAX_ROTATION_DEG = 3.5
MAX_POSITION_FRAC = 0.01


@pytest.mark.shared
def test_run_sfm_on_fox_subset(tmp_path):
    if not (FOX / "transforms.json").is_file() or not (FOX / "images").is_dir():
        pytest.skip(f"{FOX} not available")
    meta = read_json(FOX / "transforms.json")
    ref = {Path(f["file_path"]).name: np.asarray(f["transform_matrix"], float) for f in meta["frames"]}
    names = sorted(p.name for p in (FOX / "images").glob("*.jpg") if p.name in ref)[:FOX_SUBSET]
    assert len(names) == FOX_SUBSET
    image_dir = tmp_path / "images"
    image_dir.mkdir()
    for name in names:
        with Image.open(FOX / "images" / name) as im:
            im.convert("RGB").resize((270, 480), Image.Resampling.BICUBIC).save(image_dir / name, quality=95)

    result = run_sfm(image_dir, tmp_path / "work", num_threads=2, seed=0)
    assert result.num_images == FOX_SUBSET
    assert result.num_registered >= FOX_SUBSET - 2
    assert set(result.registered) <= set(names)
    assert (result.model_dir / "cameras.txt").is_file() and (result.model_dir / "images.txt").is_file()
    assert result.mean_reprojection_error < 1.5
    assert set(result.timings) == {"features_s", "matching_s", "mapping_s", "total_s"}

    cams = reconstruction_to_cameras(result.model_dir)
    assert [c["name"] for c in cams] == result.registered
    assert (cams[0]["width"], cams[0]["height"]) == (270, 480)
    # Focal length agrees with the reference calibration (1375.5 px at 1080 wide) within 10 %.
    assert cams[0]["K"][0, 0] * 4 == pytest.approx(meta["fl_x"], rel=0.1)

    gl_to_cv = np.diag([1.0, -1.0, -1.0, 1.0])
    est = np.stack([c["c2w"] for c in cams])
    refs = np.stack([ref[c["name"]] @ gl_to_cv for c in cams])
    err = pose_errors(est, refs)
    assert err["rotation_deg"]["max"] < MAX_ROTATION_DEG, err["rotation_deg"]
    assert err["position_frac"]["max"] < MAX_POSITION_FRAC, err["position_frac"]

    # Repeatable, and independent of the extraction/matching thread count.
    again = run_sfm(image_dir, tmp_path / "work2", num_threads=1, seed=0)
    cams2 = reconstruction_to_cameras(again.model_dir)
    assert [c["name"] for c in cams2] == [c["name"] for c in cams]
    np.testing.assert_array_equal(np.stack([c["c2w"] for c in cams2]), est)
