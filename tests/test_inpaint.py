"""Inpainting backends, the plane homography, Poisson blending and the reference-frame choice; the
erase step's pieces (skip boxes, reprojection, the NSA carry) and the step itself."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from onnx_models import fill_model, red_model
from PIL import Image
from tiny_scene import orbit, red_box_spec, simulate_and_import

from nerase.camera import plane_homography
from nerase.geometry.box import box_iou, grow_box
from nerase.geometry.box import principal_axes_box as pca_box
from nerase.geometry.nsa import project_polygon
from nerase.geometry.ply import read_ply_points, write_ply
from nerase.geometry.records import load_boxes, load_nsas, load_plane
from nerase.inpaint import (
    METHODS,
    OnnxInpainter,
    choose_reference,
    inpaint,
    poisson_blend,
    polygon_mask,
    warp_patch,
)
from nerase.inpaint.carry import carry_nsa, plane_region_mask
from nerase.inpaint.per_frame import inpaint_rest, per_frame_inpaint
from nerase.inpaint.reproject import reproject_fill, splat_depth
from nerase.io import InputError
from nerase.morphology import dilate
from nerase.rays import Box
from nerase.scene import Scene
from nerase.steps import erase
from nerase.steps.erase import depth_or_field, erase_frames
from nerase.steps.geometry import removal_geometry
from nerase.steps.masks import scene_masks
from nerase.steps.removal_metrics import load_images
from nerase.steps.variants import INPAINT_KEYS, METHOD, VARIANTS


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """OpenCV camera-to-world: z forward, y down."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, (0.0, 1.0, 0.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


K = np.array([[80.0, 0, 47.5], [0, 80.0, 35.5], [0, 0, 1]])


def project(K, c2w, pts):
    r, t = c2w[:3, :3].T, -c2w[:3, :3].T @ c2w[:3, 3]
    cam = pts @ r.T + t
    return (cam @ K.T)[:, :2] / cam[:, 2:]


def plane_points(normal, offset, n=50, seed=0):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    st = np.random.default_rng(seed).uniform(-0.3, 0.3, (n, 2))
    return -offset * normal + st[:, :1] * a + st[:, 1:] * b


def apply(H, uv):
    p = np.c_[uv, np.ones(len(uv))] @ H.T
    return p[:, :2] / p[:, 2:]


@pytest.mark.parametrize(
    ("normal", "offset", "eye1", "eye2"),
    [
        ((0, 0, 1), 0.0, (0.8, 0.1, 0.6), (-0.5, 0.7, 0.9)),  # the ground through the origin
        ((0, 0, 1), 0.2, (0.8, 0.1, 0.6), (0.1, -0.9, 0.3)),
        ((1, 0, 0), -0.1, (1.2, 0.3, 0.2), (1.0, -0.6, 0.1)),  # a vertical plane
        ((0.3, -0.2, 0.9), 0.05, (0.5, 0.5, 1.0), (-0.7, 0.2, 0.8)),
    ],
)
def test_plane_homography_maps_plane_points_between_cameras(normal, offset, eye1, eye2) -> None:
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    pts = plane_points(n, offset)
    centre = -offset * n
    c1, c2 = look_at(eye1, centre), look_at(eye2, centre)
    H = plane_homography(K, c1, K, c2, normal, offset)  # an unnormalized normal is accepted
    assert np.isfinite(H).all()
    assert np.abs(apply(H, project(K, c1, pts)) - project(K, c2, pts)).max() < 1e-6
    # a point off the plane does not follow the homography
    off = pts[:1] + 0.2 * n
    assert np.abs(apply(H, project(K, c1, off)) - project(K, c2, off)).max() > 0.5


def test_plane_homography_same_camera_is_identity_and_plane_through_camera_fails() -> None:
    c = look_at((0.5, 0.2, 0.7), (0, 0, 0))
    assert np.allclose(plane_homography(K, c, K, c, (0, 0, 1), 0.0), np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match="through the first camera"):
        plane_homography(K, c, K, c, (0, 0, 1), -0.7)


def test_warp_patch_moves_a_texture_by_the_homography() -> None:
    img = np.zeros((72, 96, 3), np.float32)
    img[30:40, 40:50] = 1.0
    H = np.array([[1.0, 0, 7.0], [0, 1.0, -3.0], [0, 0, 1.0]])
    out = warp_patch(img, H, (96, 72))
    assert np.allclose(out[27:37, 47:57], 1.0) and out[30:40, 40:46].max() == 0.0


def test_poisson_blend_keeps_gradients_and_matches_the_boundary() -> None:
    rng = np.random.default_rng(0)
    target = rng.uniform(0.2, 0.8, (40, 50, 3))
    texture = 0.1 * rng.uniform(-1, 1, (40, 50, 3))
    region = np.zeros((40, 50), bool)
    region[10:30, 15:40] = True
    # a source that differs from the target by a constant: the blend gives back the target
    assert np.allclose(poisson_blend(target, target + 0.3, region), target, atol=1e-6)
    # a source with a new texture under a different brightness: the texture comes in, the offset goes
    out = poisson_blend(target, np.clip(0.5 + texture + 0.25, 0, 1), region)
    assert np.allclose(out[~region], target[~region])
    inner = np.zeros_like(region)
    inner[14:26, 19:36] = True
    lap_src = _laplacian(0.5 + texture + 0.25)
    assert np.abs(_laplacian(out) - lap_src)[inner[1:-1, 1:-1]].max() < 1e-6


def _laplacian(x):
    return 4 * x[1:-1, 1:-1] - x[:-2, 1:-1] - x[2:, 1:-1] - x[1:-1, :-2] - x[1:-1, 2:]


def test_poisson_blend_region_on_the_border_and_hard_cases() -> None:
    target = np.full((20, 30, 3), 0.4)
    source = np.tile(np.linspace(0, 1, 30)[None, :, None], (20, 1, 3))
    region = np.zeros((20, 30), bool)
    region[:8, :10] = True  # touches two image borders
    out = poisson_blend(target, source, region)
    assert np.isfinite(out).all() and out.shape == target.shape
    # the source's horizontal slope survives inside (bent towards the target's flat edge values)
    assert (np.diff(out[2, :10, 0]) > 0).all() and np.allclose(out[~region], 0.4)
    assert np.array_equal(poisson_blend(target, source, np.zeros((20, 30), bool)), target.astype(np.float32))
    whole = poisson_blend(target, source, np.ones((20, 30), bool))
    assert np.allclose(whole, source)  # nothing to match: the source as it is
    with pytest.raises(ValueError, match="shapes differ"):
        poisson_blend(target, source[:10], region)


def smooth_image(h=48, w=64):
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    return np.stack([0.2 + 0.5 * xx, 0.3 + 0.4 * yy, 0.6 - 0.3 * xx * yy], axis=2).astype(np.float32)


@pytest.mark.parametrize("method", [m for m in METHODS if m != "onnx"])
def test_classical_backends_fill_a_smooth_image(method: str) -> None:
    img = smooth_image()
    hole = np.zeros(img.shape[:2], bool)
    hole[18:30, 25:40] = True
    damaged = img.copy()
    damaged[hole] = (1.0, 0.0, 1.0)
    out = inpaint(damaged, hole, method)
    assert out.dtype == np.float32 and np.isfinite(out).all()
    assert np.array_equal(out[~hole], damaged[~hole])
    assert np.abs(out[hole] - img[hole]).mean() < 0.06, np.abs(out[hole] - img[hole]).mean()
    # uint8 input works the same
    u8 = inpaint(np.round(damaged * 255).astype(np.uint8), hole, method)
    assert np.abs(u8[hole] - img[hole]).mean() < 0.07


def test_inpaint_bad_input() -> None:
    img = smooth_image()
    with pytest.raises(ValueError, match="method"):
        inpaint(img, np.zeros(img.shape[:2], bool), "lama")
    with pytest.raises(ValueError, match="hole is"):
        inpaint(img, np.zeros((3, 3), bool))
    with pytest.raises(ValueError, match="whole image"):
        inpaint(img, np.ones(img.shape[:2], bool))
    with pytest.raises(ValueError, match="needs a model"):
        inpaint(img, np.eye(48, 64, dtype=bool), "onnx")
    assert np.array_equal(inpaint(img, np.zeros(img.shape[:2], bool)), img)


def test_onnx_inpainter_contract(tmp_path: Path) -> None:
    img = smooth_image(45, 61)  # not multiples of 8: padded and cropped back
    hole = np.zeros(img.shape[:2], bool)
    hole[10:20, 30:50] = True
    out = inpaint(img, hole, "onnx", model=OnnxInpainter(fill_model(tmp_path / "fill.onnx", 0.25)))
    assert np.allclose(out[hole], 0.25) and np.array_equal(out[~hole], img[~hole])
    # a model that answers in 0-255 is read as such
    out = inpaint(img, hole, "onnx", model=OnnxInpainter(fill_model(tmp_path / "f255.onnx", 0.25, scale=255.0)))
    assert np.allclose(out[hole], 0.25, atol=1e-5)
    # a fixed-size model gets the image resized to it and back
    out = inpaint(img, hole, "onnx", model=OnnxInpainter(fill_model(tmp_path / "fix.onnx", 0.75, fixed=(32, 32))))
    core = np.zeros_like(hole)
    core[12:18, 33:47] = True
    assert np.allclose(out[core], 0.75, atol=1e-5) and out.shape == img.shape


def test_onnx_output_scale_is_logged_and_an_output_on_neither_scale_is_refused(tmp_path: Path, caplog) -> None:
    """``output_scale="auto"`` says which scale it read and why (once, and again when a later
    output is read otherwise); an output that fits neither [0, 1] nor [0, 255] (a tanh model's
    [-1, 1], values in the thousands, an infinity) is an error naming the model file, as is one
    outside the scale set explicitly."""
    img = smooth_image(24, 32)
    hole = np.zeros(img.shape[:2], bool)
    hole[5:15, 10:20] = True
    m255 = OnnxInpainter(fill_model(tmp_path / "f255.onnx", 0.25, scale=255.0))
    with caplog.at_level("INFO", logger="nerase.inpaint"):
        for _ in range(2):
            assert np.allclose(inpaint(img, hole, "onnx", model=m255)[hole], 0.25, atol=1e-5)
    assert m255.scale == "255" and caplog.text.count("output read as 0-255") == 1
    assert "f255.onnx: output read as 0-255 (output_scale auto: largest value 174.5 > 1.5" in caplog.text
    dark = OnnxInpainter(fill_model(tmp_path / "dark.onnx", 0.0, scale=255.0))  # 0-255, but nearly black
    caplog.clear()
    with caplog.at_level("INFO", logger="nerase.inpaint"):
        inpaint(img, hole, "onnx", model=dark)
        inpaint(img * 0.004, hole, "onnx", model=dark)
    assert "output read as 0-255" in caplog.text and "unlike the previous output" in caplog.text
    for name, value, scale in (("tanh", -1.0, 1.0), ("big", 4.0, 255.0), ("inf", np.inf, 1.0)):
        model = OnnxInpainter(fill_model(tmp_path / f"{name}.onnx", value, scale=scale))
        with pytest.raises(InputError, match=rf"{name}\.onnx: the inpainting model's output spans .* fits neither "
                                             r"\[0, 1\] nor \[0, 255\]"):
            inpaint(img, hole, "onnx", model=model)
    unit = OnnxInpainter(tmp_path / "f255.onnx", output_scale="unit")
    with pytest.raises(InputError, match=r"f255\.onnx: .* does not fit \[0, 1\] \(output_scale unit"):
        inpaint(img, hole, "onnx", model=unit)
    assert np.allclose(inpaint(img, hole, "onnx", model=OnnxInpainter(tmp_path / "f255.onnx", output_scale="255"))[hole],
                       0.25, atol=1e-5)


def test_onnx_inpainter_bad_models(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        OnnxInpainter(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a loadable ONNX model"):
        OnnxInpainter(junk)
    with pytest.raises(InputError, match="2 inputs"):
        OnnxInpainter(red_model(tmp_path / "red.onnx"))


class _Frame:
    def __init__(self, c2w, w=96, h=72):
        self.K, self.c2w, self.width, self.height = K, c2w, w, h


class _Scene:
    def __init__(self, frames):
        self.frames = frames

    def __len__(self):
        return len(self.frames)


def test_reference_frame_is_the_most_frontal_large_view() -> None:
    square = np.array([[-0.05, -0.05, 0], [0.05, -0.05, 0], [0.05, 0.05, 0], [-0.05, 0.05, 0]])
    scene = _Scene([
        _Frame(look_at((0.9, 0.0, 0.15), (0, 0, 0))),  # grazing
        _Frame(look_at((0.05, 0.02, 0.6), (0, 0, 0), up=(0, 1, 0))),  # from above, near
        _Frame(look_at((0.1, 0.0, 1.5), (0, 0, 0), up=(0, 1, 0))),  # from above, far: smaller
        _Frame(look_at((0.3, 0.0, -0.5), (0, 0, 0))),  # below the plane
        _Frame(look_at((0.5, 0.5, 0.5), (2, 2, 0.5))),  # looking away
    ])
    best, scores = choose_reference(scene, square, (0, 0, 1))
    assert best == 1
    assert scores[1] > scores[2] > scores[0] > 0 and scores[3] == 0 and scores[4] == 0
    with pytest.raises(ValueError, match="no frame sees"):
        choose_reference(_Scene(scene.frames[3:]), square, (0, 0, 1))


def test_polygon_mask_pixel_centres() -> None:
    m = polygon_mask([[1.5, 1.5], [5.5, 1.5], [5.5, 3.5], [1.5, 3.5]], 8, 6)
    assert m.sum() == 8 and m[2:4, 2:6].all()
    assert not polygon_mask([[0, 0], [1, 1]], 8, 6).any()


# --------------------------------------------------------------------------------------------
# the erase step's pieces on a tiny simulated capture
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sim_capture(tmp_path_factory):
    root = tmp_path_factory.mktemp("erase")
    spec = red_box_spec(frames=12, path=orbit(height_jitter=0.01, jitter=0.003))  # the full circle
    return simulate_and_import(root, spec, "tinyerase"), root


def true_views(scene, root) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray]:
    """The simulated capture's masks, its true object-free views and its true support plane in
    normalized coordinates: ``(masks, removed, normal, point)``."""
    truth = json.loads((root / "gt" / "scene.json").read_text())
    masks = [scene.mask(i) for i in range(len(scene))]
    removed = load_images(root / "gt" / "removed_all", scene.names)
    n = np.asarray(truth["plane"]["normal"], float)
    p0 = scene.scale * (np.asarray(truth["plane"]["origin"], float) - scene.center)  # normalized
    return masks, removed, n, p0


def plane_render(f, n: np.ndarray, p0: np.ndarray) -> dict:
    """What a skip render of frame ``f`` would give if it ended on the support plane (normal ``n``
    through ``p0``): blank colours, the plane's z-depth, full opacity."""
    vv, uu = np.mgrid[0 : f.height, 0 : f.width]
    rays = np.stack([(uu - f.K[0, 2]) / f.K[0, 0], (vv - f.K[1, 2]) / f.K[1, 1], np.ones(uu.shape)], axis=2)
    t = ((p0 - f.c2w[:3, 3]) @ n) / ((rays @ f.c2w[:3, :3].T) @ n)
    return {"rgb": np.zeros((f.height, f.width, 3), np.float32), "depth": t.astype(np.float32),
            "acc": np.ones((f.height, f.width), np.float32)}


def test_grow_box_keeps_its_bottom_face_on_the_plane() -> None:
    c = 0.3
    yaw = np.array([[c, np.sqrt(1 - c * c), 0], [-np.sqrt(1 - c * c), c, 0], [0, 0, 1.0]])
    for axes in (yaw, yaw[[2, 0, 1]], -yaw):  # the vertical axis in any slot, either sign
        box = Box(np.array([0.1, 0.2, 0.5]), axes, np.array([0.2, 0.3, 0.4])[np.argsort(np.argsort(np.abs(axes[:, 2])))])
        k = int(np.argmax(np.abs(axes[:, 2])))
        bottom = box.center[2] - box.half_extents[k]
        g = grow_box(box, (0, 0, 1), 0.05)
        assert np.isclose(g.center[2] - g.half_extents[k], bottom)  # the face on the plane stays
        assert np.isclose(g.center[2] + g.half_extents[k], bottom + 2 * box.half_extents[k] + 0.05)
        assert np.allclose(np.delete(g.half_extents - box.half_extents, k), 0.05)


def test_reprojection_fills_the_surface_behind_the_object_from_other_photos(sim_capture) -> None:
    """With the depth of the support behind the object (what a skip render gives), each masked
    pixel takes its colour from the photos that saw that spot: close to the true object-free view,
    far better than the blank 'field colours' it started from; the never-seen spots stay unfilled."""
    scene, root = sim_capture
    masks, removed, n, p0 = true_views(scene, root)
    i = 6
    f = scene.frames[i]
    render = plane_render(f, n, p0)
    rgb, filled = reproject_fill(scene, i, render, masks, plane=(n, -float(n @ p0)))
    m = masks[i]
    assert filled[m].mean() > 0.3 and not filled[~m].any()
    err = np.abs(rgb - removed[i]).mean(axis=2)
    assert err[filled].mean() < 0.06, err[filled].mean()
    assert np.abs(render["rgb"] - removed[i]).mean(axis=2)[filled].mean() > 0.3  # what it replaced
    assert np.array_equal(rgb[m & ~filled], render["rgb"][m & ~filled])


def test_where_the_support_ends_the_reprojection_is_tried_at_the_field_s_depth(sim_capture, monkeypatch) -> None:
    """A support plane that runs on in mid-air where the surface behind lies lower (a bench's end
    over the ground: here the true ground with a plane raised above it): the clip puts every point
    on the raised plane, where the other photos' depth refuses it; tried again at the field's own
    depth (the ground's), the sources' depth confirms it and the pixels are coloured as with the
    true plane, close to the object-free view; not where the clip point lies under an object's box
    on the plane. The other photos' splatted depth is withheld, so that the field's depth is what
    the pixels are lifted with."""
    import nerase.inpaint.reproject as rp

    scene, root = sim_capture
    masks, removed, n, p0 = true_views(scene, root)
    monkeypatch.setattr(rp, "splat_depth", lambda scene, i, mask, masks, cache: np.zeros(mask.shape))
    i = 6
    f = scene.frames[i]
    render = plane_render(f, n, p0)
    true_plane = (n, -float(n @ p0))
    raised = n @ (f.c2w[:3, 3] - p0) * 0.2  # a fifth of the way up to the camera
    mid_air = (n, -float(n @ (p0 + raised * n)))
    rgb_t, filled_t = reproject_fill(scene, i, render, masks, {}, plane=true_plane)
    rgb, filled = reproject_fill(scene, i, render, masks, {}, plane=mid_air)
    m = masks[i]
    assert filled_t[m].mean() > 0.3
    assert filled[m].mean() > 0.9 * filled_t[m].mean(), (filled[m].mean(), filled_t[m].mean())
    assert np.abs(rgb - removed[i]).mean(axis=2)[filled].mean() < 0.06
    # under the object the support is there: where the clip point lies under a box standing on the
    # plane, the field's depth (running on through the support) is not tried
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    on = Box(p0 + raised * n + 0.05 * n, np.stack([u, np.cross(n, u), n]), np.array([10.0, 10.0, 0.05]))
    _, filled_under = reproject_fill(scene, i, render, masks, {}, plane=mid_air, boxes=[on])
    assert filled_under[m].mean() < 0.02, filled_under[m].mean()
    # without depth in the capture nothing can confirm the field's depth: no second try
    monkeypatch.setattr(rp, "_source", lambda scene, j, masks, cache: (scene.image(j).astype(np.float32) / 255.0,
                                                                       masks[j].astype(np.float32), None))
    calls = []
    real = rp.sample_sources
    monkeypatch.setattr(rp, "sample_sources", lambda *a: calls.append(len(a[2])) or real(*a))
    reproject_fill(scene, i, render, masks, {}, plane=mid_air)
    assert len(calls) == 2  # the splatted depth's pixels, then the clipped depth's: no retry


def test_under_an_object_what_lies_beyond_the_support_is_not_reprojected(sim_capture) -> None:
    """A table's top under an object is seen by no photo, but the floor below the table is, past the
    table's edge: the other photos' splatted depth puts the floor's colours where this frame sees the
    table top (the dark patch at a bottle's foot on phone_shadow). Here the true ground is the floor
    and a plane raised above it the table top: with a box standing on the raised plane over the
    masked area, no splatted depth beyond the plane is used; without the box (the support may end
    there) and with the box on the true plane (the support is what the photos saw) the pixels are
    coloured as before."""
    scene, root = sim_capture
    masks, removed, n, p0 = true_views(scene, root)
    i = 6
    f = scene.frames[i]
    render = plane_render(f, n, p0)
    m = masks[i]
    raised = n @ (f.c2w[:3, 3] - p0) * 0.2
    mid_air = (n, -float(n @ (p0 + raised * n)))
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    axes = np.stack([u, np.cross(n, u), n])

    def box_on(point):
        return Box(point + 0.05 * n, axes, np.array([10.0, 10.0, 0.05]))

    _, free = reproject_fill(scene, i, render, masks, {}, plane=mid_air)
    _, under = reproject_fill(scene, i, render, masks, {}, plane=mid_air, boxes=[box_on(p0 + raised * n)])
    rgb_t, on_support = reproject_fill(scene, i, render, masks, {}, plane=(n, -float(n @ p0)), boxes=[box_on(p0)])
    assert free[m].mean() > 0.3 and on_support[m].mean() > 0.3, (free[m].mean(), on_support[m].mean())
    assert under[m].mean() < 0.02, under[m].mean()
    assert np.abs(rgb_t - removed[i]).mean(axis=2)[on_support].mean() < 0.06


def test_pca_box_is_the_unrectified_box_and_ply_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (4000, 3)) * [0.3, 0.2, 0.1]
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    pts = pts @ rot.T + [1.0, 2.0, 3.0]
    write_ply(tmp_path / "o.ply", pts, colors=np.full((len(pts), 3), 0.5))
    back = read_ply_points(tmp_path / "o.ply")
    assert np.array_equal(back, pts)
    box = pca_box(back, margin=0.01)
    assert isinstance(box, Box) and np.allclose(box.axes @ box.axes.T, np.eye(3), atol=1e-9)
    assert np.allclose(np.sort(box.half_extents), [0.11, 0.21, 0.31], atol=0.01)
    local = np.abs((pts - box.center) @ box.axes.T)
    assert (local <= box.half_extents + 1e-9).all()  # every point inside, the margin all round
    with pytest.raises(ValueError, match="at least 4"):
        pca_box(pts[:3])
    (tmp_path / "bad.ply").write_bytes(b"not a ply")
    with pytest.raises(ValueError, match="not a PLY"):
        read_ply_points(tmp_path / "bad.ply")


def test_inpaint_rest_fills_only_what_no_photo_saw() -> None:
    img = smooth_image()
    mask = np.zeros(img.shape[:2], bool)
    mask[10:30, 10:40] = True
    filled = mask.copy()
    filled[10:30, 25:40] = False  # the right half: nobody saw behind the object
    damaged = img.copy()
    damaged[mask & ~filled] = (1.0, 0.0, 1.0)
    (out,), n, whole = inpaint_rest([damaged], [mask], [filled])
    assert n == int((mask & ~filled).sum()) and whole == []
    assert np.array_equal(out[filled | ~mask], damaged[filled | ~mask])
    assert np.abs(out[mask & ~filled] - img[mask & ~filled]).mean() < 0.06


def test_a_hole_over_the_whole_image_is_kept_logged_and_counted(caplog) -> None:
    """A frame masked everywhere with no pixel filled from a photo has nothing to inpaint from: it
    keeps its skip render, the warning names it, its pixels are not counted as inpainted, and the
    report of the step that painted the rest (here the carry's, with no never-seen area) counts it."""
    img = smooth_image()
    part = np.zeros(img.shape[:2], bool)
    part[10:30, 10:40] = True
    whole_mask = np.ones(img.shape[:2], bool)
    none = np.zeros(img.shape[:2], bool)
    images, masks, filled = [img, img * 0.5, img], [part, whole_mask, whole_mask], [none, none, whole_mask]
    names = ["f0", "f1", "f2"]
    with caplog.at_level("WARNING", logger="nerase.inpaint"):
        out, n, whole = inpaint_rest(images, masks, filled, names=names)
    assert whole == [1] and n == int(part.sum())  # f2 is masked everywhere but photo-filled: nothing to paint
    assert out[1] is images[1] and out[2] is images[2] and not np.array_equal(out[0], img)
    assert "f1" in caplog.text and "whole image" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="nerase.inpaint"):
        assert inpaint_rest(images, masks, filled, warn=False)[2] == [1] and not caplog.text
    scene = SimpleNamespace(frames=[SimpleNamespace(name=nm) for nm in names])
    _, rep = carry_nsa(scene, images, masks, None, [], [], filled=filled, progress=False)
    assert rep["frames_fully_masked"] == 1 and rep["fully_masked_frames"] == ["f1"]
    assert rep["inpainted_rest_px"] == int(part.sum())
    _, rep = carry_nsa(scene, images, [part, part, part], None, [], [], filled=[none] * 3, progress=False)
    assert "frames_fully_masked" not in rep  # the valid case: the report as it always was


def test_per_frame_inpainting_refuses_a_mask_over_the_whole_image(sim_capture, tmp_path: Path) -> None:
    scene, _ = sim_capture
    masks = [scene.mask(i) for i in range(len(scene))]
    masks[3] = np.ones_like(masks[3])
    with pytest.raises(InputError, match=f"frame {scene.names[3]}: the object mask covers the whole image"):
        per_frame_inpaint(scene, masks, progress=False)


def test_splat_depth_recovers_the_surface_behind_without_the_field(sim_capture, monkeypatch) -> None:
    """With no usable field depth at all (opacity 0 everywhere), the other photos' own depth,
    splatted into the frame, still colours most of the object's pixels close to the true
    object-free view; without depth in the capture nothing is filled."""
    scene, root = sim_capture
    masks = [scene.mask(i) for i in range(len(scene))]
    removed = load_images(root / "gt" / "removed_all", scene.names)
    i = 6
    f = scene.frames[i]
    blank = {"rgb": np.zeros((f.height, f.width, 3), np.float32), "depth": np.zeros((f.height, f.width), np.float32),
             "acc": np.zeros((f.height, f.width), np.float32)}
    rgb, filled = reproject_fill(scene, i, blank, masks)
    m = masks[i]
    assert filled[m].mean() > 0.5 and not filled[~m].any(), filled[m].mean()
    err = np.abs(rgb - removed[i]).mean(axis=2)
    assert err[filled].mean() < 0.06, err[filled].mean()
    need = m & ~filled
    assert not splat_depth(scene, i, need, masks)[~need].any()  # only what is asked gets a depth
    d = splat_depth(scene, i, m, masks)
    assert (d[filled] > 0).mean() > 0.9 and not d[~m].any()
    monkeypatch.setattr(type(scene), "depth", lambda self, j, normalized=False: None)
    assert not splat_depth(scene, i, m, masks, {}).any()
    assert not reproject_fill(scene, i, blank, masks, {})[1].any()


def test_plane_region_is_grown_on_the_plane_not_in_the_image() -> None:
    """A square on the ground seen at a grazing angle: grown by 0 it is the projected polygon;
    grown on the plane it stays below the horizon (a pixel dilation reaches up past it) and holds
    exactly the plane points within the growth of the square."""
    sq = np.array([[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]], float)
    w, h = 96, 72
    top = look_at((0.0, -0.2, 1.0), (0, 0, 0))
    r0 = plane_region_mask(K, top, sq, (0, 0, 1), 0.0, 0.0, w, h)
    ref = polygon_mask(project_polygon(sq, K, top, w, h), w, h)
    assert (r0 & ref).sum() / (r0 | ref).sum() > 0.95
    low = look_at((0.0, -1.0, 0.03), (0, 0, 0.03))  # 3 cm above the ground, looking level
    grown = plane_region_mask(K, low, sq, (0, 0, 1), 0.0, 0.05, w, h)
    assert grown.any()
    vv, uu = np.mgrid[0:h, 0:w]
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones(uu.shape)], axis=-1) @ low[:3, :3].T
    t = -low[2, 3] / rays[..., 2]
    assert not grown[~(t > 0)].any()  # nothing off the plane
    pts = low[:3, 3] + rays * np.where(t > 0, t, 0)[..., None]
    dist = np.maximum(np.abs(pts[..., :2]) - 0.1, 0)
    dist = np.hypot(dist[..., 0], dist[..., 1])
    inside = (t > 0) & (dist < 0.05 - 0.005)
    outside = (t > 0) & (dist > 0.05 + 0.005)
    assert grown[inside].all() and not grown[outside].any()
    r_low = plane_region_mask(K, low, sq, (0, 0, 1), 0.0, 0.0, w, h)
    assert (dilate(r_low, 4) & ~(t > 0)).any()  # a pixel dilation reaches off the plane


def test_several_objects_removed_together(tmp_path: Path) -> None:
    """Masks over two objects: the geometry step gives each its own box (close to the truth) and
    NSA, and the carry step paints each NSA once, from its own reference frame, into every frame."""
    objs = [{"name": "box", "shape": "box", "size": [0.16, 0.12, 0.1], "position": [-0.15, 0.0], "color": [0.9, 0.1, 0.1]},
            {"name": "cube", "shape": "box", "size": [0.1, 0.1, 0.1], "position": [0.17, 0.05], "color": [0.1, 0.2, 0.9]}]
    spec = red_box_spec(frames=16, objects=objs, size=(128, 96),
                        path=orbit(radius=0.7, height=0.45, height_jitter=0.01, jitter=0.003, arc_deg=360))
    simulate_and_import(tmp_path, spec, "two")
    scene_masks(tmp_path / "scene", tmp_path / "masks", tmp_path / "sheet.png", None)  # the capture's all-object masks
    report = removal_geometry(tmp_path / "scene", tmp_path / "masks", tmp_path / "geo")
    assert report["objects"] == 2
    scene = Scene(tmp_path / "scene")
    truth = json.loads((tmp_path / "gt" / "scene.json").read_text())["objects"]
    boxes = load_boxes(tmp_path / "geo" / "box.json")
    for b, t in zip(boxes, truth, strict=True):  # largest first, as the truth lists them here
        tb = t["box"]
        world = Box(scene.to_normalized(np.asarray(tb["center"])[None])[0], np.asarray(tb["axes"]),
                    np.asarray(tb["half_extents"]) * scene.scale)
        assert box_iou(b, world) > 0.6, (t["name"], box_iou(b, world))
    nsas = load_nsas(tmp_path / "geo" / "nsa.json")
    assert len(nsas) == 2 and all(a["area"] > 0 for a in nsas)
    masks = [scene.mask(i) for i in range(len(scene))]
    images = [scene.image(i).astype(np.float32) / 255.0 for i in range(len(scene))]
    out, rep = carry_nsa(scene, images, masks, load_plane(tmp_path / "geo" / "plane.json"), nsas,
                         [b.center for b in boxes], progress=False)
    assert len(rep["areas"]) == 2 and all(a["reference"] and a["carried_frames"] > 5 for a in rep["areas"])
    changed = [np.abs(o - im).max(axis=2) > 0 for o, im in zip(out, images, strict=True)]
    assert all(not c[~m].any() for c, m in zip(changed, [dilate_mask(m) for m in masks], strict=True))
    assert sum(c.sum() for c in changed) > 0
    # with photo-filled pixels: the reference is the candidate whose painting matches them best on
    # the hole's rim, and nothing a photo filled is painted over
    filled = [m & ~polygon_mask(nsas[0]["frame_polygons"].get(n, []), m.shape[1], m.shape[0])
              for m, n in zip(masks, scene.names, strict=True)]
    out, rep = carry_nsa(scene, images, masks, load_plane(tmp_path / "geo" / "plane.json"), nsas,
                         [b.center for b in boxes], filled=filled, grow=0.05, validate=4, progress=False)
    rim = rep["areas"][0]["rim_error"]
    assert 1 <= len(rim) <= 4 and rep["areas"][0]["reference"] == min(rim, key=rim.get)
    assert all(np.array_equal(o[f], im[f]) for o, im, f in zip(out, images, filled, strict=True))
    # what no photo filled, around the carried NSA too (a ring painted in its own frame): the result
    # never takes the colours the skip render had there, whatever they were (a leak of the field's
    # guess into the rest painting, then into the Poisson blend's boundary, cost 2 dB on the demo)
    unfilled = [m & dilate(polygon_mask(nsas[0]["frame_polygons"].get(n, []), m.shape[1], m.shape[0]), 4)
                for m, n in zip(masks, scene.names, strict=True)]
    filled = [m & ~u for m, u in zip(masks, unfilled, strict=True)]
    assert sum(int((u & ~dilate(polygon_mask(nsas[0]["frame_polygons"].get(n, []), u.shape[1], u.shape[0]), 1)).sum())
               for u, n in zip(unfilled, scene.names, strict=True)) > 200  # the ring is there
    outs = []
    for ghost in ((1.0, 0.0, 1.0), (0.0, 1.0, 0.0)):
        guessed = [np.where(u[..., None], np.asarray(ghost, np.float32), im) for u, im in zip(unfilled, images, strict=True)]
        outs.append(carry_nsa(scene, guessed, masks, load_plane(tmp_path / "geo" / "plane.json"), nsas,
                              [b.center for b in boxes], filled=filled, validate=1, progress=False))
    (a, rep_a), (b, _) = outs
    assert rep_a["inpainted_rest_px"] > 0
    assert max(float(np.abs(x - y).max()) for x, y in zip(a, b, strict=True)) < 1e-6


def dilate_mask(m):
    return dilate(m, 1)


def test_erase_variants_say_what_each_needs() -> None:
    """The variant table the workflow builds its inputs from: the method reuses the skip variant's renders
    (the only ones kept), baseline (a) needs no field, baseline (c) no plane and carries nothing,
    baseline (e) is the method with what no photo saw painted per frame."""
    assert set(VARIANTS) == {"method", "per_frame", "skip", "unrectified", "pca_box", "rest_per_frame"}
    assert next(iter(VARIANTS)) == METHOD == "method"
    assert all(name == v.name for name, v in VARIANTS.items())
    assert [n for n, v in VARIANTS.items() if v.keeps_renders] == ["skip"]
    assert {n: v.renders_from for n, v in VARIANTS.items() if v.renders_from} == {"method": "skip", "rest_per_frame": "skip"}
    for v in VARIANTS.values():
        if v.renders_from:  # the renders reused are of the same field and boxes
            assert VARIANTS[v.renders_from].field and VARIANTS[v.renders_from].plane == v.plane
    assert VARIANTS["method"].reproject and VARIANTS["method"].carry and VARIANTS["method"].plane
    assert not VARIANTS["per_frame"].field and not VARIANTS["skip"].reproject
    assert not VARIANTS["unrectified"].plane and not VARIANTS["unrectified"].carry and VARIANTS["unrectified"].reproject
    # (d) changes only the box: everything else as the method
    d, m = VARIANTS["pca_box"], VARIANTS["method"]
    assert d.box == VARIANTS["unrectified"].box == "principal" and m.box == "plane"
    assert (d.field, d.reproject, d.plane, d.carry, d.rest) == (m.field, m.reproject, m.plane, m.carry, m.rest)
    # (e) changes only what no photo saw outside the never-seen areas: painted per frame
    e = VARIANTS["rest_per_frame"]
    assert (e.field, e.reproject, e.plane, e.carry, e.box) == (m.field, m.reproject, m.plane, m.carry, m.box)
    assert e.rest_mode({"rest": "carry"}) == "inpaint" == m.rest_mode({}) and m.rest_mode({"rest": "carry"}) == "carry"
    assert all(v.field for v in VARIANTS.values() if v.renders_from or v.reproject or v.carry or v.keeps_renders)


def test_erase_variants_read_only_their_inpaint_options() -> None:
    """What each variant's rule params hold (and its code reads) of ``removal.inpaint``: the skip
    render only the box margin, baseline (a) only the 2D painter, baseline (e) both (its rest is
    forced; its never-seen area's carried painting reads the depth weight and where it is painted),
    the method and (d) everything, (c) all but where a never-seen area is painted (it carries none);
    an option the config does not set is not made up."""
    full = {"method": "telea", "radius": 5, "model": None, "box_margin": "auto", "rest": "carry", "depth_weight": 0.0,
            "nsa_paint": "plane"}
    assert set(full) == set(INPAINT_KEYS)
    assert {n: v.options(full) for n, v in VARIANTS.items()} == {
        "method": full,
        "per_frame": {"method": "telea", "model": None, "radius": 5},
        "skip": {"box_margin": "auto"},
        "unrectified": {k: v for k, v in full.items() if k != "nsa_paint"},  # it carries no never-seen area
        "pca_box": full,
        "rest_per_frame": {"method": "telea", "model": None, "radius": 5, "box_margin": "auto", "depth_weight": 0.0,
                           "nsa_paint": "plane"},
    }
    assert VARIANTS["method"].options({"radius": 3, "box_margin": 0.1}) == {"radius": 3, "box_margin": 0.1}
    assert [n for n, v in VARIANTS.items() if v.paints] == ["method", "per_frame", "unrectified", "pca_box",
                                                              "rest_per_frame"]


def test_removal_table_labels_are_the_metrics_keys() -> None:
    """The removal table's rows (keys of removal/metrics.json)."""
    assert {n: (v.label("erased"), v.label("stage2")) for n, v in VARIANTS.items()} == {
        "method": ("nerase (erased frames)", "nerase (stage two)"),
        "per_frame": ("per-frame 2D inpainting (a)", "per-frame 2D inpainting (a), stage two"),
        "skip": ("skip render, no inpainting (b)", "skip render, no inpainting (b), stage two"),
        "unrectified": ("no plane estimation (c)", "no plane estimation (c), stage two"),
        "pca_box": ("box on principal axes (d)", "box on principal axes (d), stage two"),
        "rest_per_frame": ("rest painted per frame (e)", "rest painted per frame (e), stage two"),
    }


def write_masks(scene: Scene, folder: Path) -> list[np.ndarray]:
    """The scene's own masks as the mask step writes them (``folder/NAME.png``)."""
    folder.mkdir()
    masks = [scene.mask(i) for i in range(len(scene))]
    for name, m in zip(scene.names, masks, strict=True):
        Image.fromarray(m.astype(np.uint8) * 255).save(folder / f"{name}.png")
    return masks


def test_erase_frames_per_frame_writes_the_erased_scene(sim_capture, tmp_path: Path) -> None:
    """Baseline (a) through the step: a scene folder with the photos inpainted inside the masks
    (as :func:`per_frame_inpaint` does, nothing outside them changed), the depth inside the masks
    dropped and the report; a variant without the inputs it needs is refused."""
    scene, _ = sim_capture
    masks = write_masks(scene, tmp_path / "masks")
    opts = {"method": "telea", "radius": 5, "box_margin": "auto"}
    frames, report = erase_frames("per_frame", scene.root, tmp_path / "masks", tmp_path / "out", opts)
    assert frames == len(scene) and report == {"kind": "per_frame", "held_out_frames_copied": 0, "relit_frames": 0}
    assert json.loads((tmp_path / "out" / "inpaint_report.json").read_text()) == report
    out = Scene(tmp_path / "out")
    expected = per_frame_inpaint(scene, masks, progress=False)
    for i, m in enumerate(masks):
        assert np.array_equal(out.image(i), np.round(np.clip(expected[i], 0, 1) * 255).astype(np.uint8))
        assert np.array_equal(out.image(i)[~m], scene.image(i)[~m])
        assert not out.depth(i)[m].any() and np.array_equal(out.depth(i)[~m], scene.depth(i)[~m])
        # the erased scene's masks are what was erased, not the capture's own (the simulator's truth)
        assert np.array_equal(out.mask(i), m) and out.frames[i].segm is None
    # the shadows step's relit photos are read in place of the photos they replace, the others not
    relit = tmp_path / "shadows" / "images"
    relit.mkdir(parents=True)
    grey = np.full_like(scene.image(2), 90)
    Image.fromarray(grey).save(relit / f"{scene.names[2]}.png")
    _, rep = erase_frames("per_frame", scene.root, tmp_path / "masks", tmp_path / "out_relit", opts,
                          shadows_dir=tmp_path / "shadows")
    lit = Scene(tmp_path / "out_relit")
    assert rep["relit_frames"] == 1
    assert np.array_equal(lit.image(2)[~masks[2]], grey[~masks[2]])
    assert np.array_equal(lit.image(3), out.image(3))
    # held-out frames: neither erased nor read (no mask for them here), copied through byte for byte
    held = tmp_path / "held"
    shutil.copytree(scene.root, held)
    cams = json.loads((held / "cameras.json").read_text())
    for k, f in enumerate(cams["frames"]):
        f["split"] = "eval" if k % 3 == 1 else "train"
    (held / "cameras.json").write_text(json.dumps(cams))
    hs = Scene(held)
    train_masks = tmp_path / "train_masks"
    train_masks.mkdir()
    for i in hs.indices("train"):
        shutil.copy2(tmp_path / "masks" / f"{hs.names[i]}.png", train_masks / f"{hs.names[i]}.png")
    frames, report = erase_frames("per_frame", held, train_masks, tmp_path / "out_held", opts)
    assert frames == len(hs.indices("train")) and report["held_out_frames_copied"] == len(hs.indices("eval"))
    oh = Scene(tmp_path / "out_held")
    for i in hs.indices("eval"):
        f = hs.frames[i]
        assert (held / f.image).read_bytes() == (oh.root / f.image).read_bytes() and oh.mask(i) is None
        assert np.array_equal(oh.depth(i), hs.depth(i))
    for i in hs.indices("train"):
        assert np.array_equal(oh.image(i), out.image(i))
    with pytest.raises(ValueError, match="needs geometry_dir and checkpoint"):
        erase_frames("skip", scene.root, tmp_path / "masks", tmp_path / "skip", opts)
    with pytest.raises(ValueError, match="reuses the skip variant's renders: it needs renders_dir"):
        erase_frames("method", scene.root, tmp_path / "masks", tmp_path / "method", opts, geometry_dir=tmp_path,
                     checkpoint=tmp_path / "field.pt")
    with pytest.raises(ValueError, match="must be one of"):
        erase_frames("lama", scene.root, tmp_path / "masks", tmp_path / "lama", opts)


def test_erase_frames_loads_the_inpainting_model_only_for_a_variant_that_paints(sim_capture, tmp_path: Path,
                                                                                monkeypatch) -> None:
    """Given the whole ``removal.inpaint`` with an ONNX model, the skip render (which paints
    nothing) reads only the box margin and loads no model; baseline (c) loads it and paints with
    it (``onnx``). The field part is stubbed: only what reaches it is checked."""
    scene, _ = sim_capture
    write_masks(scene, tmp_path / "masks")
    loaded, seen = [], {}
    monkeypatch.setattr(erase, "OnnxInpainter", lambda path: loaded.append(path) or "the model")

    def field_part(v, scene, masks, opts, method, model, report, *rest):
        seen[v.name] = (opts, method, model)
        return [scene.image(i).astype(np.float32) / 255.0 for i in range(len(scene))], None

    monkeypatch.setattr(erase, "_erase_with_field", field_part)
    opts = {"method": "telea", "radius": 5, "model": "lama.onnx", "box_margin": "auto", "rest": "inpaint",
            "depth_weight": 0.0}
    inputs = {"geometry_dir": tmp_path, "checkpoint": tmp_path / "field.pt"}
    erase_frames("skip", scene.root, tmp_path / "masks", tmp_path / "skip", opts, **inputs)
    assert loaded == [] and seen["skip"] == ({"box_margin": "auto"}, None, None)
    erase_frames("unrectified", scene.root, tmp_path / "masks", tmp_path / "unrect", opts, **inputs)
    assert loaded == ["lama.onnx"]
    assert seen["unrectified"] == ({k: opts[k] for k in ("method", "model", "radius", "box_margin", "rest",
                                                          "depth_weight")}, "onnx",
                                   "the model")


def test_the_skip_render_is_checked_against_the_depth_inside_the_masks(tmp_path: Path) -> None:
    """A skip render whose depth inside the mask is the object's own (the box did not skip it)
    counts as still on the object; one that ends a box's depth or more behind it does not; a
    scene without depth is not checked."""
    from nerase.steps.erase import still_on_object

    scene = simulate_and_import(tmp_path, red_box_spec(frames=3, size=(64, 48)), "still")
    z = scene.depth(0, normalized=True)
    m = scene.mask(0)
    n_still, n = still_on_object(scene, 0, m, {"depth": z})
    assert n > 20 and n_still == n
    n_still, n2 = still_on_object(scene, 0, m, {"depth": np.where(m, 1.3 * z, z)})
    assert n2 == n and n_still == 0
    half = np.where(m & (np.arange(64)[None, :] < 32), 1.3 * z, z)
    n_still, _ = still_on_object(scene, 0, m, {"depth": half})
    assert 0 < n_still < n
    assert still_on_object(scene.with_depth("none"), 0, m, {"depth": z}) == (0, 0)


def test_the_painters_depth_is_the_photo_s_and_the_field_s_where_the_photo_has_none(sim_capture, tmp_path) -> None:
    """An estimate leaves out what it is unsure of: the painters' guides (where the support is, for
    the patch painter of a never-seen area) take the stage-one field's depth there, the photo's own
    elsewhere; a frame whose depth is whole renders nothing, each frame at most once."""
    scene, _ = sim_capture
    root = tmp_path / "holes"
    shutil.copytree(scene.root, root)
    holed = Scene(root)
    f = holed.frames[0]
    own = np.load(root / f.depth)
    gap = np.zeros(own.shape, bool)
    gap[: own.shape[0] // 2] = True
    np.save(root / f.depth, np.where(gap, 0.0, own).astype(own.dtype))
    holed = Scene(root)
    rendered = []

    def field(i):
        rendered.append(i)
        return np.full(own.shape, 7.0, np.float32)

    depth = depth_or_field(holed, field)
    d0 = depth(0)
    np.testing.assert_array_equal(d0[gap], 7.0)
    np.testing.assert_allclose(d0[~gap], holed.depth(0, normalized=True)[~gap])
    np.testing.assert_array_equal(depth(1), holed.depth(1, normalized=True))
    depth(0)
    assert rendered == [0]


@pytest.fixture(scope="module")
def drifting_capture(tmp_path_factory):
    """sim_capture's scene with a phone's exposure and white-balance drift between the photos."""
    root = tmp_path_factory.mktemp("drift")
    spec = red_box_spec(frames=12, path=orbit(height_jitter=0.01, jitter=0.003),
                        effects={"exposure": {"gain_sigma": 0.15, "wb_sigma": 0.04}})
    return simulate_and_import(root, spec, "tinydrift"), root


def _reprojected_psnr(scene, root, match: bool, monkeypatch) -> float:
    import nerase.inpaint.reproject as rp

    monkeypatch.setattr(rp, "EXPOSURE_MATCH", match)
    masks, removed, n, p0 = true_views(scene, root)
    cache, se, count = {}, 0.0, 0
    for i in range(len(scene)):
        rgb, filled = reproject_fill(scene, i, plane_render(scene.frames[i], n, p0), masks, cache,
                                     plane=(n, -float(n @ p0)))
        se += float(((rgb[filled] - removed[i][filled]) ** 2).sum())
        count += int(filled.sum()) * 3
    return 10 * np.log10(count / se)


def test_sources_are_matched_to_the_frames_exposure(drifting_capture, sim_capture, monkeypatch) -> None:
    """Photos whose exposure drifts: the other photos' colours, scaled to each frame's exposure on
    the ring around its mask, fill the hole closer to the truth than their raw median; with no
    drift the match changes next to nothing (blurred means, not medians: on the checker floor the
    median of pixels matched a pixel off jumped between dark and light squares)."""
    scene, root = drifting_capture
    raw, matched = (_reprojected_psnr(scene, root, m, monkeypatch) for m in (False, True))
    assert matched > raw + 1.0, (raw, matched)
    scene, root = sim_capture
    raw, matched = (_reprojected_psnr(scene, root, m, monkeypatch) for m in (False, True))
    assert abs(matched - raw) < 0.3, (raw, matched)


def test_a_never_seen_area_painted_on_the_plane_continues_the_support(tmp_path: Path) -> None:
    """A box on a checker floor, every photo's view of the floor around it known: painted in the
    support plane's rectified picture from every photo (nsa_paint: plane), the never-seen footprint
    continues the checker (the squares the same size everywhere there) closer to the truth than
    painted in the reference frame's perspective (0.063 against 0.085 mean absolute error) and than
    a smear of the floor's mean colour."""
    from nerase.inpaint.carry import polygon_mask
    from nerase.inpaint.mosaic import look_up

    spec = red_box_spec(frames=16, size=(128, 96), objects=[{"name": "box", "shape": "box", "size": [0.2, 0.16, 0.1],
                                                             "position": [0.0, 0.0], "yaw_deg": 20,
                                                             "color": [0.9, 0.1, 0.1]}],
                        path=orbit(radius=0.7, height=0.45, height_jitter=0.01, jitter=0.003, arc_deg=360))
    scene = simulate_and_import(tmp_path, spec, "onplane")
    scene_masks(tmp_path / "scene", tmp_path / "masks", tmp_path / "sheet.png", None)
    removal_geometry(tmp_path / "scene", tmp_path / "masks", tmp_path / "geo")
    nsas, boxes = load_nsas(tmp_path / "geo" / "nsa.json"), load_boxes(tmp_path / "geo" / "box.json")
    plane = load_plane(tmp_path / "geo" / "plane.json")
    masks = [scene.mask(i) for i in range(len(scene))]
    truth = load_images(tmp_path / "gt" / "removed_all", scene.names)
    nsa = [polygon_mask(nsas[0]["frame_polygons"].get(n, []), m.shape[1], m.shape[0]) & m
           for m, n in zip(masks, scene.names, strict=True)]
    filled = [m & ~a for m, a in zip(masks, nsa, strict=True)]  # the photos show all but the footprint
    skipped = [np.where(a[..., None], 0.0, t).astype(np.float32) for a, t in zip(nsa, truth, strict=True)]

    def depth(i):
        return scene.depth(i, normalized=True)

    errs = {}
    outs = {}
    for mode in (False, True):
        out, rep = carry_nsa(scene, skipped, masks, plane, nsas, [b.center for b in boxes], "patch", filled=filled,
                             validate=1, progress=False, photo_depth=depth, on_plane=mode)
        assert rep["areas"][0].get("painted_on", "frame") == ("plane" if mode else "frame")
        errs[mode] = float(np.mean([np.abs(o - t)[a].mean() for o, t, a in zip(out, truth, nsa, strict=True) if a.any()]))
        outs[mode] = out
    # and closer than a smear: the footprint filled with the mean colour of the floor around it
    flat = []
    for t_, a, m in zip(truth, nsa, masks, strict=True):
        if a.any():
            ring = dilate(m, 6) & ~dilate(m, 1)
            flat.append(float(np.abs(t_[a] - t_[ring].mean(axis=0)).mean()))
    errs["flat"] = float(np.mean(flat))
    assert errs[True] < 0.85 * errs[False] and errs[True] < errs["flat"], errs
    assert look_up(np.zeros((4, 4), np.float32), np.full((2, 2, 2), -9, np.float32)).shape == (2, 2)


def _table_edge(outliers: float):
    """Ten photos of a grey table top (z = 0 for x < 0.1) whose edge drops to a red floor 0.5
    below, a flat 'object' covering the footprint x in [-0.12, 0.09], |y| < 0.08 (it reaches the
    edge): the colours exact, the depth exact but for a share ``outliers`` of the floor's pixels
    that see past the edge, whose depth continues the table's plane (as a depth estimated from
    photos does where it smooths over an edge). Returns Ks, c2ws, images (0-255), depths, masks and
    each pixel's ray's point on the table's plane (x, y)."""
    from nerase.camera import camera_rays, look_at

    rng = np.random.default_rng(3)
    w, h = 96, 72
    K = np.array([[80.0, 0, w / 2], [0, 80.0, h / 2], [0, 0, 1]])
    Ks, c2ws, images, depths, masks, on_plane = [], [], [], [], [], []
    for a in np.radians(np.linspace(150, 210, 10)):
        c2w = look_at(np.array([np.cos(a), np.sin(a), 0.7]), np.array([0.05, 0.0, 0.0]))
        o, d, _ = camera_rays(K, c2w, w, h, dtype=np.float64)
        d = d.reshape(h, w, 3)
        t_plane = -o[0, 2] / d[..., 2]
        p = o[0] + d * t_plane[..., None]
        on_plane.append(p[..., :2])
        table = p[..., 0] < 0.1
        wrong = ~table & (rng.random(table.shape) < outliers)
        t = np.where(table, t_plane, (-0.5 - o[0, 2]) / d[..., 2])
        p = o[0] + d * t[..., None]
        grey = 0.5 + 0.08 * np.sin(40 * p[..., 0]) * np.cos(40 * p[..., 1])
        img = np.where(table[..., None], np.stack([grey] * 3, -1), np.array([0.8, 0.2, 0.1]))
        z = np.where(wrong, t_plane, t) * (d @ c2w[:3, 2])
        Ks.append(K)
        c2ws.append(c2w)
        images.append((img * 255).astype(np.float32))
        depths.append(z)
        masks.append(table & (p[..., 0] > -0.12) & (np.abs(p[..., 1]) < 0.08))
    return Ks, c2ws, images, depths, masks, on_plane


def test_the_plane_picture_stops_where_the_support_ends(monkeypatch) -> None:
    """A never-seen footprint at a table's edge, a third of the depth past the edge wrong (on the
    plane): the cells past the edge are open air (at least half as many photos see through them
    to the floor as on them), none on the table is, and hardly any under 6 % depth noise; the footprint
    painted on the plane takes the table's grey, not the floor's red that the wrong depth put on
    the plane past the edge, and a hole pixel whose ray meets the plane past the edge keeps its
    frame's own painting."""
    from nerase.inpaint import carry
    from nerase.inpaint.mosaic import square_around

    foot = np.array([[-0.12, -0.08, 0], [0.09, -0.08, 0], [0.09, 0.08, 0], [-0.12, 0.08, 0]])
    Ks, c2ws, images, depths, masks, on_plane = _table_edge(outliers=0.35)
    sq = square_around(foot, np.array([0, 0, 1.0]), 0.0, 0.006, 0.12)
    pts = sq.points()
    mosaic, count, past = carry.plane_mosaic(sq, images, Ks, c2ws, lambda i: depths[i], masks)
    air = carry.open_air(count, past)
    x = pts[..., 0]
    assert not air[x < 0.09].any()
    assert air[x > 0.14].mean() > 0.9, air[x > 0.14].mean()
    red = (mosaic[..., 0] - mosaic[..., 1]) > 100  # the floor's colour, put on the plane by the wrong depth
    assert red[~air].any()  # the case the rule is for: without it these cells are the support's context
    inside = (x > -0.12) & (x < 0.09) & (np.abs(pts[..., 1]) < 0.08)
    assert not np.isfinite(mosaic[inside][:, 0]).any()  # never seen

    def redness(method):
        painted, support, _ = carry.plane_picture(mosaic, count, past, method)
        return float((painted[..., 0] - painted[..., 1])[inside].mean())

    # measured: Telea 0.028 (0.055 with the rule off), the patch painter 0.000 either way
    for method in ("telea", "patch"):
        assert redness(method) < 0.04, (method, redness(method))

    # a depth with 6 % noise on the exact table: 0.5 % of its seen cells taken for air (3.6 % seen
    # through, most of them not joined to the square's border)
    exact = _table_edge(outliers=0.0)[3]
    rng = np.random.default_rng(0)
    noisy = [d * (1 + 0.06 * rng.standard_normal(d.shape)) for d in exact]
    for dep, most in ((exact, 0.0), (noisy, 0.01)):
        med, n_on, n_past = carry.plane_mosaic(sq, images, Ks, c2ws, lambda i, dep=dep: dep[i], masks)
        table = np.isfinite(med[..., 0]) & (x < 0.09)
        assert carry.open_air(n_on, n_past)[table].mean() <= most, carry.open_air(n_on, n_past)[table].mean()

    # the whole step: every frame's hole, the footprint grown past the edge, filled from the picture
    h, w = masks[0].shape
    frames = [SimpleNamespace(K=K, c2w=c, width=w, height=h) for K, c in zip(Ks, c2ws, strict=True)]
    scene = SimpleNamespace(frames=frames, names=[f"f{i}" for i in range(len(frames))])
    regions = [(p[..., 0] > -0.14) & (p[..., 0] < 0.25) & (np.abs(p[..., 1]) < 0.1) for p in on_plane]
    beyond = [p[..., 0] > 0.16 for p in on_plane]
    plan = carry._CarryPlan(0, regions[0], {i: (None, r) for i, r in enumerate(regions) if i}, 0.0, {}, foot,
                            np.array([0, 0, 1.0]), 0.0)
    blue = np.array([0.1, 0.2, 0.9], np.float32)  # the frames' own painting of their holes
    out = [np.where(r[..., None], blue, im / 255).astype(np.float32) for r, im in zip(regions, images, strict=True)]
    rep = carry.paint_on_plane(scene, out, plan, masks, (images, lambda i: depths[i]), "telea", None, 5, 0.1)
    assert rep["plane_air_cells"] > 0 and rep["off_support_px"] > 0
    kept = np.concatenate([(o == blue).all(axis=2)[r & b] for o, r, b in zip(out, regions, beyond, strict=True)])
    table = np.concatenate([o[r & m][:, 2] for o, r, m in zip(out, regions, masks, strict=True)])
    assert kept.mean() > 0.95, kept.mean()  # past the edge: the frame's own
    assert np.median(table) < 0.7  # on the table: the picture's grey (blue channel 0.42-0.58), not the frame's blue

    monkeypatch.setattr(carry, "open_air", lambda count, past: np.zeros(count.shape, bool))
    assert redness("telea") > 0.05  # the rule off: the floor's red bleeds into the footprint
