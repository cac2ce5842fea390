"""The phone-like removal scenes (config/sim/phone_*.yaml): schema-valid, with the effects they are
meant to test on and lens distortion off, and wired into config/removal_sims.yaml with one click
on a training frame. Cheap: nothing is simulated."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from nerase.sim.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "config" / "sim"

#: spec -> (the effects it must have, the removed object)
SCENES = {
    "phone_box": ({"depth_noise", "pose_noise", "exposure", "motion_blur", "specular", "shadows"}, "box"),
    "phone_shadow": ({"depth_noise", "pose_noise", "exposure", "shadows"}, "bottle"),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_phone_spec_effects(name):
    spec = load_spec(SIM / f"{name}.yaml")
    effects, obj = SCENES[name]
    assert spec["name"] == name
    assert set(spec["effects"]) == effects
    # the importer undistorts the photos but the true object-free views would stay distorted
    assert "lens_distortion" not in spec["effects"]
    assert (spec["frames"], spec["image"]["width"], spec["image"]["height"]) == (60, 256, 192)
    dn = spec["effects"]["depth_noise"]
    assert dn["sigma_at_1m"] > 0 and dn["edge_holes"] > 0 and dn["hole_rate"] > 0
    assert spec["effects"]["shadows"]["softness_deg"] > 0
    assert obj in [o["name"] for o in spec["objects"]]


def test_phone_shadow_is_harsher():
    box = load_spec(SIM / "phone_box.yaml")["effects"]
    shadow = load_spec(SIM / "phone_shadow.yaml")["effects"]
    assert shadow["depth_noise"]["hole_rate"] > box["depth_noise"]["hole_rate"]
    assert shadow["depth_noise"]["max_range"] is not None
    assert shadow["pose_noise"]["rot_deg"] > box["pose_noise"]["rot_deg"]
    assert shadow["pose_noise"]["trans_m"] > box["pose_noise"]["trans_m"]


def test_removal_sims_entries():
    cfg = yaml.safe_load((ROOT / "config" / "removal_sims.yaml").read_text())
    scenes = {k: v for k, v in cfg["scenes"].items() if v.get("enabled", True)}
    for name, (_, obj) in SCENES.items():
        entry = scenes[name]
        assert entry["simulate"] == f"config/sim/{name}.yaml"
        assert entry["prompt"]["object"] == obj and len(entry["prompt"]["points"]) == 1
        assert entry["masks"] == {"dilation_px": 2}
    for name, entry in scenes.items():
        hold = entry["holdout"]
        assert hold == {"every": 10, "offset": 5}, name
        prompts = entry["prompt"] if isinstance(entry["prompt"], list) else [entry["prompt"]]
        for p in prompts:  # the prompt frame is a training frame
            index = int(p["frame"].split("-")[1])
            assert (index - hold["offset"]) % hold["every"] != 0, name


def test_forward_facing_removal_sims_click_the_object_and_hold_out_the_free_sweep():
    """config/removal_sims_ff.yaml: each scene's click lands on its object in the prompt frame (the
    truth rendered at that camera; the *_own scenes have no click: the capture's own masks), and
    ``holdout: {first: N}`` holds out exactly the free sweep's N object-free views (sorted before
    the capture's frames), with its test masks."""
    from nerase.sim.camera import OrbitPath
    from nerase.sim.render import look_at_center, render_views
    from nerase.sim.scene import build_scene

    cfg = yaml.safe_load((ROOT / "config" / "removal_sims_ff.yaml").read_text())
    scenes = {k: v for k, v in cfg["scenes"].items() if v.get("enabled", True)}
    assert len(scenes) == 6 and sum(v.get("depth_source") == "estimated" for v in scenes.values()) == 5
    own = {k for k, v in scenes.items() if "prompt" not in v}
    assert own == {"ff_bench_b_own", "ff_bench_phone_own"}
    for name, entry in scenes.items():
        spec = load_spec(ROOT / entry["simulate"])
        assert spec["path"]["arc_deg"] <= 40 and spec["frames"] == 60, name
        assert entry["holdout"] == {"first": spec["free_sweep"]["frames"]} and entry["test_mask_folder"] == "test_label"
        if name in own:
            continue
        p = entry["prompt"]
        index = int(p["frame"].split("-")[1])
        (x, y), = p["points"]
        spec["effects"] = {}  # where the object is does not depend on them
        scene = build_scene(spec)
        pose = scene.frame.pose(OrbitPath(spec["path"], spec["frames"], look_at_center(spec, scene), spec["seed"]).pose(index))
        mask = render_views(spec, [pose])[0]["masks"][p["object"]]
        assert mask[y, x] and mask.mean() > 0.1, name
