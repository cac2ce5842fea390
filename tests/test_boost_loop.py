"""NeRF This!'s boosting loop: synthetic training views in the field's training, the hook that makes
and replaces the walked views' targets, the config and its schema, averaged stochastic fills, and
the boost step's outputs on a tiny simulated scene."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from onnx_models import noise_model
from tiny_scene import simulate_and_import, tiny_spec

from nerase.boost.loop import BoostConfig, BoostHook, WalkedView, boosted_target, source_frames
from nerase.camera import camera_rays, look_at
from nerase.field.config import make_config
from nerase.field.grid import load_checkpoint, save_checkpoint
from nerase.field.ray_bank import RayBank
from nerase.field.render import render_camera
from nerase.field.train import train
from nerase.steps.boost import boost_scene

W, H = 40, 30
K = np.array([[36.0, 0.0, 19.5], [0.0, 36.0, 14.5], [0.0, 0.0, 1.0]])


class HalfField:
    """A stand-in field: opaque and textured where a ray points to negative x, empty elsewhere."""

    n = 32

    def __init__(self) -> None:
        self.renders = 0

    def render(self, o, d, near, far, chunk=None):
        self.renders += 1
        acc = (d[:, 0] < 0).astype(np.float32)
        tex = 0.4 + 0.2 * np.sin(40 * d[:, :1]) * np.cos(30 * d[:, 1:2])
        rgb = (acc[:, None] * np.repeat(tex, 3, axis=1)).astype(np.float32)
        return {"rgb": rgb, "depth": np.ones(len(o), np.float32), "acc": acc}

    def revive(self, o, d, near, far, reopen=True, keep=True):
        return len(d)  # (the space these rays cross, reopened: nothing to do here)


class NoHeldOut:
    def indices(self, split):
        return []


def view(name: str, role: str) -> WalkedView:
    return WalkedView(name, role, "frame", K, W, H, np.eye(4), 1)


def test_synthetic_views_join_the_ray_bank_without_depth() -> None:
    base = RayBank(origins=np.zeros((5, 3), np.float32), dirs=np.ones((5, 3), np.float32),
                   rgb=np.full((5, 3), 0.5, np.float32), depth=np.ones(5, np.float32),
                   image=np.arange(5, dtype=np.int32), confidence=None)
    o, d, _ = camera_rays(K, np.eye(4), W, H)
    bank = base.with_views([(o, d, np.zeros((H, W, 3), np.float32))])
    assert len(bank) == 5 + W * H and bank.rgb.shape == (5 + W * H, 3)
    assert (bank.depth[5:] == 0).all() and (bank.image[5:] == -1).all()  # no depth target, no photo
    np.testing.assert_array_equal(bank.image[:5], base.image)
    assert base.with_views([]) is base and bank.weight is None  # every ray weighs 1
    with pytest.raises(ValueError, match="origins"):
        base.with_views([(o, d[:-1], np.zeros((H * W, 3)))])
    # a view's colour weight: its rays carry it, the photos' rays 1; a bad weight is named
    two = base.with_views([(o, d, np.zeros((H * W, 3)), 0.25), (o[:7], d[:7], np.zeros((7, 3)))])
    assert two.weight.shape == (5 + W * H + 7,)
    assert (two.weight[:5] == 1).all() and (two.weight[5:5 + W * H] == 0.25).all() and (two.weight[-7:] == 1).all()
    for bad in (-1.0, float("nan"), None, "1"):
        with pytest.raises(ValueError, match="colour weight"):
            base.with_views([(o, d, np.zeros((H * W, 3)), bad)])


def test_a_ray_s_colour_weight_scales_its_loss_and_gradient() -> None:
    from nerase.field.losses import rgb_loss

    rng = np.random.default_rng(0)
    pred, gt = rng.random((6, 3)).astype(np.float32), rng.random((6, 3)).astype(np.float32)
    loss, diff, grad = rgb_loss(pred, gt)
    lw, dw, gw = rgb_loss(pred, gt, np.ones(6, np.float32))
    assert lw == pytest.approx(loss) and np.allclose(gw, grad) and np.array_equal(dw, diff)
    w = np.array([1, 0, 0.5, 1, 2, 0], np.float32)
    lw, _, gw = rgb_loss(pred, gt, w)
    assert lw == pytest.approx(float(np.mean(w[:, None] * (pred - gt) ** 2)))
    np.testing.assert_allclose(gw, grad * w[:, None], rtol=1e-6)
    assert (gw[[1, 5]] == 0).all()  # a ray of weight 0 does not train


def test_the_hook_inserts_every_walked_view_then_replaces_one_in_turn() -> None:
    cfg = BoostConfig(views=3, eval_views=2, steps=10, every=2, checkpoint_every=4)
    train_cfg = make_config("fast")
    walked = [view(f"walk{k:02d}", "train") for k in range(3)]
    skipped = WalkedView("walk03", "train", "frame", K, W, H, None, 0, "no surface")
    evals = [view(f"eval{k:02d}", "eval") for k in range(2)]
    fld = HalfField()
    hook = BoostHook(NoHeldOut(), walked + [skipped], evals, cfg, train_cfg, boosting=True)
    control = BoostHook(NoHeldOut(), walked, evals, cfg, train_cfg, boosting=False)
    given = {}
    for step in range(11):
        given[step] = hook(fld, step)
        assert control(fld, step) is None  # the control trains on the photos alone
    # step 0: every walked view with a pose (the skipped walk has none); then one per `every` steps, in turn
    assert sorted(given[0]) == ["walk00", "walk01", "walk02"]
    assert [sorted(given[s]) for s in (2, 4, 6, 8, 10)] == [["walk00"], ["walk01"], ["walk02"], ["walk00"], ["walk01"]]
    assert all(given[s] is None for s in (1, 3, 5, 7, 9))
    o, d, rgb, weight = given[0]["walk00"]
    assert weight == 0.3  # the colour loss weight of the view's rays (boost weight)
    assert o.shape == d.shape == rgb.shape == (W * H, 3) and np.isfinite(rgb).all()
    # the empty half (positive x: the right of the image) was black; the target paints it from the left
    img = rgb.reshape(H, W, 3)
    assert img[:, W // 2 + 2:].mean() > 0.25 and img[:, : W // 2 - 2].mean() > 0.25
    up = hook.updates[0]
    assert up.inserted and up.info["path"] == "kmeans" and 0.3 < up.info["cover"] < 0.7, up.info
    # checkpoints at 0, 4, 8: one row per evaluation view, the ratio of the half-empty render
    for h in (hook, control):
        assert sorted({r["step"] for r in h.rows}) == [0, 4, 8] and len(h.rows) == 6
        assert all(abs(r["ratio"] - 0.5) < 0.05 and r["run"] == h.label for r in h.rows)
        h.checkpoint(fld, 8)  # once per step
        assert len(h.rows) == 6
    assert set(hook.first) == {"walk00", "walk01", "walk02"} and hook.first["walk00"]["step"] == 0
    # pixels: masked trains the inpainted pixels alone
    masked = BoostHook(NoHeldOut(), walked, evals, BoostConfig(views=3, eval_views=2, pixels="masked", weight=0.25),
                       train_cfg, boosting=True)
    o2, d2, rgb2, w2 = masked(fld, 0)["walk00"]
    assert w2 == 0.25
    mask = hook.first["walk00"]["mask"].reshape(-1)
    assert len(o2) == mask.sum() < W * H
    np.testing.assert_allclose(rgb2, rgb[mask])
    np.testing.assert_allclose(d2, d[mask])


def test_revive_acts_on_the_rays_the_field_leaves_empty_or_on_the_whole_mask() -> None:
    class Reviving(HalfField):
        def __init__(self) -> None:
            super().__init__()
            self.calls = []

        def revive(self, o, d, near, far, reopen=True, keep=True):
            self.calls.append({"d": d, "reopen": reopen, "keep": keep})
            return len(d)

    got = {}
    for rays in ("low", "mask"):
        fld = Reviving()
        cfg = BoostConfig(views=1, eval_views=1, revive="reopen", revive_rays=rays)
        hook = BoostHook(NoHeldOut(), [view("walk00", "train")], [view("eval00", "eval")], cfg, make_config("fast"),
                         boosting=True)
        hook(fld, 0)
        (call,) = fld.calls
        assert call["reopen"] and not call["keep"]  # reopen: judged by the next pruning
        assert hook.updates[0].info["revived_cells"] == len(call["d"])
        got[rays] = call["d"]
    mask = BoostHook(NoHeldOut(), [view("walk00", "train")], [view("eval00", "eval")],
                     BoostConfig(views=1, eval_views=1, revive="off"), make_config("fast"), boosting=True)
    mask(HalfField(), 0)
    masked = mask.first["walk00"]["mask"].reshape(-1)
    assert len(got["mask"]) == masked.sum()
    # low: only the masked rays the field renders empty (positive x); the mask's grown edge is opaque
    assert (got["low"][:, 0] >= 0).all() and 0 < len(got["low"]) < len(got["mask"])
    assert (got["mask"][:, 0] < 0).any()
    with pytest.raises(ValueError, match="revive_rays"):
        BoostConfig(revive_rays="some")


def test_a_view_with_nothing_to_paint_is_not_inserted() -> None:
    class Full(HalfField):
        def render(self, o, d, near, far, chunk=None):
            out = super().render(o, d, near, far)
            return {**out, "acc": np.ones(len(o), np.float32), "rgb": np.full((len(o), 3), 0.5, np.float32)}

    hook = BoostHook(NoHeldOut(), [view("walk00", "train")], [view("eval00", "eval")], BoostConfig(every=1),
                     make_config("fast"), boosting=True)
    assert hook(Full(), 0) is None  # nothing inserted
    assert hook(Full(), 1) == {"walk00": None}  # at its replacement: any earlier target dropped
    assert [u.inserted for u in hook.updates] == [False, False]
    info = hook.updates[0].info
    assert info["path"] == "laplacian" and "more than 0.95" in info["skip"], info  # a flat render: all "smooth"


def test_stochastic_fills_are_averaged_and_deterministic_ones_made_once(tmp_path: Path) -> None:
    from nerase.inpaint.backends import OnnxInpainter

    model = OnnxInpainter(noise_model(tmp_path / "noise.onnx"))
    rgb = np.full((H, W, 3), 0.5, np.float32)
    acc = np.ones((H, W), np.float32)
    acc[:, W // 2:] = 0.0
    out = {}
    for fills in (1, 8):
        cfg = BoostConfig(inpaint="onnx", fills=fills)
        target, mask, info = boosted_target(rgb, acc, cfg, model)
        assert info["fills"] == fills and mask[:, -1].all() and not mask[:, 0].any()
        out[fills] = target[mask]
        np.testing.assert_allclose(target[~mask], 0.5, atol=1e-6)  # outside the mask: the render
    # a mean of 8 uniform draws varies sqrt(8) times less than one draw (1/12 vs 1/96 variance)
    assert 0.06 < out[1].var() < 0.11 and out[8].var() < 0.3 * out[1].var(), (out[1].var(), out[8].var())
    target, _, info = boosted_target(rgb, acc, BoostConfig(inpaint="telea", fills=4))
    assert info["fills"] == 1  # telea is deterministic: one fill


def test_boost_options_build_the_config_and_refuse_bad_keys() -> None:
    """The schema's agreement with BoostConfig is tests/test_settings.py's; here: the options a config
    gives build the nested config, and unknown or out-of-range ones are refused by name."""
    cfg = BoostConfig.from_options({"steps": 5, "walk": {"step": 0.3}, "mask": {"grow": 0}})
    assert cfg.steps == 5 and cfg.walk.step == 0.3 and cfg.mask.grow == 0
    for bad, message in (({"stepz": 1}, "unknown boost options: stepz"), ({"walk": {"x": 1}}, "unknown boost walk"),
                         ({"every": 0}, "every"), ({"inpaint": "lama"}, "inpaint"), ({"weight": -0.5}, "weight"),
                         ({"weight": 0}, "weight")):
        with pytest.raises(ValueError, match=message):
            BoostConfig.from_options(bad)


def test_source_frames_spread_over_the_capture() -> None:
    idx = list(range(0, 40, 2))
    a, b = source_frames(idx, 5), source_frames(idx, 5, 0.5)
    assert a == [0, 8, 16, 24, 32] and b == [4, 12, 20, 28, 36] and not set(a) & set(b)
    assert source_frames(idx[:3], 10) == idx[:3] and source_frames([], 3) == []


def test_a_walked_view_records_its_pose_in_world_units() -> None:
    c2w = look_at(np.array([0.5, -0.4, 0.3]), np.zeros(3))
    wfn = np.diag([2.5, 2.5, 2.5, 1.0])
    wfn[:3, 3] = [10.0, 0.0, -1.0]
    rec = WalkedView("walk00", "train", "f1", K, W, H, c2w, 1).record(wfn)
    world = np.asarray(rec["c2w_world"])
    np.testing.assert_allclose(world[:3, 3], 2.5 * c2w[:3, 3] + [10.0, 0.0, -1.0])
    np.testing.assert_allclose(world[:3, :3], c2w[:3, :3], atol=1e-12)  # a rotation, not scaled
    skipped = WalkedView("eval00", "eval", "f2", K, W, H, None, 0, "depth edge").record(wfn)
    assert skipped["c2w"] is None and skipped["skipped"] == "depth edge"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("boost")
    scene = simulate_and_import(root, tiny_spec("boosty", frames=12), "boosty", {"holdout": {"every": 6}})
    cfg = make_config("fast", max_steps=60, max_time_s=60, resolution_schedule=[[0, 32]], batch_rays=1024,
                      threads=2, eval_max_views=2, device="cpu")
    fld, report = train(scene, cfg, checkpoint=root / "field.pt", progress=False)
    return root, scene, cfg, fld, report


def test_training_learns_a_synthetic_view_and_continues_from_a_field(tiny) -> None:
    root, scene, cfg, fld, _ = tiny
    f = scene.frames[scene.indices("train")[0]]
    o, d, _ = camera_rays(f.K, f.c2w, f.width, f.height)
    red = np.tile(np.array([1.0, 0.0, 0.0], np.float32), (len(o), 1))
    calls = []

    def hook(field_, step):
        calls.append(step)
        if step == 0:
            return {"red": (o, d, red), "gone": (o[:10], d[:10], red[:10])}
        return {"gone": None} if step == 5 else None  # a view removed again

    import copy

    cont = make_config("fast", max_steps=40, max_time_s=60, resolution_schedule=[[0, 32]], batch_rays=1024,
                       threads=2, eval_max_views=2, device="cpu")
    boosted, rep = train(scene, cont, progress=False, init=copy.deepcopy(fld), hook=hook)
    control, rep_c = train(scene, cont, progress=False, init=copy.deepcopy(fld))
    assert calls == list(range(40)) + [40]  # before every step and once after the last
    assert rep["synthetic_rays"] == len(o) and rep_c["synthetic_rays"] == 0 and rep["rays"] == rep_c["rays"]
    assert rep["steps"] == 40 and rep["hook_time_s"] >= 0

    def redness(fl):
        img = render_camera(fl, f.K, f.c2w, f.width, f.height)["rgb"]
        return float((img[..., 0] - img[..., 1:].mean(-1)).mean())

    # a red target of a training camera pulls its render towards red (measured 0.145 -> 0.485)
    assert redness(boosted) > redness(control) + 0.05, (redness(boosted), redness(control))
    # the same view at colour weight 0 trains nothing: the field ends as the control does (0.147)

    def weightless(field_, step):
        return {"red": (o, d, red, 0.0)} if step == 0 else None

    unweighted, rep_0 = train(scene, cont, progress=False, init=copy.deepcopy(fld), hook=weightless)
    assert rep_0["synthetic_rays"] == len(o)
    assert abs(redness(unweighted) - redness(control)) < 0.01, (redness(unweighted), redness(control))
    with pytest.raises(ValueError, match="32\\^3 field but the resolution schedule starts at 64"):
        train(scene, make_config("fast", max_steps=2, resolution_schedule=[[0, 64]], device="cpu"), progress=False,
              init=copy.deepcopy(fld))


def _holed(tiny, tmp_path: Path) -> Path:
    """The tiny field with its +x part emptied (raw density -40): views that way accumulate little
    there, and training alone does not fill it again (its cells are skipped and their gradient gone)."""
    root = tiny[0]
    start, extra = load_checkpoint(root / "field.pt")
    n = start.n
    start.params.reshape(n, n, n, -1)[n // 2 + 2:, :, :, 0] = -40.0
    save_checkpoint(tmp_path / "holed.pt", start, extra)
    return tmp_path / "holed.pt"


def test_the_boost_step_writes_its_tables_cameras_and_pictures(tiny, tmp_path: Path) -> None:
    scene = tiny[1]
    # the start field with its +x part emptied (the trained tiny field alone accumulates everywhere,
    # and every view is skipped: measured)
    opts = {"views": 2, "eval_views": 3, "steps": 20, "every": 5, "checkpoint_every": 10, "revive": "open"}
    report = boost_scene(scene.root, _holed(tiny, tmp_path), tmp_path / "boost", opts, seed=0, device="cpu", threads=2,
                         progress=False)
    out = tmp_path / "boost"
    for name in ("field.pt", "control.pt", "cameras.json", "cameras.png", "sheet.png", "checkpoints.csv",
                 "heldout.csv", "checkpoints.png", "report.json"):
        assert (out / name).is_file(), name
    cams = json.loads((out / "cameras.json").read_text())["walks"]
    assert [c["role"] for c in cams] == ["train"] * 2 + ["eval"] * 3
    scored = [c["name"] for c in cams if c["role"] == "eval" and c["c2w"] is not None]
    assert scored, cams
    for c in cams:
        if c["c2w"] is not None:
            r = np.asarray(c["c2w"])[:3, :3]
            np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
    rows = list(csv.DictReader(open(out / "checkpoints.csv")))
    assert {(r["run"], int(r["step"])) for r in rows} == {(run, s) for run in ("boosted", "control") for s in (0, 10, 20)}
    assert len(rows) == 2 * 3 * len(scored) and all(0.0 <= float(r["ratio"]) <= 1.0 for r in rows)
    # both runs start from the same field: the same step-0 row
    start = {(r["view"], r["ratio"]) for r in rows if r["step"] == "0" and r["run"] == "boosted"}
    assert start == {(r["view"], r["ratio"]) for r in rows if r["step"] == "0" and r["run"] == "control"}
    held = list(csv.DictReader(open(out / "heldout.csv")))
    assert len(held) == 6 and all(np.isfinite(float(r["psnr"])) for r in held)
    for run in ("boosted", "control"):
        assert sorted(p.stem for p in (out / "renders" / run / "acc").glob("*.png")) == sorted(scored)
        r = report["runs"][run]
        assert r["steps"] == 20 and r["seconds_per_step"] > 0
    b = report["runs"]["boosted"]
    assert b["updates"] == 2 + 3 and b["inserted"] + len(b["skipped"]) == b["updates"]
    assert b["inserted"] >= 1 and b["mask_paths"]["kmeans"] >= 1, b  # views were inserted, by k-means
    assert b["synthetic_rays"] > 0 and report["runs"]["control"]["synthetic_rays"] == 0
    # the inserted views' masked rays reopened the emptied part (the control has nothing to revive)
    assert b["revived_cells"] > 0 and report["runs"]["control"]["revived_cells"] == 0
    assert min(report["runs"]["control"]["ratio_start"].values()) < 0.9  # the hole is seen
    config = json.loads((out / "report.json").read_text())["config"]
    assert config["steps"] == 20 and config["weight"] == 0.3 and config["revive_rays"] == "low"


def test_the_boost_step_names_what_is_wrong_before_work(tmp_path: Path) -> None:
    from nerase.io import InputError

    with pytest.raises(InputError, match="boost.model"):
        boost_scene(tmp_path, tmp_path / "field.pt", tmp_path / "out", {"inpaint": "onnx"})
    with pytest.raises(InputError, match="config boost: unknown boost options: views_"):
        boost_scene(tmp_path, tmp_path / "field.pt", tmp_path / "out", {"views_": 3})
    with pytest.raises(InputError, match="missing.onnx"):
        boost_scene(tmp_path, tmp_path / "field.pt", tmp_path / "out", {"inpaint": "onnx", "model": str(tmp_path / "missing.onnx")})
    assert not (tmp_path / "out").exists()


def test_boosting_with_its_defaults_fills_what_the_control_leaves_empty(tiny, tmp_path: Path) -> None:
    """NeRF This!'s claim at the boost config's defaults (revive reopen along the low rays, walked
    views weighted 0.3; only the counts made small): the worst walked evaluation view (never trained
    on) ends with a higher accumulation ratio than the control's, trained as long from the same
    field. Measured after 200 steps: 0.978 boosted against 0.674 for the control (both 0.689 at the
    start); with ``revive: off`` the boosted run's worst view stays at the control's (0.665 against 0.674)."""
    opts = {"views": 4, "eval_views": 4, "steps": 200, "every": 25, "checkpoint_every": 200}
    report = boost_scene(tiny[1].root, _holed(tiny, tmp_path), tmp_path / "boost", opts, seed=0, device="cpu",
                         threads=2, progress=False)
    boosted, control = (report["runs"][r]["ratio_end_min"] for r in ("boosted", "control"))
    assert min(report["runs"]["control"]["ratio_start"].values()) < 0.8  # a walked view sees the hole
    assert boosted > 0.9 and boosted > control + 0.2, (boosted, control)
