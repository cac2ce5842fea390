"""Importers: every format lands in one camera convention, and bad input gets clear errors."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from capture_factory import (
    POINTS,
    K_matrix,
    cameras,
    depth_map,
    dot_centroids,
    project,
    write_colmap,
    write_llff,
    write_polycam,
    write_rgbd,
    write_transforms,
)
from PIL import Image

from nerase.colmap.sfm import sfm_image_names
from nerase.importers import detect_format, import_scene, sfm_image_dir
from nerase.io import InputError, list_images
from nerase.scene import Scene

K = K_matrix()
LLFF_K = K_matrix(fx=60.0, fy=60.0, cx=64 / 2 - 0.5, cy=48 / 2 - 0.5)  # LLFF's hwf: one focal, centred


def dot_error(scene: Scene, points: np.ndarray = POINTS) -> float:
    """Largest distance (px) between the known points projected by the imported cameras and the dots."""
    pts_n = scene.to_normalized(points)
    worst = 0.0
    for i, f in enumerate(scene.frames):
        uv = project(f.K, f.c2w, pts_n)
        worst = max(worst, float(np.abs(uv - dot_centroids(scene.image(i))).max()))
        # the source-world pose projects the source-world points identically
        np.testing.assert_allclose(project(f.K, f.c2w_world, points), uv, atol=1e-6)
    return worst


def assert_dots_project(scene: Scene, tol_px: float) -> None:
    err = dot_error(scene)
    assert err < tol_px, f"max dot reprojection error {err:.3f} px"


WRITERS = {
    "transforms": (lambda root, cams: write_transforms(root, cams, K), K),
    "llff": (lambda root, cams: write_llff(root, cams, LLFF_K), LLFF_K),
    "colmap": (lambda root, cams: write_colmap(root, cams, K), K),
    "polycam": (lambda root, cams: write_polycam(root, cams, K), K),
    "rgbd": (lambda root, cams: write_rgbd(root, cams, K), K),
}


@pytest.mark.parametrize("fmt", sorted(WRITERS))
def test_format_conventions(tmp_path: Path, fmt: str) -> None:
    write, _ = WRITERS[fmt]
    src = write(tmp_path / "cap", cameras())
    assert detect_format(src) == fmt
    report = import_scene(src, tmp_path / "out", "t", {})
    scene = Scene(tmp_path / "out")
    assert report["frames"] == len(scene) == 5
    assert scene.meta["format"] == fmt
    # jpeg (polycam) blurs the dots slightly
    assert_dots_project(scene, tol_px=0.15 if fmt != "polycam" else 0.3)


@pytest.mark.parametrize("fmt", ["transforms", "rgbd"])
def test_downscale_keeps_conventions(tmp_path: Path, fmt: str) -> None:
    write, _ = WRITERS[fmt]
    src = write(tmp_path / "cap", cameras())
    import_scene(src, tmp_path / "out", "t", {"downscale": 2})
    scene = Scene(tmp_path / "out")
    assert (scene.frames[0].width, scene.frames[0].height) == (32, 24)
    assert_dots_project(scene, tol_px=0.2)


def test_normalization_fits_unit_box_at_world_scale_1e4(tmp_path: Path) -> None:
    cams = cameras(offset=(1e4, -2e4, 5e3))
    src = write_rgbd(tmp_path / "cap", cams, K, plane_z=5e3 - 0.5, points=POINTS + [1e4, -2e4, 5e3])
    import_scene(src, tmp_path / "out", "far", {})
    scene = Scene(tmp_path / "out")
    centres = np.array([f.c2w[:3, 3] for f in scene.frames])
    assert np.all(np.abs(centres) <= 1.0 + 1e-9)
    # float32 storage of normalized poses loses nothing that matters
    back = scene.to_world(centres.astype(np.float32).astype(np.float64))
    np.testing.assert_allclose(back, [c[:3, 3] for c in cams], atol=1e-3)
    assert dot_error(scene, POINTS + [1e4, -2e4, 5e3]) < 0.15


def test_rgbd_depth_is_metric_and_backprojects_onto_the_plane(tmp_path: Path) -> None:
    cams = cameras()
    src = write_rgbd(tmp_path / "cap", cams, K)
    import_scene(src, tmp_path / "out", "d", {})
    scene = Scene(tmp_path / "out")
    assert scene.meta["has_depth"] and scene.meta["has_masks"]
    for i, f in enumerate(scene.frames):
        d = scene.depth(i)
        np.testing.assert_allclose(d, depth_map(K, cams[i]), atol=1e-4)  # 0.1 mm units
        v, u = np.nonzero(d > 0)
        z = d[v, u]
        pc = np.stack([(u - f.K[0, 2]) / f.K[0, 0] * z, (v - f.K[1, 2]) / f.K[1, 1] * z, z], 1)
        pw = pc @ f.c2w_world[:3, :3].T + f.c2w_world[:3, 3]
        assert np.abs(pw[:, 2] + 0.5).max() < 1e-3
        dn = scene.depth(i, normalized=True)
        np.testing.assert_allclose(dn, d * scene.scale, rtol=1e-6)
        assert scene.mask(i)[15, 20] and not scene.mask(i)[0, 0]


def test_polycam_depth_upsampled_and_low_confidence_dropped(tmp_path: Path) -> None:
    cams = cameras()
    src = write_polycam(tmp_path / "cap", cams, K, depth_factor=4)
    import_scene(src, tmp_path / "out", "p", {})
    scene = Scene(tmp_path / "out")
    d = scene.depth(0)
    assert d.shape == (48, 64)
    assert np.all(d[:4] == 0)  # confidence 0 in the first LiDAR row
    truth = depth_map(K, cams[0])
    ok = d > 0
    assert ok.mean() > 0.5
    assert np.median(np.abs(d[ok] - truth[ok]) / truth[ok]) < 0.06  # nearest upsampling of 4x coarser LiDAR depth


def test_polycam_zip_and_unsafe_zip(tmp_path: Path) -> None:
    src = write_polycam(tmp_path / "cap", cameras(), K)
    zpath = tmp_path / "scan.zip"
    with zipfile.ZipFile(zpath, "w") as zf:
        for p in sorted(src.rglob("*")):
            if p.is_file():
                zf.write(p, Path("scan") / p.relative_to(src))
    assert detect_format(zpath) == "polycam"
    import_scene(zpath, tmp_path / "out", "z", {})
    assert len(Scene(tmp_path / "out")) == 5
    assert not list((tmp_path).glob(".polycam-*")), "extraction folder must be cleaned up"

    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("keyframes/cameras/1.json", "{}")
        zf.writestr("../../evil.txt", "x")
        zf.writestr("/abs/path.txt", "x")
    with pytest.raises(InputError, match=r"unsafe paths.*\.\./\.\./evil\.txt"):
        import_scene(bad, tmp_path / "out2", "z", {})
    assert not (tmp_path / "out2").exists()
    assert not (tmp_path.parent / "evil.txt").exists()


def test_transforms_distortion_is_undone(tmp_path: Path) -> None:
    dist = [-0.45, 0.15, 0.002, -0.001]
    cams = cameras()
    src = write_transforms(tmp_path / "cap", cams, K, dist=dist)
    import_scene(src, tmp_path / "out", "u", {})
    assert_dots_project(Scene(tmp_path / "out"), tol_px=0.35)
    # without the coefficients the dots are off: the test can fail
    meta = json.loads((src / "transforms.json").read_text())
    for k in ("k1", "k2", "p1", "p2"):
        meta.pop(k)
    (src / "transforms.json").write_text(json.dumps(meta))
    import_scene(src, tmp_path / "out_nodist", "u", {})
    assert dot_error(Scene(tmp_path / "out_nodist")) > 0.7  # twice the tolerance above


def test_blender_alpha_becomes_mask_and_background(tmp_path: Path) -> None:
    src = write_transforms(tmp_path / "cap", cameras(), K, rgba=True)
    import_scene(src, tmp_path / "out", "b", {"background": "white"})
    scene = Scene(tmp_path / "out")
    assert scene.meta["has_masks"]
    m = scene.mask(0)
    assert not m[:8].any() and m[8:].all()
    assert np.all(scene.image(0)[:8] == 255)


def test_frame_subset_and_holdout(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(n=10), K)
    rep = import_scene(src, tmp_path / "o1", "s", {"holdout": {"every": 4}})
    assert rep["eval_frames"] == ["frame-000000", "frame-000004", "frame-000008"]
    rep = import_scene(src, tmp_path / "o2", "s", {"frames": {"step": 2}, "holdout": {"names": ["frame-000004"]}})
    assert rep["frames"] == 5 and rep["eval_frames"] == ["frame-000004"]
    rep = import_scene(src, tmp_path / "o3", "s", {"holdout": {"pattern": "frame-00000[89]"}})
    assert rep["eval_frames"] == ["frame-000008", "frame-000009"]
    assert Scene(tmp_path / "o3").indices("eval") == [8, 9]
    rep = import_scene(src, tmp_path / "o5", "s", {"holdout": {"first": 3}})  # SPIn-NeRF: the first N
    assert rep["eval_frames"] == ["frame-000000", "frame-000001", "frame-000002"]
    with pytest.raises(InputError, match="no training frame"):
        import_scene(src, tmp_path / "o6", "s", {"holdout": {"first": 10}})
    sub = Scene(tmp_path / "o5").subset([4, 2])
    assert sub.names == ["frame-000004", "frame-000002"] and np.array_equal(sub.image(1), Scene(tmp_path / "o5").image(2))
    with pytest.raises(InputError, match="unknown frames: nope"):
        import_scene(src, tmp_path / "o4", "s", {"frames": {"names": ["nope"]}})


# ---------------------------------------------------------------- bad input, one test per case


def test_missing_images_listed_then_skipped(tmp_path: Path) -> None:
    src = write_transforms(tmp_path / "cap", cameras(n=6), K)
    (src / "images" / "0002.png").unlink()
    (src / "images" / "0004.png").unlink()
    with pytest.raises(InputError, match=r"2 referenced image\(s\) missing[\s\S]*0002\.png[\s\S]*0004\.png"):
        import_scene(src, tmp_path / "out", "m", {})
    assert not (tmp_path / "out").exists()
    rep = import_scene(src, tmp_path / "out", "m", {"skip_missing_images": True})
    assert rep["frames"] == 4 and len(rep["skipped_missing"]) == 2


def test_corrupt_image(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(), K)
    data = (src / "frame-000003.color.png").read_bytes()
    (src / "frame-000003.color.png").write_bytes(data[: len(data) // 3])
    with pytest.raises(InputError, match=r"frame-000003\.color\.png: unreadable or corrupt"):
        import_scene(src, tmp_path / "out", "c", {})
    assert not (tmp_path / "out").exists()


def test_pose_count_mismatch_llff(tmp_path: Path) -> None:
    src = write_llff(tmp_path / "cap", cameras(), LLFF_K)
    pb = np.load(src / "poses_bounds.npy")
    np.save(src / "poses_bounds.npy", pb[:4])
    with pytest.raises(InputError, match="4 poses but 5 images"):
        import_scene(src, tmp_path / "out", "l", {})


def test_pose_count_mismatch_rgbd(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(), K)
    (src / "frame-000002.pose.txt").unlink()
    with pytest.raises(InputError, match=r"5 colour images but 4 poses.*frame-000002"):
        import_scene(src, tmp_path / "out", "r", {})


@pytest.mark.parametrize(
    "bad, message",
    [
        (lambda m: m.__setitem__((0, 3), np.nan), "NaN or inf"),
        (lambda m: m.__setitem__((slice(0, 3), 0), m[:3, 0] * 1.2), "not rigid"),
        (lambda m: m.__setitem__((slice(0, 3), 0), -m[:3, 0]), "not rigid"),  # reflection
    ],
)
def test_bad_pose(tmp_path: Path, bad, message: str) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(), K)
    pose = np.loadtxt(src / "frame-000001.pose.txt")
    bad(pose)
    np.savetxt(src / "frame-000001.pose.txt", pose)
    with pytest.raises(InputError, match=rf"frame-000001\.pose\.txt.*{message}"):
        import_scene(src, tmp_path / "out", "p", {})


def test_non_positive_focal(tmp_path: Path) -> None:
    src = write_transforms(tmp_path / "cap", cameras(), K)
    meta = json.loads((src / "transforms.json").read_text())
    meta["frames"][2]["fl_x"] = 0.0
    (src / "transforms.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match=r"frame 2.*focal length must be positive"):
        import_scene(src, tmp_path / "out", "f", {})


def test_depth_size_mismatch(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(), K)
    cv2.imwrite(str(src / "frame-000004.depth.png"), np.zeros((30, 50), np.uint16))
    with pytest.raises(InputError, match=r"frame-000004\.depth\.png: depth map size 50x30 does not match"):
        import_scene(src, tmp_path / "out", "d", {})


def test_unrecognised_and_empty_folders(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="empty"):
        detect_format(tmp_path / "empty")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "notes.txt").write_text("x")
    with pytest.raises(InputError, match="format not recognised"):
        detect_format(tmp_path / "junk")
    with pytest.raises(InputError, match="does not exist"):
        detect_format(tmp_path / "nowhere")


def test_several_rgbd_sequences_need_a_choice(tmp_path: Path) -> None:
    write_rgbd(tmp_path / "cap" / "a", cameras(), K)
    write_rgbd(tmp_path / "cap" / "b", cameras(n=3), K)
    assert detect_format(tmp_path / "cap") == "rgbd"
    with pytest.raises(InputError, match=r"several RGB-D sequences \(a, b\)"):
        import_scene(tmp_path / "cap", tmp_path / "out", "s", {})
    assert import_scene(tmp_path / "cap", tmp_path / "out", "s", {"sequence": "b"})["frames"] == 3


def test_importers_and_the_colmap_fallback_list_the_same_images(tmp_path: Path) -> None:
    """One listing (nerase.io.list_images): natural order, case-insensitive extensions, .webp too."""
    photos = tmp_path / "photos" / "images"
    photos.mkdir(parents=True)
    for name in ("img10.png", "img2.png", "img1.webp", "IMG3.jpeg", "img02.png", "notes.txt", "img4.WEBP", "img1.JPG"):
        (photos / name).write_bytes(b"x")
    (photos / "img5.png").mkdir()  # a folder is not an image
    # natural order (2 < 10, case-insensitive); names equal under it (img02, img2) by the name itself
    expected = ["img1.JPG", "img1.webp", "img02.png", "img2.png", "IMG3.jpeg", "img4.WEBP", "img10.png"]
    assert detect_format(tmp_path / "photos") == "images"
    image_dir = sfm_image_dir(tmp_path / "photos", "images")
    assert image_dir == photos
    assert [p.name for p in list_images(image_dir)] == expected
    assert sfm_image_names(image_dir) == expected  # what run_sfm enters into the database, in order
    webp_only = tmp_path / "webp"
    webp_only.mkdir()
    for name in ("b.webp", "a.webp", "c.webp"):
        (webp_only / name).write_bytes(b"x")
    assert detect_format(webp_only) == "images"
    assert sfm_image_names(webp_only) == ["a.webp", "b.webp", "c.webp"]


# ---------------------------------------------------------------- test_mask_folder (SPIn-NeRF's test_label)


def _label(w: int, h: int, rows: slice, cols: slice) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    m[rows, cols] = 255
    return m


def test_test_mask_folder_gives_eval_frames_their_masks(tmp_path: Path, caplog) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(n=5), K)  # 64x48, every frame masked at [10:20, 10:30]
    labels = src / "test_label"
    labels.mkdir()
    # frame 0: off-by-one size as SPIn-NeRF ships them (65x49: aspect within ASPECT_TOL), resized on import
    m0 = _label(65, 49, slice(25, 41), slice(30, 56))
    cv2.imwrite(str(labels / "frame-000000.png"), m0)
    # frame 1: the image's size, a "_mask" suffix and an upper-case extension
    m1 = _label(64, 48, slice(2, 8), slice(40, 60))
    cv2.imwrite(str(labels / "frame-000001_mask.PNG"), m1)
    cv2.imwrite(str(labels / "stray.png"), m1)  # matches no held-out frame: a warning
    opts = {"holdout": {"first": 2}, "test_mask_folder": "test_label"}
    with caplog.at_level("WARNING", logger="nerase.import"):
        rep = import_scene(src, tmp_path / "out", "t", opts)
    assert "stray.png" in caplog.text and "match no held-out frame" in caplog.text
    assert rep["eval_frames"] == ["frame-000000", "frame-000001"]
    assert rep["test_masks"] == 2 and rep["test_mask_resized"] == 1
    scene = Scene(tmp_path / "out")
    assert scene.indices("eval") == [0, 1]
    e0, e1 = scene.mask(0), scene.mask(1)
    assert e0.shape == e1.shape == (48, 64)
    np.testing.assert_array_equal(e0, cv2.resize(m0, (64, 48), interpolation=cv2.INTER_NEAREST) > 0)
    np.testing.assert_array_equal(e1, m1 > 0)
    # the content after the resize: the label's rectangle, not the capture's own mask
    assert e0[33, 43] and e0[25, 30] and not e0[15, 20] and not e0[0, 0] and not e0[45, 60]
    assert 15 * 25 <= e0.sum() <= 17 * 27
    assert e1[5, 50] and not e1[15, 20] and e1.sum() == 6 * 20
    # training frames keep the capture's own masks
    own = _label(64, 48, slice(10, 20), slice(10, 30)) > 0
    for i in scene.indices("train"):
        np.testing.assert_array_equal(scene.mask(i), own)


def test_test_masks_named_by_position_and_a_row_taller_import_as_shipped(tmp_path: Path, caplog) -> None:
    """A benchmark's test masks named ``out_00001.png``.. (no frame's name) and a row taller than
    the photos: matched to the held-out frames in natural order (``out_2`` before ``out_10``),
    resized, and both said in the log and the report."""
    src = write_rgbd(tmp_path / "cap", cameras(n=12), K)  # 64x48
    labels = src / "test_label"
    labels.mkdir()
    # eleven held-out frames; a mask's rectangle starts at its own index, so the pairing shows
    for k in range(11):
        cv2.imwrite(str(labels / f"out_{k + 1}.png"), _label(64, 49, slice(2 * k, 2 * k + 4), slice(0, 8)))
    opts = {"holdout": {"first": 11}, "test_mask_folder": "test_label"}
    with caplog.at_level("INFO", logger="nerase.import"):
        rep = import_scene(src, tmp_path / "out", "t", opts)
    assert "matched by position" in caplog.text and "out_2.png -> frame-000001" in caplog.text
    assert "out_10.png -> frame-000009" in caplog.text and "resized to its image" in caplog.text
    assert rep["test_masks"] == 11 and rep["test_mask_resized"] == 11 and rep["test_mask_match"] == "position"
    scene = Scene(tmp_path / "out")
    for i, k in enumerate(scene.indices("eval")):
        m = scene.mask(k)
        rows = np.flatnonzero(m.any(axis=1))
        assert m.shape == (48, 64) and rows[0] == 2 * i, (i, rows)


def test_a_spin_nerf_shaped_folder_imports_without_edits(tmp_path: Path) -> None:
    """SPIn-NeRF's release: LLFF poses, only ``images_4/``, its test masks in
    ``images_4/test_label`` named ``out_00001.png``.. and a row taller than the photos."""
    src = write_llff(tmp_path / "cap", cameras(n=6), LLFF_K)
    (src / "images").rename(src / "images_4")
    labels = src / "images_4" / "test_label"
    labels.mkdir()
    for k in range(2):
        cv2.imwrite(str(labels / f"out_{k + 1:05d}.png"), _label(64, 49, slice(10, 20), slice(10 + k, 30)))
    opts = {"downscale": 4, "holdout": {"first": 2}, "test_mask_folder": "images_4/test_label"}
    rep = import_scene(src, tmp_path / "out", "t", opts)
    assert (rep["frames"], rep["eval"], rep["test_masks"], rep["test_mask_resized"]) == (6, 2, 2, 2)
    assert rep["test_mask_match"] == "position"
    scene = Scene(tmp_path / "out")
    assert [int(np.flatnonzero(scene.mask(i).any(axis=0))[0]) for i in scene.indices("eval")] == [10, 11]


def test_test_masks_by_position_need_one_per_held_out_frame(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(n=5), K)
    (src / "test_label").mkdir()
    for k in range(3):
        cv2.imwrite(str(src / "test_label" / f"out_{k:05d}.png"), _label(64, 48, slice(0, 5), slice(0, 5)))
    with pytest.raises(InputError, match=r"holds 3 mask file\(s\) for 2 held-out frame\(s\)"):
        import_scene(src, tmp_path / "out", "t", {"holdout": {"first": 2}, "test_mask_folder": "test_label"})


@pytest.mark.parametrize(("mask_size", "ok"), [((1008, 576), True), ((1008, 567), True), ((1020, 567), True),
                                               ((1008, 580), False), ((980, 567), False), ((504, 288), True),
                                               ((1008, 556), True), ((1008, 554), False)])
def test_a_test_mask_may_be_two_percent_off_its_image_a_training_mask_not(tmp_path: Path, mask_size, ok) -> None:
    """SPIn-NeRF's 1008x576 test masks for 1008x567 photos: within 2 % of its image's height at its
    width (a scaled image too) a test mask is resized on import; beyond, or a training frame's
    mask beyond 1 %, refused."""
    from nerase.importers.writer import validate_files
    from nerase.scene import RawFrame

    img, mask = tmp_path / "photo.png", tmp_path / "mask.png"
    Image.new("RGB", (1008, 567)).save(img)
    Image.new("L", mask_size).save(mask)
    f = RawFrame("f", img, 1008, 567, np.eye(3), np.eye(4), mask=mask)
    if ok:
        validate_files([f], {mask})
    else:
        with pytest.raises(InputError, match=rf"mask size {mask_size[0]}x{mask_size[1]} does not match its image"):
            validate_files([f], {mask})
    if mask_size in ((1008, 576), (1020, 567), (504, 288)):  # over 1 % off: only a test mask may be
        with pytest.raises(InputError, match="does not match its image"):
            validate_files([f])


def test_the_colmap_fallback_poses_the_photos_the_import_reads(tmp_path: Path) -> None:
    """An LLFF folder that ships only ``images_4/``: the fallback's photos are the import's, by
    ``image_folder`` or by ``downscale: 4``; an image_folder without photos is an error naming it."""
    src = write_llff(tmp_path / "cap", cameras(n=5), LLFF_K)
    (src / "images").rename(src / "images_4")
    assert sfm_image_dir(src, "llff", {"image_folder": "images_4"}) == src / "images_4"
    assert sfm_image_dir(src, "llff", {"downscale": 4}) == src / "images_4"
    assert sfm_image_dir(src, "images", {"image_folder": "images_4"}) == src / "images_4"
    with pytest.raises(InputError, match=r"cap/images_2: image_folder holds no photos"):
        sfm_image_dir(src, "llff", {"image_folder": "images_2"})


def test_test_mask_folder_missing_mask_names_the_frame(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(n=5), K)
    (src / "test_label").mkdir()
    cv2.imwrite(str(src / "test_label" / "frame-000000.png"), _label(64, 48, slice(0, 5), slice(0, 5)))
    with pytest.raises(InputError, match=r"test_label: no test mask for 1 held-out frame\(s\).*: frame-000001$"):
        import_scene(src, tmp_path / "out", "t", {"holdout": {"first": 2}, "test_mask_folder": "test_label"})
    assert not (tmp_path / "out").exists()


def test_test_mask_folder_missing_folder(tmp_path: Path) -> None:
    src = write_llff(tmp_path / "cap", cameras(n=5), LLFF_K)
    with pytest.raises(InputError, match=r"cap/no_such_labels: test_mask_folder does not exist"):
        import_scene(src, tmp_path / "out", "t", {"holdout": {"first": 2}, "test_mask_folder": "no_such_labels"})


def test_test_mask_folder_needs_a_holdout(tmp_path: Path) -> None:
    src = write_rgbd(tmp_path / "cap", cameras(n=5), K)
    (src / "test_label").mkdir()
    with pytest.raises(InputError, match=r"test_mask_folder 'test_label' is set but no frame is held out"):
        import_scene(src, tmp_path / "out", "t", {"test_mask_folder": "test_label"})


def test_the_colmap_fallback_on_an_llffs_images_n_is_not_shrunk_twice(tmp_path: Path) -> None:
    """The fallback poses ``images_4/`` for ``downscale: 4`` (the photos the import reads); the
    import then takes them as already that small, as the LLFF reader does, not a further quarter."""
    from nerase.importers import read_raw

    src = write_colmap(tmp_path / "cap", cameras(n=4), K)
    model = src / "sparse" / "0"
    assert read_raw(src, "llff", {"downscale": 4}, colmap_dir=model).downscale_done == 1.0  # images/ full size
    (src / "images").rename(src / "images_4")
    raw = read_raw(src, "llff", {"downscale": 4}, colmap_dir=model)
    assert raw.downscale_done == 4.0 and raw.frames[0].image.parent.name == "images_4"
    assert read_raw(src, "colmap", {"downscale": 4, "image_folder": "images_4"}, colmap_dir=model).downscale_done == 1.0
