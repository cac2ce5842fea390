"""The removal scoring (nerase.steps.removal_metrics): true masks, per-split summaries, and
flicker through the TRUE plane and cameras, which no method can be consistent with by construction."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from claims import steadier_and_as_accurate
from PIL import Image
from tiny_scene import orbit, red_box_spec, simulate_and_import

from nerase.camera import camera_rays
from nerase.geometry.ply import write_ply
from nerase.io import InputError
from nerase.scene import Scene
from nerase.steps.removal_metrics import (
    held_out_truth,
    plane_visible,
    removal_table,
    score_removal,
    simulator_truth,
)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    root = tmp_path_factory.mktemp("score")
    spec = red_box_spec(frames=12, path=orbit(height_jitter=0.01, jitter=0.003))  # the full circle
    scene = simulate_and_import(root, spec, "tinyscore", {"holdout": {"every": 4, "offset": 1}})
    return scene, root


def plane_texture(truth, name: str, lift: float, wavelength: float = 0.08) -> np.ndarray:
    """A texture glued to the plane ``lift`` (world units) above the true support plane, seen by
    frame ``name``'s true camera: perfectly consistent through THAT plane's homography."""
    v = truth.plane
    img = truth.images[name]
    h, w = img.shape[:2]
    o, d, _ = camera_rays(v.K[name], v.c2w[name], w, h, dtype=np.float64)
    n = v.normal
    t = (lift - o @ n) / (d @ n)
    p = o + t[:, None] * d
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    g = 0.5 + 0.4 * np.sin(2 * np.pi * (p @ a) / wavelength) * np.cos(2 * np.pi * (p @ b) / wavelength)
    tex = np.repeat(g.reshape(h, w, 1), 3, axis=2).astype(np.float32)
    return np.where(truth.masks[name][..., None], tex, img).astype(np.float32)


def test_true_masks_and_plane_visibility(sim) -> None:
    """The scored region is the simulator's true object mask (not the capture's dilated one), and
    the pixels flicker counts are chosen by geometry: inside it where the true ray meets the
    support plane, which is where the object-free views agree through the true homography."""
    scene, root = sim
    truth = simulator_truth(scene, root / "gt", "removed_all", ["box"])
    assert truth.names == scene.names and "true masks of box" in truth.mask_source
    for n in scene.names:
        gt = np.asarray(Image.open(root / "gt" / "masks" / "box" / f"{n}.png")) > 0
        assert np.array_equal(truth.masks[n], gt)
        valid = truth.plane.valid[n]
        assert not valid[~gt].any() and valid.sum() > 0.5 * gt.sum()  # the floor behind most of the box
    assert truth.split == {f.name: f.split for f in scene.frames} and "eval" in truth.split.values()
    # a kept object's box in front of the plane hides it: the same view with the removed box kept
    meta = json.loads((root / "gt" / "scene.json").read_text())
    n0 = scene.names[0]
    origin = np.asarray(meta["plane"]["origin"], float)
    kept = [{**meta["objects"][0]["box"], "center": np.asarray(meta["objects"][0]["box"]["center"]) - origin}]
    v = truth.plane
    f = scene.frames[0]
    hidden = plane_visible(v.K[n0], v.c2w[n0], f.width, f.height, meta["plane"], kept)
    assert not (hidden & truth.masks[n0]).any()


def test_flicker_uses_the_true_plane_and_punishes_a_consistent_but_wrong_fill(sim) -> None:
    """The truth has flicker 0; a fill glued to a plane 4 cm above the support (perfectly consistent
    through THAT plane, as a pipeline's wrong plane would make it) and one that alternates per
    frame score badly; the same texture glued to the true plane is steady (flicker measures
    consistency; its wrong colours show in masked PSNR). ``flicker_truth`` is not bounded by a
    selection: the truth's own change through the true warp, small because the warp is right."""
    scene, root = sim
    truth = simulator_truth(scene, root / "gt", "removed_all", ["box"])
    names = truth.names
    views = {
        "truth": [truth.images[n] for n in names],
        "on the true plane": [plane_texture(truth, n, 0.0) for n in names],
        "on a plane 4 cm up": [plane_texture(truth, n, 0.04) for n in names],
        "alternating": [np.where(truth.masks[n][..., None], np.float32(k % 2), truth.images[n]).astype(np.float32)
                        for k, n in enumerate(names)],
    }
    rows, summ = removal_table(truth, {k: (names, v) for k, v in views.items()})
    assert len(rows) == 4 * len(names)
    t = summ["truth"]
    assert t["flicker"] == 0.0 and t["psnr"] > 90 and t["flicker_px"] > 100
    assert 0.0 < t["flicker_truth"] < 0.08, t["flicker_truth"]  # resampling a 4 cm checker 30 degrees apart
    for lift in (-0.01, 0.01):  # the true plane is where the truth agrees with itself best
        off = copy.deepcopy(truth)
        off.plane.offset = -lift
        _, s = removal_table(off, {"truth": (names, views["truth"])})
        assert s["truth"]["flicker_truth"] > t["flicker_truth"] + 0.01, (lift, s["truth"]["flicker_truth"])
    steady, wrong = summ["on the true plane"], summ["on a plane 4 cm up"]
    # steady on the plane: it misses only the truth's own change (resampling its texture)
    assert steady["flicker"] < 1.5 * t["flicker_truth"], (steady["flicker"], t["flicker_truth"])
    assert wrong["flicker"] > 2 * steady["flicker"], (wrong["flicker"], steady["flicker"])
    assert summ["alternating"]["flicker"] > 0.3
    assert steady["masked_psnr"] < 20  # steady but wrong colours
    # the same valid pixels for every method on the same frames
    assert len({v["flicker_px"] for v in summ.values()}) == 1


def test_the_steadiness_claim_needs_accuracy_beside_flicker(sim) -> None:
    """A fill steady on the true plane but of the wrong colours flickers less than the truth painted
    with per-frame noise (accurate, unsteady): flicker alone would call it the better fill; the
    claim as the tests state it (:func:`claims.steadier_and_as_accurate`) refuses it, and holds for
    the truth itself."""
    scene, root = sim
    truth = simulator_truth(scene, root / "gt", "removed_all", ["box"])
    names = truth.names
    rng = np.random.default_rng(0)
    noisy = [np.where(truth.masks[n][..., None],
                      np.clip(truth.images[n] + rng.normal(0.0, 0.1, truth.images[n].shape), 0, 1),
                      truth.images[n]).astype(np.float32) for n in names]
    views = {"truth": [truth.images[n] for n in names], "noisy": noisy,
             "steady, wrong": [plane_texture(truth, n, 0.0, wavelength=0.3) for n in names]}
    _, summ = removal_table(truth, {k: (names, v) for k, v in views.items()})
    wrong, noisy_s = summ["steady, wrong"], summ["noisy"]
    assert wrong["flicker"] < noisy_s["flicker"], (wrong, noisy_s)  # flicker alone prefers the wrong fill
    assert not steadier_and_as_accurate(wrong, noisy_s), (wrong, noisy_s)
    assert steadier_and_as_accurate(summ["truth"], noisy_s), (summ["truth"], noisy_s)


def test_summaries_per_split_and_frame_sets(sim) -> None:
    """Each method is scored on its own frames (erased frames: the training frames only), with the
    training and held-out views apart; masked PSNR pools the errors of all masked pixels."""
    scene, root = sim
    truth = simulator_truth(scene, root / "gt", "removed_all", ["box"])
    train = [n for n in truth.names if truth.split[n] == "train"]
    grey = {n: np.where(truth.masks[n][..., None], 0.5, truth.images[n]).astype(np.float32) for n in truth.names}
    _, summ = removal_table(truth, {"all": (truth.names, [grey[n] for n in truth.names]),
                                    "train only": (train, [grey[n] for n in train])})
    a, b = summ["all"], summ["train only"]
    assert a["frames"] == len(truth.names) and b["frames"] == len(train)
    assert set(a["splits"]) == {"train", "eval"} and set(b["splits"]) == {"train"}
    assert a["splits"]["train"]["masked_psnr"] == pytest.approx(b["masked_psnr"])
    se = sum(float(((grey[n] - truth.images[n]) ** 2)[truth.masks[n]].sum()) for n in truth.names)
    px = sum(int(truth.masks[n].sum()) * 3 for n in truth.names)
    assert a["masked_psnr"] == pytest.approx(10 * np.log10(px / se))


def test_flicker_reasons(sim, caplog) -> None:
    """One frame, masks that never overlap the plane, a real benchmark: every method's summary
    names the reason (``flicker_reason``), logged once; a scene where flicker is computed has none."""
    scene, root = sim
    truth = simulator_truth(scene, root / "gt", "removed_all", ["box"])
    imgs = [truth.images[n] for n in truth.names]

    def reasons(truth, methods):
        caplog.clear()
        with caplog.at_level("WARNING", logger="nerase.removal"):
            _, summ = removal_table(truth, methods)
        why = {v.get("flicker_reason") for v in summ.values()}
        assert len(why) == 1
        why = why.pop()
        assert (why is None) == ("flicker not computed" not in caplog.text)
        if why:
            assert caplog.text.count("flicker not computed") == 1 and why in caplog.text
        return why, summ

    why, summ = reasons(truth, {"a": (truth.names, imgs), "b": (truth.names, [i * 0.9 for i in imgs])})
    assert why is None and np.isfinite(summ["a"]["flicker"])
    why, _ = reasons(truth, {"a": (truth.names[:1], imgs[:1])})
    assert why.startswith("1 frame(s) scored")
    for n in truth.names:
        truth.plane.valid[n] = np.zeros_like(truth.plane.valid[n])
    why, summ = reasons(truth, {"a": (truth.names, imgs)})
    assert "support plane" in why and np.isnan(summ["a"]["flicker"]) and summ["a"]["flicker_px"] == 0


def bench(tmp_path: Path, test_masks: bool) -> Scene:
    """A SPIn-NeRF-like layout: 4 held-out views first (here the capture's own frames, with masks
    when ``test_masks``), then the training views."""
    spec = red_box_spec(frames=10)
    opts = {"holdout": {"first": 4}}
    scene = simulate_and_import(tmp_path, spec, "bench", opts)
    if not test_masks:  # drop the held-out frames' masks, as a benchmark without test masks
        cams = json.loads((scene.root / "cameras.json").read_text())
        for fr in cams["frames"][:4]:
            fr.pop("mask", None)
        (scene.root / "cameras.json").write_text(json.dumps(cams))
        scene = Scene(scene.root)
    return scene


def test_held_out_truth_scores_inside_the_test_masks_or_the_projected_occupancy(tmp_path: Path) -> None:
    """A real benchmark: only the held-out photos, inside their own test masks when the capture
    has them, else inside the geometry step's occupancy projected (one vote, no second dilation);
    no flicker (no true plane)."""
    scene = bench(tmp_path / "a", test_masks=True)
    truth = held_out_truth(scene, tmp_path / "no-geometry-needed")
    assert truth.names == scene.names[:4] and "test masks" in truth.mask_source
    assert all(np.array_equal(truth.masks[n], scene.mask(i)) for i, n in enumerate(truth.names))
    assert truth.plane is None and "real benchmark" in truth.no_flicker
    scene = bench(tmp_path / "b", test_masks=False)
    geo = tmp_path / "geo"
    geo.mkdir()
    true_mask = np.asarray(Image.open(tmp_path / "b" / "gt" / "masks" / "box" / f"{scene.names[0]}.png")) > 0
    # the occupancy: voxel centres filling the true box
    meta = json.loads((tmp_path / "b" / "gt" / "scene.json").read_text())["objects"][0]["box"]
    g = np.stack(np.meshgrid(*[np.linspace(-1, 1, 9)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pts = np.asarray(meta["center"]) + (g * np.asarray(meta["half_extents"])) @ np.asarray(meta["axes"])
    write_ply(geo / "occupancy.ply", pts)
    (geo / "box.json").write_text(json.dumps({"voxel": float(np.min(meta["half_extents"]) / 4 * scene.scale)}))
    truth = held_out_truth(scene, geo)
    assert "occupancy" in truth.mask_source
    m = truth.masks[scene.names[0]]
    assert (m & true_mask).sum() / (m | true_mask).sum() > 0.8
    with pytest.raises(InputError, match="holds no frame out"):
        held_out_truth(Scene(tmp_path / "a" / "scene").subset([5, 6]), geo)


def test_score_removal_scores_erased_frames_at_training_frames_only(sim, tmp_path: Path) -> None:
    """Through the step: an erased output is scored at the training frames (held-out frames are
    never erased), a stage-two output at every frame; the inputs' quality is in the summary."""
    scene, root = sim
    folder = tmp_path / "imgs"
    folder.mkdir()
    for n in scene.names:
        Image.open(root / "gt" / "removed_all" / f"{n}.png").save(folder / f"{n}.png")
    inputs = {"masks": "from a prompt (click), propagated", "depth": "sensor, exact (simulator)",
              "poses": "exact (simulator)", "perfect": ["depth", "poses"]}
    summ = score_removal(scene.root, tmp_path, root / "gt", "removed_all", ["box"], ["e", "s"], [folder, folder],
                         ["erased", "stage2"], "simulator", inputs, tmp_path / "m.csv", tmp_path / "m.json")
    assert summ["e"]["frames"] == len(scene.indices("train")) and summ["s"]["frames"] == len(scene)
    out = json.loads((tmp_path / "m.json").read_text())
    assert out["inputs"] == inputs and out["protocol"] == "simulator" and "true masks" in out["mask_source"]
    assert out["truth_images"] == str(root / "gt" / "removed_all") and out["removed"] == ["box"]  # what the pictures show
    with pytest.raises(ValueError, match="protocol"):
        score_removal(scene.root, tmp_path, root / "gt", "removed_all", ["box"], ["e"], [folder], ["erased"],
                      "guess", inputs, tmp_path / "m.csv", tmp_path / "m.json")
