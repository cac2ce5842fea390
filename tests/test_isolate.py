"""Object isolation from a few views' masks (seed 001): the carve, the seed's optimisation, the box
on the support plane; the hard cases (a view where the object is absent, a mask cut by the border)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from tiny_scene import simulate_and_import, tiny_spec

from nerase.edit.isolate import IsolateConfig, box_in_normalized, isolate, pick_views, refine
from nerase.field.grid import FieldSpec, VoxelField
from nerase.field.render import render_view
from nerase.geometry.box import box_iou, points_in_box
from nerase.geometry.plane import PlaneFit
from nerase.io import InputError, read_json

N = 97


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A tiny simulated box on a floor, and a field that holds exactly its truth (box + floor slab)."""
    root = tmp_path_factory.mktemp("iso")
    scene = simulate_and_import(root, tiny_spec("iso", frames=12, size=(96, 72)), "iso")
    truth = read_json(root / "gt" / "scene.json")
    nfw = np.asarray(scene.meta["normalization"]["normalized_from_world"])
    box = box_in_normalized(truth["objects"][0]["box"], nfw)
    s = float(np.cbrt(np.linalg.det(nfw[:3, :3])))
    n_w, d_w = np.asarray(truth["plane"]["normal"]), truth["plane"]["offset"]
    centre_w = -nfw[:3, 3] / s  # x_n = s x_w + t
    plane = PlaneFit(n_w, s * (n_w @ centre_w + d_w), 0.0, 1.0, 1.0, 100)
    fld = VoxelField.create(FieldSpec(resolution=N, sh_degree=0, density_shift=0.0), threads=2)
    xs = np.linspace(-2, 2, N)
    X, Y, Z = np.meshgrid(xs, xs, xs, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    h = pts @ plane.normal + plane.offset
    solid = points_in_box(pts, box) | ((h < 0) & (h > -0.05) & (np.abs(pts).max(1) < 1))
    fld.params.reshape(N, N, N, -1)[..., 0] = np.where(solid, 40.0, -40.0).reshape(N, N, N)
    names = {f.name: i for i, f in enumerate(scene.frames)}
    masks = {names[p.stem]: np.asarray(Image.open(p)) > 127 for p in (root / "gt" / "masks" / "box").glob("*.png")}

    def depth_fn(i):
        out = render_view(fld, scene, i)
        return np.where(out["acc"] >= 0.5, out["depth"], 0.0)

    return scene, fld, box, plane, masks, depth_fn


@pytest.mark.parametrize("views", [2, 3, 4])
def test_isolation_from_a_few_true_masks_finds_the_box(world, views) -> None:
    scene, fld, truth, plane, masks, depth_fn = world
    chosen = pick_views(scene, masks, views)
    assert len(chosen) == views
    iso = isolate(fld, scene, masks, chosen, plane, depth_fn, IsolateConfig(steps=100))
    iou = box_iou(iso.box, truth)
    # measured on this exact field with true masks: 2 views 0.858, 3 views 0.841, 4 views 0.850 (the
    # refinement moves about 0.3 % of the vertices and none of these IoUs)
    assert iou > 0.78, (views, iou, iso.info)
    assert np.isfinite(iso.points).all() and iso.info["isolated"] > 0


def test_a_view_without_the_object_is_named(world) -> None:
    scene, fld, _, plane, masks, depth_fn = world
    chosen = pick_views(scene, masks, 2)
    empty = dict(masks)
    empty[chosen[1]] = np.zeros_like(masks[chosen[1]])
    with pytest.raises(InputError, match=scene.frames[chosen[1]].name):
        isolate(fld, scene, empty, chosen, plane, depth_fn)
    with pytest.raises(InputError, match="no training frame has a non-empty mask"):
        pick_views(scene, {i: np.zeros_like(m) for i, m in masks.items()}, 3)


def test_a_mask_cut_by_the_image_border_still_isolates(world) -> None:
    """One view turned (principal point moved by half the image) so the object leaves it at the
    border: its mask, made by the field's box alone, is cut there; the vertices outside that image
    are not carved by it."""
    import copy

    scene, fld, truth, plane, masks, depth_fn = world
    chosen = pick_views(scene, masks, 3)
    moved = copy.deepcopy(scene)
    fr = moved.frames[chosen[0]]
    fr.K[0, 2] += 0.5 * fr.width * np.sign(np.asarray(masks[chosen[0]]).nonzero()[1].mean() - fr.width / 2 + 1e-9)
    box_only = copy.deepcopy(fld)
    g = box_only.params.reshape(N, N, N, -1)
    xs = np.linspace(-2, 2, N)
    X, Y, Z = np.meshgrid(xs, xs, xs, indexing="ij")
    inside = points_in_box(np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1), truth).reshape(N, N, N)
    g[..., 0] = np.where(inside, 40.0, -40.0)
    cut = dict(masks)
    cut[chosen[0]] = render_view(box_only, moved, chosen[0])["acc"] >= 0.5
    m = cut[chosen[0]]
    assert m.any() and (m[:, 0].any() or m[:, -1].any())  # the object touches the border
    assert m.sum() < 0.8 * masks[chosen[0]].sum()  # and part of it is outside the image

    def moved_depth(i):
        out = render_view(fld, moved, i)
        return np.where(out["acc"] >= 0.5, out["depth"], 0.0)

    iso = isolate(fld, moved, cut, chosen, plane, moved_depth, IsolateConfig(steps=100))
    assert box_iou(iso.box, truth) > 0.7, iso.info  # measured 0.828: about as good as uncut (0.841)


def test_the_prior_keeps_the_carve_and_the_masks_move_it() -> None:
    """Two points on one pixel's ray and one on another: the masks want the first pixel filled and the
    second empty; beta decides how far x leaves z."""

    class Frame:
        K = np.array([[10.0, 0, 1.0], [0, 10.0, 0.5], [0, 0, 1]])
        c2w = np.eye(4)
        width, height, name = 3, 2, "f"

    class OneView:
        frames = [Frame()]

    pts = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.1, 0.0, 1.0]])  # pixels (1, 0.5), (1, 0.5), (2, 0.5)
    mask = np.array([[False, True, False], [False, True, False]])
    z = np.array([0.0, 0.0, 1.0])
    strong = refine(pts, z, OneView(), {0: mask}, [0], IsolateConfig(beta=100.0, steps=200))
    weak = refine(pts, z, OneView(), {0: mask}, [0], IsolateConfig(beta=0.01, steps=200))
    assert np.allclose(strong, z, atol=0.1)
    assert weak[:2].max() > 0.5 and weak[2] < 0.5  # the masks win: the first pixel filled, the second emptied
    assert np.isfinite(weak).all()


def test_isolate_config_and_its_schema_agree() -> None:
    from dataclasses import asdict
    from pathlib import Path

    import yaml

    schema = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "schemas" / "config.schema.yaml").read_text())
    props = schema["properties"]["isolate"]["properties"]
    assert {k: v["default"] for k, v in props.items()} == asdict(IsolateConfig())
    with pytest.raises(ValueError, match="views"):
        IsolateConfig(views=0)
