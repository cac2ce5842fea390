"""The field's grid frame (content cube), resampling into another frame, and pruning by weight."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from tiny_scene import floor, orbit, simulate_and_import, tiny_spec

from nerase.camera import FAR_T, NEAR_T, camera_rays
from nerase.field.config import make_config
from nerase.field.content import MARGIN, content_cube, field_points
from nerase.field.grid import AdamConfig, FieldSpec, VoxelField, cell_vertices, ray_cells
from nerase.field.torch_field import march, render_torch
from nerase.field.train import train
from nerase.io import InputError
from nerase.scene import Scene

BLOB = np.array([0.2, 0.0, -0.1])


def blob_field(resolution=33, fog=-9.0, center=None, half=1.0) -> VoxelField:
    """A dense ball (radius 0.3 at BLOB, colour varying with position) in faint fog filling the unit cube."""
    spec = FieldSpec(resolution=resolution, sh_degree=0, density_shift=0.0, background=[0.0, 0.0, 0.0],
                     center=center, half=half)
    f = VoxelField.create(spec, threads=2)
    n, c = resolution, spec.channels
    g = np.linspace(-2, 2, n)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1)  # grid units = scene units for the default frame
    p = f.params.reshape(n, n, n, c)
    r = np.linalg.norm(x - BLOB, axis=-1)
    p[..., 0] = np.where(r < 0.3, 6.0, np.where(np.abs(x).max(-1) <= 1.0, fog, -20.0))  # no fog out to r_max
    p[..., 1:] = 2.0 * x[..., :3]
    return f


def cameras(k=6, radius=1.6, size=24):
    out = []
    for a in np.linspace(0, 2 * np.pi, k, endpoint=False):
        cam = BLOB + radius * np.array([np.cos(a), 0.3, np.sin(a)])
        z = BLOB - cam
        z /= np.linalg.norm(z)
        xv = np.cross([0.0, 1.0, 0.0], z)
        xv /= np.linalg.norm(xv)
        c2w = np.eye(4)
        c2w[:3, :3] = np.stack([xv, np.cross(z, xv), z], axis=1)
        c2w[:3, 3] = cam
        K = np.array([[2.0 * size, 0, size / 2], [0, 2.0 * size, size / 2], [0, 0, 1.0]])
        out.append(camera_rays(K, c2w, size, size)[:2])
    o = np.concatenate([c[0] for c in out]).astype(np.float32)
    d = np.concatenate([c[1] for c in out]).astype(np.float32)
    return o, d, np.full(len(o), NEAR_T, np.float32), np.full(len(o), FAR_T, np.float32)


def test_a_frame_is_the_same_field_seen_through_its_similarity() -> None:
    """A field in frame (c, h) renders the rays (o - c) / h of the default frame, depths times h."""
    a = blob_field(center=[0.1, -0.2, 0.3], half=0.6)
    b = VoxelField(spec=replace(a.spec, center=None, half=1.0), params=a.params, threads=2)
    b.occ = a.occ
    o, d, n, f = cameras(3)
    ra = a.render(o, d, n, f)
    rb = b.render((o - np.array([0.1, -0.2, 0.3])) / 0.6, d, n / 0.6, f / 0.6)
    np.testing.assert_allclose(ra["rgb"], rb["rgb"], atol=2e-5)
    np.testing.assert_allclose(ra["depth"], rb["depth"] * 0.6, rtol=1e-4, atol=1e-5)
    assert a.spec.voxel == pytest.approx(0.6 * 4.0 / 32)


def test_refit_into_a_content_cube_keeps_the_renders() -> None:
    f = blob_field(resolution=49)
    o, d, n, fa = cameras(4)
    before = f.render(o, d, n, fa)
    f.refit(49, BLOB, 0.45)
    assert f.spec.half == 0.45 and f.spec.voxel == pytest.approx(0.45 * 4 / 48)
    after = f.render(o, d, n, fa)
    hit = before["acc"] > 0.5
    assert hit.mean() > 0.2
    # the ball's edge moves by up to a voxel of the coarser grid; everywhere else the same
    assert np.mean(np.abs(after["acc"] - before["acc"])) < 0.02
    assert np.median(np.abs(after["rgb"][hit] - before["rgb"][hit])) < 0.02
    assert np.median(np.abs(after["depth"][hit] - before["depth"][hit])) < 0.25 * 4 / 48  # a quarter of a voxel


def test_pruning_empties_fog_and_keeps_every_cell_a_ray_saw_as_opaque() -> None:
    f = blob_field(fog=-6.0)  # fog: sigma 2.5e-3 per unit, above the occupancy threshold
    o, d, n, fa = cameras(6)
    f.update_occupancy()
    occupied = int(f.occ.sum())
    before = f.render(o, d, n, fa)
    params0 = f.params.copy()
    fwd = f.render_for_training(o, d, n, fa)
    zero = np.zeros(len(o), np.float32)
    f.backward(o, d, n, fa, fwd, np.zeros((len(o), 3), np.float32), zero, zero)
    f.gbufs[:] = 0.0
    pruned = f.prune(1e-3)
    assert pruned > occupied // 4, (pruned, occupied)
    # every sample an opaque ray weighted by 1e-3 or more (the torch reference marches every step): its cell stays
    hit = before["acc"] > 0.5
    t = {k: torch.from_numpy(np.ascontiguousarray(v[hit])).double() for k, v in zip("odnf", (o, d, n, fa), strict=True)}
    ref = render_torch(torch.from_numpy(params0).double(), f.spec, t["o"], t["d"], t["n"], t["f"])
    t_mid, *_ = march(t["o"], t["d"], t["n"], t["f"], f.spec.step_length, f.spec.r_max, f.spec.max_samples)
    heavy = (ref["weights"] >= 1e-3).numpy()
    pts = (t["o"][:, None, :] + t_mid[..., None] * t["d"][:, None, :]).numpy()[heavy]
    assert len(pts) > hit.sum()
    m = f.cells
    cell = np.clip(((np.clip(pts, -1, 1) + 2.0) * (m / 4.0)).astype(int), 0, m - 1)
    assert f.occ[cell[:, 0], cell[:, 1], cell[:, 2]].all()
    after = f.render(o, d, n, fa)
    assert np.abs(after["rgb"] - before["rgb"]).max() < 0.02
    assert after["samples"].mean() < 0.6 * before["samples"].mean(), (before["samples"].mean(), after["samples"].mean())
    # pruned cells stay empty through an occupancy update and an upsampling
    f.update_occupancy()
    assert int(f.occ.sum()) <= occupied - pruned
    f.upsample(65)
    f.update_occupancy()
    up = f.render(o, d, n, fa)
    assert up["samples"].mean() < 0.6 * 2 * before["samples"].mean()
    assert np.median(np.abs(up["rgb"][hit] - before["rgb"][hit])) < 0.02


def test_pruning_leaves_cells_no_ray_sampled() -> None:
    f = blob_field(fog=-6.0)
    f.update_occupancy()
    occ = f.occ.copy()
    assert f.prune(1e-3) == 0 and np.array_equal(f.occ, occ)


def test_content_cube_is_robust_and_refuses_too_few_points() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.3, 0.3, (20000, 3)) + [0.4, -0.1, 0.2]
    pts[:100] = rng.uniform(-50, 50, (100, 3))  # flying pixels, far away
    centre, half = content_cube(pts)
    np.testing.assert_allclose(centre, [0.4, -0.1, 0.2], atol=0.02)
    assert half == pytest.approx(0.3 * (1 + MARGIN), rel=0.05)
    assert content_cube(pts[:50]) is None
    assert content_cube(np.full((500, 3), np.nan)) is None


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory) -> Scene:
    spec = tiny_spec(path=orbit(height=0.45), support=floor(texture="plain"))
    return simulate_and_import(tmp_path_factory.mktemp("tiny"), spec, "tiny", {"holdout": {"every": 5}})


FAST = {"resolution_schedule": [[0, 24], [30, 32]], "batch_rays": 1024, "max_steps": 60, "max_time_s": 60,
        "eval_every_s": 1000.0, "threads": 2, "depth_weight": 0.0}


def test_training_places_the_grid_from_depth_or_the_coarse_field(tiny_scene: Scene) -> None:
    _, rep = train(tiny_scene, make_config("fast", **FAST, content="depth"), progress=False)
    frame = rep["grid_frame"]
    assert frame["source"] == "sensor depth" and 0.05 <= frame["half"] <= 1.0
    fld, rep = train(tiny_scene, make_config("fast", **FAST, content="field"), progress=False)
    frame = rep["grid_frame"]
    assert frame["source"] == "coarse field" and frame["half"] == fld.spec.half and fld.n == 32
    _, rep = train(tiny_scene.with_depth("none"), make_config("fast", **FAST, content="auto"), progress=False)
    assert rep["grid_frame"]["source"] == "coarse field"
    with pytest.raises(InputError, match="needs depth"):
        train(tiny_scene.with_depth("none"), make_config("fast", **FAST, content="depth"), progress=False)
    with pytest.raises(ValueError, match="content must be"):
        make_config("fast", content="box")


def test_content_cube_stays_inside_the_normalization_cube_with_a_far_background() -> None:
    """A third of the rays end far out (a background in the contracted shell): the cube covers
    the content and leans toward the background, never past the normalization's cube."""
    rng = np.random.default_rng(1)
    near = rng.uniform(-0.2, 0.2, (20000, 3))
    far = rng.normal(0, 1, (10000, 3)) * 30 + [40.0, 0, 0]
    centre, half = content_cube(np.concatenate([near, far]))
    assert np.all(np.abs(centre) + half <= 1.0 + 1e-9)
    assert np.all(centre - half <= -0.2) and np.all(centre + half >= 0.2)


def test_field_points_ignore_fog_in_the_contracted_shell() -> None:
    """A young field's fog beyond the normalization's cube (where a white background's misses end)
    is no content: the points lie on the ball only."""
    f = blob_field(fog=-30.0)
    n, c = f.n, f.spec.channels
    g = np.linspace(-2, 2, n)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1)
    p = f.params.reshape(n, n, n, c)
    p[..., 0] = np.where(np.abs(x).max(-1) > 1.2, 3.0, p[..., 0])  # an opaque shell
    o, d, near, far = cameras(6, radius=0.75)  # the cameras inside the normalization's cube, as imported
    pts = field_points(f, o, d, NEAR_T, FAR_T, np.random.default_rng(0))
    assert len(pts) > 200
    assert np.quantile(np.linalg.norm(pts - BLOB, axis=1), 0.99) < 0.35
    centre, half = content_cube(pts)
    np.testing.assert_allclose(centre, BLOB, atol=0.05)
    assert 0.15 < half < 0.45  # the rays end inside the half-transparent ball, not on its surface


def test_ray_cells_follow_the_grid_frame_and_the_contraction() -> None:
    spec = FieldSpec(resolution=33, sh_degree=0, center=[0.5, 0.0, 0.0], half=0.5)
    o, d = np.array([[0.5, 0.0, -3.0]]), np.array([[0.0, 0.0, 1.0]])
    cells = ray_cells(spec, o, d, NEAR_T, FAR_T)
    m = cells.shape[0]
    hit = np.argwhere(cells)
    # one column along z through the frame's centre, nothing off it: from the start (grid z -5.9,
    # contracted -1.83: vertex index 1.36 of 33, voxel 1, cell 0) to the far end (cell m - 1)
    assert set(map(tuple, hit[:, :2])) <= {(7, 7), (7, 8), (8, 7), (8, 8)}
    assert sorted(set(hit[:, 2])) == list(range(m))
    assert not ray_cells(spec, np.zeros((0, 3)), np.zeros((0, 3)), NEAR_T, FAR_T).any()
    with pytest.raises(ValueError, match="0 < near < far"):
        ray_cells(spec, o, d, NEAR_T, np.inf)
    # every vertex of the voxels over a marked cell, and no other
    one = np.zeros_like(cells)
    one[3, 4, 5] = True
    verts = cell_vertices(one, 33)
    assert verts[6:9, 8:11, 10:13].all() and verts.sum() <= 4**3


def test_revive_reopens_pruned_space_to_training_and_keeps_it_from_pruning() -> None:
    """A pruned (floored, unoccupied) region has no gradient: an opaque target along rays through it
    is never learned, unless the rays reopen it first; keeping it from pruning alone does not."""
    o, d, n, fa = cameras(2)
    white = np.ones((len(o), 3), np.float32)
    zero = np.zeros(len(o), np.float32)
    accs = {}
    for mode in ("off", "keep", "open", "reopen"):
        f = blob_field(fog=-9.0)
        p = f.params.reshape(f.n**3, f.spec.channels)
        p[:, 0] = -20.0  # nothing anywhere: the ball gone, and every cell pruned
        f.pruned[:] = True
        f.occ[:] = 0
        if mode != "off":
            assert f.revive(o, d, float(n.min()), float(fa.max()), reopen=mode != "keep", keep=mode != "reopen") > 0
            assert f.kept.any() == (mode != "reopen") and np.isfinite(f.params).all()
            assert (f.occ.any() and not f.pruned.all()) == (mode != "keep")
        for _ in range(60):
            fwd = f.render_for_training(o, d, n, fa)
            f.backward(o, d, n, fa, fwd, 2 * (fwd["rgb"] - white) / len(o), zero, zero)
            f.adam(AdamConfig(lr_density=0.2, lr_color=0.2))
            f.update_occupancy()
        if mode == "open":  # revived cells are kept: a pruning now leaves them (and everything else pruned stays)
            kept = f.kept.copy()
            f.prune(0.5)
            assert not (f.pruned & kept).any()
        accs[mode] = float(f.render(o, d, n, fa)["acc"].mean())
    assert accs["off"] < 1e-3 and accs["keep"] < 1e-3 and accs["open"] > 0.5 and accs["reopen"] > 0.5, accs


def test_kept_cells_are_never_pruned() -> None:
    f = blob_field(fog=-6.0)  # fog a training ray weights below 1e-3: pruned (the test above)
    o, d, n, fa = cameras(6)
    f.update_occupancy()
    f.revive(o[::5], d[::5], NEAR_T, FAR_T, reopen=False)
    kept = f.kept.copy()
    fwd = f.render_for_training(o, d, n, fa)
    zero = np.zeros(len(o), np.float32)
    f.backward(o, d, n, fa, fwd, np.zeros((len(o), 3), np.float32), zero, zero)
    f.gbufs[:] = 0.0
    assert f.prune(1e-3) > 0  # fog elsewhere is pruned ...
    assert kept.any() and not (f.pruned & kept).any()  # ... the kept cells never


def test_both_backends_revive_the_same_cells_and_densities() -> None:
    from nerase.field.torch_field import TorchVoxelField

    f = blob_field(fog=-9.0)
    f.params.reshape(f.n**3, f.spec.channels)[::3, 0] = -15.0
    f.occ[:] = 0
    t = TorchVoxelField.from_state(f.state(), device="cpu")
    o, d, n, fa = cameras(1)
    assert f.revive(o[::7], d[::7], NEAR_T, FAR_T) == t.revive(o[::7], d[::7], NEAR_T, FAR_T) > 0
    np.testing.assert_array_equal(t.tparams.detach().numpy(), f.params)
    np.testing.assert_array_equal(t.occ_t.numpy(), f.occ)
