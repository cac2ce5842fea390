"""Importers on the real shared captures (../shared/data); skipped when the data is absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import shared_scene

from nerase.importers import detect_format, import_scene
from nerase.io import InputError
from nerase.scene import Scene

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """Import each shared scene once per test module, with the options of config/shared_data.yaml."""
    cache: dict[str, Scene] = {}

    def get(name: str, options: dict) -> Scene:
        if name not in cache:
            out = tmp_path_factory.mktemp(name) / "scene"
            import_scene(shared_scene(name), out, name, options)
            cache[name] = Scene(out)
        return cache[name]

    return get


FOX = {"skip_missing_images": True, "downscale": 8, "holdout": {"every": 8}}
LABELFUSION = {"sequence": "masks", "depth": {"scale": 1e-4, "shift": 3}}


def test_formats_detected() -> None:
    for name, fmt in [("fox", "transforms"), ("lego", "transforms"), ("statue", "llff"), ("labelfusion", "rgbd")]:
        assert detect_format(shared_scene(name)) == fmt


def test_fox_protocol_split(imported) -> None:
    scene = imported("fox", FOX)
    assert len(scene) == 50
    assert [scene.frames[i].name for i in scene.indices("eval")] == ["0001", "0012", "0027", "0042", "0073", "0089", "0110"]
    assert (scene.frames[0].width, scene.frames[0].height) == (135, 240)
    # object-centred capture: the point nearest to all optical axes is in front of every camera
    a, b = np.zeros((3, 3)), np.zeros(3)
    for f in scene.frames:
        d = f.c2w[:3, 2]
        p = np.eye(3) - np.outer(d, d)
        a += p
        b += p @ f.c2w[:3, 3]
    focus = np.linalg.solve(a, b)
    assert all((focus - f.c2w[:3, 3]) @ f.c2w[:3, 2] > 0 for f in scene.frames)


def test_fox_needs_the_skip_option(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"17 referenced image\(s\) missing"):
        import_scene(shared_scene("fox"), tmp_path / "s", "fox", {"downscale": 8})


def test_lego_alpha_mask(imported) -> None:
    scene = imported("lego", {"downscale": 4, "holdout": {"every": 8}})
    assert len(scene) == 100 and scene.meta["has_masks"]
    m = scene.mask(0)
    assert 0.05 < m.mean() < 0.6
    outside = scene.image(0)[~m].mean(axis=-1)  # white background outside the object (soft edges aside)
    assert np.median(outside) == 255 and np.mean(outside > 200) > 0.97


def test_statue_uses_images_2_and_its_masks(imported) -> None:
    scene = imported("statue", {"downscale": 2})
    assert len(scene) == 29 and scene.meta["has_masks"]
    f = scene.frames[0]
    assert (f.width, f.height) == (504, 378)
    np.testing.assert_allclose(f.K[0, 0], 740.325 / 2, rtol=1e-6)
    assert 0.01 < scene.mask(0).mean() < 0.5


def _reprojection_residuals(scene: Scene, i: int, j: int, stride: int = 4) -> np.ndarray:
    fi, fj = scene.frames[i], scene.frames[j]
    di, dj = scene.depth(i), scene.depth(j)
    v, u = np.mgrid[0 : fi.height : stride, 0 : fi.width : stride]
    z = di[v, u].astype(np.float64)
    ok = z > 0
    u, v, z = u[ok], v[ok], z[ok]
    pc = np.stack([(u - fi.K[0, 2]) / fi.K[0, 0] * z, (v - fi.K[1, 2]) / fi.K[1, 1] * z, z], 1)
    pw = pc @ fi.c2w_world[:3, :3].T + fi.c2w_world[:3, 3]
    w2c = np.linalg.inv(fj.c2w_world)
    q = pw @ w2c[:3, :3].T + w2c[:3, 3]
    uj = np.round(fj.K[0, 0] * q[:, 0] / q[:, 2] + fj.K[0, 2]).astype(int)
    vj = np.round(fj.K[1, 1] * q[:, 1] / q[:, 2] + fj.K[1, 2]).astype(int)
    inside = (q[:, 2] > 0) & (uj >= 0) & (uj < fj.width) & (vj >= 0) & (vj < fj.height)
    zj = dj[vj[inside], uj[inside]]
    return np.abs(zj[zj > 0] - q[inside, 2][zj > 0])


def test_labelfusion_depth_reprojects_consistently(imported) -> None:
    """Depth lifted through one frame's pose lands on the surface seen in other frames."""
    scene = imported("labelfusion", LABELFUSION)
    assert len(scene) == 15 and scene.meta["has_depth"] and scene.meta["has_masks"]
    for i, j in [(0, 3), (0, 7), (5, 14)]:
        res = _reprojection_residuals(scene, i, j)
        assert len(res) > 500
        assert np.median(res) < 0.02, f"frames {i}->{j}: median residual {np.median(res):.4f} m"


def test_labelfusion_object_lands_on_one_spot(imported) -> None:
    """The masked object's depth points from different frames meet in one place in the world."""
    scene = imported("labelfusion", LABELFUSION)
    centres = []
    for i, f in enumerate(scene.frames):
        d, m = scene.depth(i), scene.mask(i)
        v, u = np.nonzero(m & (d > 0))
        if len(u) < 50:
            continue
        z = d[v, u].astype(np.float64)
        pc = np.stack([(u - f.K[0, 2]) / f.K[0, 0] * z, (v - f.K[1, 2]) / f.K[1, 1] * z, z], 1)
        centres.append(np.median(pc @ f.c2w_world[:3, :3].T + f.c2w_world[:3, 3], axis=0))
    centres = np.array(centres)
    assert len(centres) >= 5
    spread = np.linalg.norm(centres - np.median(centres, axis=0), axis=1)
    cam_extent = np.ptp(np.array([f.c2w_world[:3, 3] for f in scene.frames]), axis=0).max()
    assert np.median(spread) < 0.1, spread
    assert np.median(spread) < cam_extent


def test_labelfusion_wrong_depth_scale_is_inconsistent(tmp_path: Path) -> None:
    """The consistency check can fail: millimetre units (the wrong reading) do not reproject."""
    import_scene(shared_scene("labelfusion"), tmp_path / "s", "lf", {"sequence": "masks"})
    res = _reprojection_residuals(Scene(tmp_path / "s"), 0, 7)
    assert len(res) == 0 or np.median(res) > 0.2
