"""Edits of an object (seed 001): placements, the simulator's truth of an edit, the object's voxels
pasted into a field, the 2D cut-and-paste baseline; the hard cases (a flip plane through the grid
centre, a move out of the content cube, a mirror normal along the support's)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nerase.camera import look_at, project_points
from nerase.edit.cutpaste import paste_frame
from nerase.edit.mesh import density_at, field_channels
from nerase.edit.place import EditConfig, apply_edit, carve_boxes, sh_transform
from nerase.field.grid import FieldSpec, VoxelField
from nerase.field.torch_field import sh_basis
from nerase.geometry.box import box_corners, points_in_box
from nerase.geometry.plane import PlaneFit
from nerase.io import InputError
from nerase.placement import Edit, conjugate, similarity
from nerase.rays import Box
from nerase.sim.edit import edit_truth, edited_spec
from nerase.sim.render import render_views
from nerase.sim.spec import validate_spec
from nerase.steps.edit import box_crop

UP = np.array([0.0, 0.0, 1.0])
FLOOR = PlaneFit(UP, 0.0, 0.0, 1.0, 1.0, 0)  # z = 0, normal up
N = 65


# ----------------------------------------------------------------------------------- placements
def test_edit_options_are_checked_and_named() -> None:
    with pytest.raises(InputError, match="unknown key"):
        Edit.from_dict({"name": "a", "kind": "move", "offset": [1, 0, 0], "speed": 2})
    with pytest.raises(InputError, match="kind must be"):
        Edit.from_dict({"name": "a", "kind": "teleport"})
    with pytest.raises(InputError, match="flip needs the mirror plane's normal"):
        Edit.from_dict({"name": "f", "kind": "flip"})
    with pytest.raises(InputError, match="non-zero offset"):
        Edit.from_dict({"name": "m", "kind": "move"})
    with pytest.raises(InputError, match="offset must be 3 finite"):
        Edit.from_dict({"name": "m", "kind": "move", "offset": [np.nan, 0, 0]})
    with pytest.raises(InputError, match="name must be"):
        Edit.from_dict({"name": "a/b", "kind": "remove"})
    with pytest.raises(InputError, match="a move takes no angle_deg"):
        Edit.from_dict({"name": "m", "kind": "move", "offset": [1, 0, 0], "angle_deg": 10})
    with pytest.raises(InputError, match="offset must be 3"):
        Edit.from_dict({"name": "m", "kind": "move", "offset": 0.3})
    with pytest.raises(InputError, match="along the support's"):
        Edit.from_dict({"name": "f", "kind": "flip", "normal": [0, 0, 1]}).matrices([0, 0, 0], UP)


def test_placements_keep_the_object_on_the_support() -> None:
    c = np.array([0.3, -0.2, 0.1])
    (m,), info = Edit.from_dict({"name": "m", "kind": "move", "offset": [0.2, 0.1, 0.5]}).matrices(c, UP)
    assert np.allclose(m[:3, 3], [0.2, 0.1, 0.0]) and info["dropped_offset"] == pytest.approx(0.5)
    (r,), _ = Edit.from_dict({"name": "r", "kind": "rotate", "angle_deg": 30}).matrices(c, UP)
    assert np.allclose(r[:3, :3] @ c + r[:3, 3], c) and np.linalg.det(r[:3, :3]) == pytest.approx(1.0)
    assert np.allclose(r[:3, :3] @ UP, UP)
    (f,), info = Edit.from_dict({"name": "f", "kind": "flip", "normal": [1, 0, 0.3]}).matrices(c, UP)
    assert np.linalg.det(f[:3, :3]) == pytest.approx(-1.0) and np.allclose(f[:3, :3] @ c + f[:3, 3], c)
    assert np.allclose(f[:3, :3] @ [1, 0, 0], [-1, 0, 0]) and np.allclose(info["normal"], [1, 0, 0])
    mats, _ = Edit.from_dict({"name": "d", "kind": "duplicate", "offset": [0.4, 0, 0]}).matrices(c, UP)
    assert len(mats) == 2 and np.allclose(mats[0], np.eye(4))
    assert Edit.from_dict({"name": "x", "kind": "remove"}).matrices(c, UP)[0] == []
    # a map in world coordinates, expressed in a normalized frame x_n = s (x_w - c0), moves the same points
    s, c0 = 2.5, np.array([1.0, 2.0, 0.5])
    to_n = similarity(s, c0)
    mn = conjugate(r, to_n)
    p = np.array([0.1, 0.7, 0.2, 1.0])
    assert np.allclose(mn @ (to_n @ p), to_n @ (r @ p))


# ------------------------------------------------------------------------- simulator's truth
SPEC = {
    "name": "edit", "seed": 3, "frames": 4, "image": {"width": 64, "height": 48, "fov_deg": 60},
    "path": {"radius": 0.8, "height": 0.5, "arc_deg": 90},
    "support": {"kind": "table", "size": [1.4, 1.0], "texture": "noise"},
    "background": {"kind": "walls", "size": 5.0},
    "objects": [{"name": "box", "shape": "box", "size": [0.2, 0.12, 0.14], "position": [0.05, 0.0], "yaw_deg": 20,
                 "texture": "checker", "texture_scale": 0.03}],
}


def test_simulated_edits_place_the_object_as_the_edit_says() -> None:
    spec = validate_spec(SPEC)
    moved, names = edited_spec(spec, "box", Edit.from_dict({"name": "m", "kind": "move", "offset": [0.2, 0.1, 0]}))
    assert names == ["box"] and np.allclose(moved["objects"][0]["position"], [0.25, 0.1])
    turned, _ = edited_spec(spec, "box", Edit.from_dict({"name": "r", "kind": "rotate", "angle_deg": 45}))
    assert turned["objects"][0]["yaw_deg"] == pytest.approx(65.0)
    flip = Edit.from_dict({"name": "f", "kind": "flip", "normal": [1, 0, 0]})
    flipped, _ = edited_spec(spec, "box", flip)
    assert flipped["objects"][0]["mirror"] and flipped["objects"][0]["yaw_deg"] == pytest.approx(-20.0)
    twice, _ = edited_spec(flipped, "box", flip)  # a mirror twice is the original placement
    assert not twice["objects"][0]["mirror"] and twice["objects"][0]["yaw_deg"] == pytest.approx(20.0)
    dup, names = edited_spec(spec, "box", Edit.from_dict({"name": "d", "kind": "duplicate", "offset": [0, 0.3, 0]}))
    assert names == ["box", "box_copy"] and dup["objects"][1]["texture_seed"] == 0
    remove = Edit.from_dict({"name": "x", "kind": "remove"})
    gone, names = edited_spec(spec, "box", remove)
    assert names == [] and gone["objects"] == []
    # the cameras still look where they did (the default look-at is the objects' centre)
    cam = look_at(np.array([0.2, -0.9, 0.6]), np.zeros(3))
    (view,) = edit_truth(spec, "box", remove, [cam])
    assert view["old"].any() and not view["new"].any()
    with pytest.raises(InputError, match="no object 'ball'"):
        edited_spec(spec, "ball", flip)


def test_the_other_objects_keep_their_texture() -> None:
    two = {**SPEC, "objects": SPEC["objects"] + [{"name": "ball", "shape": "sphere", "radius": 0.09,
                                                  "position": [-0.25, 0.15], "texture": "noise"}]}
    spec = validate_spec(two)
    cam = look_at(np.array([-0.3, -0.9, 0.6]), np.array([-0.1, 0.05, 0.05]))
    (before,) = render_views(spec, [cam])
    for edit in ({"name": "x", "kind": "remove"}, {"name": "d", "kind": "duplicate", "offset": [0.3, 0.2, 0.0]}):
        edited, _ = edited_spec(spec, "box", Edit.from_dict(edit))
        (after,) = render_views(edited, [cam])
        both = before["masks"]["ball"] & after["masks"]["ball"]
        assert both.sum() > 40, both.sum()
        assert np.abs(after["rgb"].astype(int) - before["rgb"].astype(int))[both].mean() < 1.0, edit


def test_simulated_move_is_the_same_object_seen_from_a_shifted_camera() -> None:
    spec = validate_spec(SPEC)
    offset = np.array([0.15, 0.05, 0.0])
    cam = look_at(np.array([0.2, -0.9, 0.6]), np.array([0.1, 0.0, 0.05]))
    shifted = cam.copy()
    shifted[:3, 3] -= offset
    (moved,) = edit_truth(spec, "box", Edit.from_dict({"name": "m", "kind": "move", "offset": offset.tolist()}), [cam])
    (orig,) = render_views(spec, [shifted])
    both = moved["new"] & orig["masks"]["box"]
    assert both.sum() / (moved["new"] | orig["masks"]["box"]).sum() > 0.99
    # the box's checker moves with it: its pixels are the original's seen from the shifted camera
    diff = np.abs(moved["rgb"].astype(int) - orig["rgb"].astype(int))[both]
    assert diff.mean() < 2.0, diff.mean()
    normal = [np.cos(np.deg2rad(20)), np.sin(np.deg2rad(20)), 0.0]  # the box's own x axis
    (flip,) = edit_truth(spec, "box", Edit.from_dict({"name": "f", "kind": "flip", "normal": normal}), [cam])
    assert (flip["new"] == flip["old"]).mean() > 0.999  # the box is its own mirror image; its checker is not
    (same,) = render_views(spec, [cam])
    changed = np.abs(flip["rgb"].astype(int) - same["rgb"].astype(int)).max(-1) > 20
    assert changed[flip["new"]].mean() > 0.1, changed[flip["new"]].mean()


# ------------------------------------------------------------------------------ the field edit
def _field(nb_degree: int = 1) -> VoxelField:
    return VoxelField.create(FieldSpec(resolution=N, sh_degree=nb_degree, density_shift=0.0), threads=2)


def _grid_points() -> np.ndarray:
    xs = np.linspace(-2, 2, N)
    return np.stack(np.meshgrid(xs, xs, xs, indexing="ij"), -1).reshape(-1, 3)


def _with_object(fld: VoxelField, box: Box, floor: bool = True) -> VoxelField:
    pts = _grid_points()
    grid = fld.params.reshape(N, N, N, -1)
    solid = points_in_box(pts, box).reshape(N, N, N)
    grid[..., 0] = np.where(solid, 30.0, -30.0)
    if floor:
        grid[..., 0][(np.abs(pts[:, 2]) < 0.04).reshape(N, N, N)] = 30.0
    grid[..., 1][solid] = 2.0  # red DC
    if fld.nb_basis > 1:
        grid[..., 1 + 3][solid] = 1.5  # red's x term: brighter seen along -x
    return fld


OBJ = Box(np.array([-0.3, 0.0, 0.2]), np.eye(3), np.array([0.12, 0.08, 0.2]))


def test_sh_transform_turns_the_view_dependent_colour_with_the_object() -> None:
    rng = np.random.default_rng(1)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for nb in (1, 4, 9):
        for lin in (np.linalg.qr(rng.normal(size=(3, 3)))[0], np.diag([-1.0, 1.0, 1.0])):
            c = rng.normal(size=nb)
            x = sh_transform(lin, nb)
            moved = sh_basis(torch.from_numpy(d), nb).numpy() @ (x @ c)
            seen = sh_basis(torch.from_numpy(d @ lin), nb).numpy() @ c  # the original along lin^T d
            assert np.allclose(moved, seen, atol=1e-10), nb


def test_a_move_puts_the_object_at_its_new_place_and_leaves_the_support() -> None:
    source = _with_object(_field(), OBJ)
    base = _with_object(_field(), Box(OBJ.center, OBJ.axes, np.zeros(3)))  # the floor alone
    m = np.eye(4)
    m[:3, 3] = [0.6, 0.1, 0.0]
    fld, info = apply_edit(base, source, OBJ, FLOOR, [m], [], EditConfig())
    assert info["pasted"][0]["object_vertices"] > 0
    new_c, old_c = OBJ.center + m[:3, 3], OBJ.center
    assert density_at(fld, new_c[None])[0] > 1.0 and density_at(fld, old_c[None])[0] < 1e-6
    floor_pts = np.array([[0.3, 0.1, 0.0], [-0.3, 0.0, 0.0]])  # the support under both places stays
    assert (density_at(fld, floor_pts) > 1.0).all()
    assert np.isfinite(fld.params).all() and fld.occ.any()


def test_a_flip_plane_through_the_grid_centre_mirrors_the_colour() -> None:
    box = Box(np.array([0.0, 0.0, 0.2]), np.eye(3), np.array([0.15, 0.1, 0.2]))  # centred on the grid's centre
    source = _with_object(_field(), box)
    (f,), _ = Edit.from_dict({"name": "f", "kind": "flip", "normal": [1, 0, 0]}).matrices(box.center, UP)
    fld, _ = apply_edit(_field(), source, box, FLOOR, [f], [], EditConfig())
    p = np.array([[0.05, 0.0, 0.2]])
    assert density_at(fld, p)[0] == pytest.approx(density_at(source, p)[0], rel=1e-4)
    nb = fld.nb_basis
    x_term = field_channels(fld, p, [1 + 3])[0, 0]  # the red x coefficient reverses with the mirror
    assert x_term == pytest.approx(-field_channels(source, p, [1 + 3])[0, 0], rel=1e-4)
    assert field_channels(fld, p, [1])[0, 0] == pytest.approx(2.0, rel=1e-4) and nb == 4


def test_a_move_out_of_the_content_cube_is_a_clear_error() -> None:
    source = _with_object(_field(), OBJ)
    m = np.eye(4)
    m[:3, 3] = [1.2, 0.0, 0.0]
    with pytest.raises(InputError, match="leaves the field's content cube"):
        apply_edit(_field(), source, OBJ, FLOOR, [m], [], EditConfig(), "far")


def test_the_skip_box_is_emptied_down_to_the_support() -> None:
    fld = _with_object(_field(), OBJ)
    skip = Box(OBJ.center, OBJ.axes, OBJ.half_extents + 0.05)
    assert carve_boxes(fld, [skip], FLOOR) > 0
    assert density_at(fld, OBJ.center[None])[0] < 1e-4  # the floor density of emptied space
    assert density_at(fld, np.array([[OBJ.center[0], 0.0, -0.01]]))[0] > 1.0  # the support under it


def test_an_empty_object_is_a_clear_error() -> None:
    empty = _with_object(_field(), Box(OBJ.center, OBJ.axes, np.zeros(3)), floor=False)
    with pytest.raises(InputError, match="nothing to paste"):
        apply_edit(_field(), empty, OBJ, FLOOR, [np.eye(4)], [], EditConfig(), "edit e: placement 0")


def _l_shape(fld: VoxelField) -> tuple[VoxelField, Box]:
    """An L of two bars (asymmetric under any turn) with a view-dependent red, on the floor."""
    bars = [Box(np.array([-0.25, 0.0, 0.2]), np.eye(3), np.array([0.3, 0.13, 0.2])),
            Box(np.array([-0.42, 0.35, 0.2]), np.eye(3), np.array([0.13, 0.22, 0.2]))]
    pts = _grid_points()
    grid = fld.params.reshape(N, N, N, -1)
    solid = (points_in_box(pts, bars[0]) | points_in_box(pts, bars[1])).reshape(N, N, N)
    grid[..., 0] = np.where(solid, 30.0, -30.0)
    grid[..., 0][(np.abs(pts[:, 2]) < 0.04).reshape(N, N, N)] = 30.0
    grid[..., 1][solid] = 2.0
    grid[..., 1 + 3][solid] = 1.5  # red's x term (basis -C1 x)
    return fld, Box(np.array([-0.25, 0.22, 0.2]), np.eye(3), np.array([0.3, 0.35, 0.2]))


def test_a_turn_moves_an_asymmetric_object_and_its_view_dependent_colour() -> None:
    source, box = _l_shape(_field())
    (r,), _ = Edit.from_dict({"name": "r", "kind": "rotate", "angle_deg": 90}).matrices(box.center, UP)
    # the base: another frame and resolution than the source (densities rescale through the softplus)
    base = VoxelField.create(FieldSpec(resolution=81, sh_degree=1, density_shift=-2.0, center=[0.05, 0.0, 0.0],
                                       half=0.9), threads=2)
    base.params.reshape(81, 81, 81, -1)[..., 0] = -30.0
    fld, _ = apply_edit(base, source, box, FLOOR, [r], [], EditConfig())
    inside = np.array([[-0.1, 0.0, 0.2], [-0.42, 0.4, 0.2]])  # a point deep in each bar
    moved = inside @ r[:3, :3].T + r[:3, 3]
    sig_src = density_at(source, inside) / source.spec.half  # per normalized unit
    assert np.allclose(density_at(fld, moved) / fld.spec.half, sig_src, rtol=1e-3)
    # where the un-turned L stood and the turned one does not, nothing
    gone = np.array([[-0.42, 0.5, 0.2]])  # the un-turned L's tip: the turned L is not there
    assert density_at(source, gone)[0] > 1.0 and density_at(fld, gone)[0] < 1e-3
    # turned by 90 degrees about z: seen along d it looks as the original along (d_y, -d_x, d_z), so
    # the x term (basis 3, -C1 x) becomes the y term (basis 1, -C1 y)
    coef = field_channels(fld, moved[:1], [1, 1 + 1, 1 + 3])[0]
    assert np.allclose(coef, [2.0, 1.5, 0.0], atol=1e-4), coef


def test_a_move_empties_the_old_place_and_keeps_the_support() -> None:
    source = _with_object(_field(), OBJ)
    base = _with_object(_field(), OBJ)  # a stage-two field that never learned its skip box: the object is still there
    skip = Box(OBJ.center, OBJ.axes, OBJ.half_extents + 0.05)
    m = np.eye(4)
    m[:3, 3] = [0.6, 0.1, 0.0]
    fld, info = apply_edit(base, source, OBJ, FLOOR, [m], [skip], EditConfig())
    assert info["carved_vertices"] > 0
    assert density_at(fld, OBJ.center[None])[0] < 1e-4 and density_at(fld, (OBJ.center + m[:3, 3])[None])[0] > 1.0
    assert (density_at(fld, np.array([[0.3, 0.1, 0.0], [-0.3, 0.0, 0.0]])) > 1.0).all()


# ------------------------------------------------------------------------------ 2D baseline
def test_cut_and_paste_warps_the_object_with_its_projected_box() -> None:
    K = np.array([[60.0, 0, 32], [0, 60.0, 24], [0, 0, 1]])
    cam = look_at(np.array([0.0, -1.0, 0.0]), np.zeros(3), up=(0.0, 0.0, 1.0))
    box = Box(np.zeros(3), np.eye(3), np.array([0.1, 0.1, 0.1]))
    corners = box_corners(box)
    uv, _ = project_points(corners, K, cam)
    lo, hi = np.floor(uv.min(0)).astype(int), np.ceil(uv.max(0)).astype(int)
    mask = np.zeros((48, 64), bool)
    mask[lo[1]:hi[1], lo[0]:hi[0]] = True
    photo = np.zeros((48, 64, 3))
    photo[mask] = [1.0, 0.0, 0.0]
    bg = np.full((48, 64, 3), 0.5)
    img, pasted, skipped = paste_frame(photo, mask, bg, K, cam, corners, [np.eye(4)])
    assert skipped == 0 and np.array_equal(pasted, mask) and np.allclose(img[mask], [1, 0, 0])
    m = np.eye(4)
    m[:3, 3] = [0.2, 0.0, 0.0]  # 0.2 to the right at depth 1: 12 pixels
    img, pasted, _ = paste_frame(photo, mask, bg, K, cam, corners, [m])
    assert abs(np.argwhere(pasted)[:, 1].mean() - np.argwhere(mask)[:, 1].mean() - 12.0) < 0.6
    behind = np.eye(4)
    behind[:3, 3] = [0.0, -2.0, 0.0]
    _, pasted, skipped = paste_frame(photo, mask, bg, K, cam, corners, [behind])
    assert skipped == 1 and not pasted.any()


def test_the_object_crop_stays_on_the_image_and_fits_ssim() -> None:
    m = np.zeros((48, 64), bool)
    m[0:2, 60:64] = True  # a corner sliver
    rows, cols = box_crop(m)
    assert (rows.start, rows.stop, cols.start, cols.stop) == (0, 11, 53, 64)
    m[:] = False
    m[20:30, 10:40] = True
    rows, cols = box_crop(m)
    assert (rows.start, rows.stop, cols.start, cols.stop) == (16, 34, 6, 44)
