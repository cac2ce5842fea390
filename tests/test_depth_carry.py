"""What no photo saw, painted once and carried by depth (nerase.inpaint.depth_carry): the depth
inside the hole completed, a point carried from a reference where it sees it and not where
something nearer hides it, and frames that agree where per-frame painting does not."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from nerase.camera import lift_depth, project_points
from nerase.inpaint.depth_carry import carry_by_depth, complete_depth, pull_from_reference
from nerase.morphology import dilate

W, H = 96, 72
K = np.array([[80.0, 0.0, (W - 1) / 2], [0.0, 80.0, (H - 1) / 2], [0.0, 0.0, 1.0]])


def _cam(x: float, z: float = -2.0) -> np.ndarray:
    """A camera at (x, 0, z) looking along +z (OpenCV axes: x right, y down)."""
    c2w = np.eye(4)
    c2w[:3, 3] = [x, 0.0, z]
    return c2w


def _wall_texture(p: np.ndarray) -> np.ndarray:
    """A smooth colour pattern on the wall z = 0 (no aliasing at these sizes)."""
    x, y = p[..., 0], p[..., 1]
    return np.stack([0.5 + 0.4 * np.sin(7 * x), 0.5 + 0.4 * np.cos(5 * y + 3 * x), 0.5 + 0.3 * np.sin(4 * (x + y))], -1)


def _view(c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The wall z = 0 seen by ``c2w``: its image and z-depth."""
    vs, us = np.mgrid[0:H, 0:W].astype(np.float64)
    z = np.full((H, W), -c2w[2, 3])
    return _wall_texture(lift_depth(z, K, c2w, us, vs)).astype(np.float32), z


def _hole(c2w: np.ndarray, lo=(-0.25, -0.2), hi=(0.25, 0.2)) -> np.ndarray:
    """The pixels of the wall's rectangle ``lo``..``hi`` (the object's place) in ``c2w``'s view."""
    vs, us = np.mgrid[0:H, 0:W].astype(np.float64)
    p = lift_depth(np.full((H, W), -c2w[2, 3]), K, c2w, us, vs)
    return (p[..., 0] > lo[0]) & (p[..., 0] < hi[0]) & (p[..., 1] > lo[1]) & (p[..., 1] < hi[1])


def test_depth_in_the_hole_is_the_field_s_then_the_plane_s_then_the_nearest() -> None:
    c2w = _cam(0.1)
    _, z = _view(c2w)
    hole = _hole(c2w)
    acc = np.zeros((H, W))
    acc[:, : W // 2] = 1.0  # the field is opaque on the left only
    field = np.where(acc > 0, 1.9, 0.0)  # and says 1.9 there
    wall = (np.array([0.0, 0.0, 1.0]), 0.0)  # z = 0: 2 in front of the camera
    d = complete_depth(K, c2w, field, acc, hole, wall)
    assert np.all(d[~hole] == 0)
    left, right = hole & (acc > 0), hole & (acc == 0)
    np.testing.assert_allclose(d[left], 1.9)
    np.testing.assert_allclose(d[right], z[right], rtol=1e-9)  # the plane along each ray: z-depth 2
    nearest = complete_depth(K, c2w, field, acc, hole, None)  # no plane: the nearest depth the hole has
    np.testing.assert_allclose(nearest[right], 1.9)
    behind = complete_depth(K, c2w, field * 0, acc * 0, hole, (np.array([0.0, 0.0, 1.0]), -5.0))  # z = 5 ahead
    assert np.all(behind[hole] > 6.9)
    away = complete_depth(K, c2w, field * 0, acc * 0, hole, (np.array([0.0, 0.0, 1.0]), 5.0))  # z = -5: behind
    assert np.all(away == 0)


def test_a_point_is_carried_where_the_reference_sees_it_and_not_where_something_nearer_hides_it() -> None:
    ref, tgt = _cam(-0.3), _cam(0.3)
    img_r, z_r = _view(ref)
    _, z_t = _view(tgt)
    region = np.ones((H, W), bool)
    where = _hole(tgt)
    cols, ok = pull_from_reference(K, tgt, z_t, where, K, ref, z_r, img_r, region)
    assert ok.all()
    vs, us = np.nonzero(where)
    truth = _wall_texture(lift_depth(z_t[vs, us], K, tgt, us.astype(float), vs.astype(float)))
    assert np.abs(cols - truth).max() < 0.03  # bilinear resampling of a smooth texture
    occluded = z_r.copy()
    uv, _ = project_points(lift_depth(z_t[vs, us], K, tgt, us.astype(float), vs.astype(float)), K, ref)
    occluded[np.clip(np.rint(uv[:, 1]).astype(int), 0, H - 1), np.clip(np.rint(uv[:, 0]).astype(int), 0, W - 1)] = 1.0
    _, ok2 = pull_from_reference(K, tgt, z_t, where, K, ref, occluded, img_r, region)
    assert not ok2.any()  # something at depth 1 in front of the wall hides it from the reference
    _, ok3 = pull_from_reference(K, tgt, z_t, where, K, ref, z_r, img_r, np.zeros_like(region))
    assert not ok3.any()  # only what the reference painted is carried


def _scene(xs, zs=None) -> SimpleNamespace:
    zs = zs or [-2.0] * len(xs)
    return SimpleNamespace(frames=[SimpleNamespace(K=K, c2w=_cam(x, z), width=W, height=H, name=f"f{i}")
                                   for i, (x, z) in enumerate(zip(xs, zs, strict=True))])


@pytest.mark.parametrize("method", ["telea", "shiftmap"])
def test_painted_once_the_frames_agree_where_painted_each_their_own_they_do_not(method) -> None:
    """Five views of a wall, from nearer and farther, with a hole no photo saw: carried by
    depth, every frame shows the reference's painting at each point of the wall; painted per frame
    (the baseline), the same points differ from frame to frame (beyond what the measure itself
    gives the true wall: nearest pixels of a texture), several times more."""
    from nerase.inpaint.per_frame import inpaint_rest

    xs = [-0.4, -0.2, 0.0, 0.2, 0.4]
    scene = _scene(xs, [-2.0, -1.6, -2.4, -1.8, -2.2])  # nearer and farther: each frame's hole its own size
    views = [_view(f.c2w) for f in scene.frames]
    masks = [_hole(f.c2w) for f in scene.frames]
    rng = np.random.default_rng(0)
    images = [np.where(m[..., None], rng.uniform(0, 1, (H, W, 3)), v[0]).astype(np.float32)
              for v, m in zip(views, masks, strict=True)]  # the hole holds a ghost to be replaced
    filled = [np.zeros_like(m) for m in masks]
    renders = {i: {"depth": v[1], "acc": np.ones((H, W))} for i, v in enumerate(views)}
    wall = (np.array([0.0, 0.0, 1.0]), 0.0)
    out, rep = carry_by_depth(scene, images, masks, filled, renders, wall, method=method)
    per_frame, _, _ = inpaint_rest(images, masks, filled, method)
    assert len(rep["references"]) >= 1 and rep["depth_carried_share"] > 0.95

    def disagreement(imgs) -> float:
        """Mean difference, over pairs of frames, of the colours at the same wall points."""
        errs = []
        for a in range(len(xs)):
            for b in range(a + 1, len(xs)):
                fa, fb = scene.frames[a], scene.frames[b]
                vs, us = np.nonzero(masks[a])
                p = lift_depth(views[a][1][vs, us], K, fa.c2w, us.astype(float), vs.astype(float))
                uv, _ = project_points(p, K, fb.c2w)
                ui, vi = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
                inside = (ui >= 0) & (ui < W) & (vi >= 0) & (vi < H)
                inside[inside] &= masks[b][vi[inside], ui[inside]]
                errs.append(np.abs(imgs[a][vs[inside], us[inside]] - imgs[b][vi[inside], ui[inside]]).mean())
        return float(np.mean(errs))

    carried, own = disagreement(out), disagreement(per_frame)
    floor = disagreement([v[0] for v in views])  # the measure's own, on the true wall (nearest pixels)
    assert carried - floor < 0.3 * (own - floor), (carried, own, floor)
    assert all(np.all((o >= 0) & (o <= 1)) for o in out)
    for o, img, m in zip(out, images, masks, strict=True):
        np.testing.assert_array_equal(o[~m], img[~m])  # outside the hole the photo stays


def test_the_reference_painting_gets_the_hole_s_depth_and_the_configured_depth_weight(monkeypatch) -> None:
    """The painter of a reference frame is given the hole's completed depth as its guide (the wall's,
    not zeros) and ``depth_weight`` as configured; the per-frame rest painting none (it has no depth)."""
    import nerase.inpaint.depth_carry as dc

    scene = _scene([-0.2, 0.0, 0.2])
    views = [_view(f.c2w) for f in scene.frames]
    masks = [_hole(f.c2w) for f in scene.frames]
    calls = []

    def painter(image, hole, method, radius, model, depth=None, depth_weight=None):
        calls.append((depth, depth_weight, hole))
        return np.where(hole[..., None], 0.5, image).astype(np.float32)

    monkeypatch.setattr(dc, "inpaint", painter)
    renders = {i: {"depth": v[1], "acc": np.ones((H, W))} for i, v in enumerate(views)}
    none = [np.zeros((H, W), bool)] * 3
    _, rep = carry_by_depth(scene, [v[0] for v in views], masks, none, renders, (np.array([0.0, 0.0, 1.0]), 0.0),
                            method="patch", depth_weight=3.5)
    assert len(calls) == len(rep["references"]) >= 1
    for (depth, weight, hole), ref in zip(calls, rep["references"], strict=True):
        i = int(ref.removeprefix("f"))
        assert weight == 3.5
        np.testing.assert_allclose(depth[hole], views[i][1][hole], rtol=1e-5)  # the wall's depth in the hole


def test_a_never_seen_area_is_painted_from_the_support_around_it() -> None:
    """What the patch painter of a never-seen area gets (nerase.inpaint.carry.plane_guide): inside
    the mask the support plane's z-depth along each ray (a wall at z = 0 seen face-on from 2 m: 2
    everywhere), outside the photo's own depth; its patches only from pixels the photo's depth puts
    on the plane (not the nearer thing beside the hole, nor where the photo has no depth); without
    depth, no restriction."""
    from nerase.geometry.plane import PlaneFit
    from nerase.inpaint.carry import plane_guide

    c2w = _cam(0.0)
    region = _hole(c2w)
    wall = PlaneFit(np.array([0.0, 0.0, 1.0]), 0.0, 0.0, 1.0, 1.0, 100)
    own = _view(c2w)[1].copy()
    own[:, :20] = 1.5  # something nearer on the left
    own[:5] = 0.0  # no depth along the top
    guide, source = plane_guide(K, c2w, region, wall, own)
    np.testing.assert_allclose(guide[region], 2.0, rtol=1e-6)
    assert (guide[~region] == own[~region]).all()
    assert not source[region].any() and not source[:, :20].any() and not source[:5].any()
    assert source[5:, 20:][~region[5:, 20:]].all()
    guide, source = plane_guide(K, c2w, region, wall, None)
    assert source is None and (guide[~region] == 0).all()


def test_nothing_to_carry_or_no_depth() -> None:
    scene = _scene([-0.2, 0.2])
    views = [_view(f.c2w) for f in scene.frames]
    images = [v[0] for v in views]
    none = [np.zeros((H, W), bool)] * 2
    out, rep = carry_by_depth(scene, images, none, none, {}, None)
    assert rep["references"] == [] and rep["depth_carried_share"] == 0.0 and rep["inpainted_rest_px"] == 0
    masks = [_hole(f.c2w) for f in scene.frames]
    out, rep = carry_by_depth(scene, images, masks, none, {}, None)  # no skip render: painted in each frame
    assert rep["references"] == [] and rep["inpainted_rest_px"] == sum(int(m.sum()) for m in masks)


def test_the_carried_painting_takes_each_frame_s_exposure() -> None:
    """A frame 0.06 brighter than the reference (exposure drift): what it takes from the
    reference is made as bright, measured on the photos around the hole at the same points."""
    from nerase.inpaint.depth_carry import exposure_shift, nearest_depth

    scene = _scene([-0.3, 0.0, 0.3], [-1.8, -2.0, -2.2])
    views = [_view(f.c2w) for f in scene.frames]
    masks = [_hole(f.c2w) for f in scene.frames]
    images = [np.clip(v[0] + (0.06 if i == 2 else 0.0), 0, 1).astype(np.float32) for i, v in enumerate(views)]
    f2, f0 = scene.frames[2], scene.frames[0]
    shift = exposure_shift(K, f2.c2w, images[2], masks[2], nearest_depth(np.where(masks[2], views[2][1], 0)), K,
                           f0.c2w, images[0],
                           masks[0])
    np.testing.assert_allclose(shift, 0.06, atol=0.01)
    none = [np.zeros_like(m) for m in masks]
    renders = {i: {"depth": v[1], "acc": np.ones((H, W))} for i, v in enumerate(views)}
    out, rep = carry_by_depth(scene, images, masks, none, renders, None)
    k = [i for i in range(3) if scene.frames[i].name not in rep["references"]]
    assert 2 in k  # frame 2 took the painting of a reference of the other exposure
    truth2 = np.clip(views[2][0] + 0.06, 0, 1)
    inner = masks[2] & ~dilate(~masks[2], 3)  # off the hole's edge, where painting is smooth
    assert abs(float(np.median((out[2] - truth2)[inner]))) < 0.02


def test_a_wide_sweep_takes_further_references_for_what_the_first_does_not_see() -> None:
    """An object 1 in front of the wall hides another part of it from each of 24 cameras along a
    1.6 wide line: no one frame's painting covers every frame's hole, so further references are
    painted (each with enough of its hole still uncovered), and most of the hole is painted once."""
    xs = list(np.linspace(-0.8, 0.8, 24))
    scene = _scene(xs)
    vs, us = np.mgrid[0:H, 0:W].astype(np.float64)
    masks = []
    for f in scene.frames:  # the pixels whose ray meets the object, a square of half-size 0.15 at z = -1
        p = lift_depth(np.ones((H, W)), K, f.c2w, us, vs)  # z-depth 1: the plane z = -1
        masks.append((np.abs(p[..., 0]) < 0.15) & (np.abs(p[..., 1]) < 0.15))
    views = [_view(f.c2w) for f in scene.frames]
    images = [v[0] for v in views]
    none = [np.zeros_like(m) for m in masks]
    renders = {i: {"depth": v[1], "acc": np.ones((H, W))} for i, v in enumerate(views)}
    _, rep = carry_by_depth(scene, images, masks, none, renders, (np.array([0.0, 0.0, 1.0]), 0.0))
    assert len(rep["references"]) >= 2 and rep["depth_carried_share"] > 0.9, rep["references"]
