"""The scene decisions of nerase.discovery: truth, removal, depth, methods, each step's options."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from nerase.discovery import (
    GEOMETRY_TAU,
    IMPORT_OPTIONS,
    SceneSpec,
    discover,
    edit_targets,
    removal_methods,
    stage2_variants,
)
from nerase.io import InputError
from nerase.steps.variants import METHOD, VARIANTS

ROOT = Path(__file__).resolve().parents[1]
SCENE_SCHEMA = yaml.safe_load((ROOT / "config" / "schemas" / "scene.schema.yaml").read_text())
CONFIG_SCHEMA = yaml.safe_load((ROOT / "config" / "schemas" / "config.schema.yaml").read_text())
#: The baselines the config may name (``removal.baselines``).
CONFIG_SCHEMA_BASELINES = CONFIG_SCHEMA["properties"]["removal"]["properties"]["baselines"]["items"]["enum"]

#: Scene options that are not the import's, and what reads them instead.
NOT_IMPORTED = {
    "path": "discovery (the import's input)",
    "simulate": "discovery and the simulate rule (the import's input)",
    "enabled": "discovery",
    "format": "discovery (the import gets the detected format)",
    "colmap": "SceneSpec.colmap_mode (the import's inputs)",
    "field": "SceneSpec.field_options (stage one)",
    "presets": "SceneSpec.presets / preset_field_options (the train_preset rule)",
    "depth_source": "SceneSpec.depth_source (every step that uses depth; the import only through depth.withhold)",
    "depth_estimation": "SceneSpec.depth_estimation (the estimate_depth rule)",
    "masks": "the mask step",
    "geometry": "the geometry step",
    "removal_truth": "SceneSpec.truth_kind",
    "remove": "SceneSpec.removes",
    "boost": "SceneSpec.boosts (the boost rule)",
    "mesh": "SceneSpec.meshes (the mesh rule)",
    "isolate": "SceneSpec.isolates (the isolate rule)",
    "edits": "SceneSpec.edits (the edit rules)",
    "prompt": "the mask step, SceneSpec.truth_folder",
}


def spec(options: dict | None = None, fmt: str = "rgbd", simulate: Path | None = None) -> SceneSpec:
    return SceneSpec("s", Path("capture"), fmt, dict(options or {}), simulate=simulate)


@pytest.fixture
def sim_spec(tmp_path: Path) -> Path:
    p = tmp_path / "sim.yaml"
    p.write_text(yaml.safe_dump({"name": "sim", "objects": [{"name": "box"}, {"name": "can"}, {"name": "ball"}]}))
    return p


def test_truth_kind(sim_spec: Path) -> None:
    assert spec(simulate=sim_spec).truth_kind == "simulator"
    assert spec().truth_kind == "none"
    assert spec({"removal_truth": "held_out"}).truth_kind == "held_out"
    assert spec({"removal_truth": "none"}, simulate=sim_spec).truth_kind == "none"
    assert spec({"removal_truth": "simulator"}, simulate=sim_spec).truth_kind == "simulator"
    with pytest.raises(InputError, match="^scene s: removal_truth simulator needs a simulated scene$"):
        spec({"removal_truth": "simulator"}).truth_kind  # noqa: B018


def test_truth_folder(sim_spec: Path) -> None:
    def folder(prompt, **opts):
        return spec({"prompt": prompt, **opts}, simulate=sim_spec).truth_folder()

    assert folder(None) == "removed_all"  # the scene's own (all-object) masks
    assert folder({"frame": "f", "points": [[1, 2]]}) == "removed_all"
    assert folder({"frame": "f", "object": "can"}) == "removed/can"
    assert folder([{"object": "box"}]) == "removed/box"
    assert folder([{"object": o} for o in ("ball", "box", "can")]) == "removed_all"
    assert folder({"object": "can"}, removal_truth="held_out") == "images"
    with pytest.raises(InputError, match="no truth without exactly box, can .it renders each object removed alone "
                                         "and all of box, can, ball removed.$"):
        folder([{"object": "box"}, {"object": "can"}])


def test_sensor_depth_comes_from_the_format() -> None:
    assert spec(fmt="rgbd").has_sensor_depth and spec(fmt="polycam").has_sensor_depth
    for fmt in ("transforms", "llff", "colmap", "images"):
        assert not spec(fmt=fmt).has_sensor_depth


def test_removes(sim_spec: Path) -> None:
    assert spec(simulate=sim_spec).removes
    assert spec({"prompt": {"frame": "f"}}).removes
    assert not spec().removes
    assert spec({"remove": True}).removes
    assert not spec({"remove": False, "prompt": {"frame": "f"}}, simulate=sim_spec).removes


def test_colmap_mode() -> None:
    assert spec(fmt="images").colmap_mode == "pose"
    assert spec({"colmap": "always"}, fmt="llff").colmap_mode == "pose"
    assert spec({"colmap": "evaluate"}, fmt="transforms").colmap_mode == "evaluate"
    assert spec(fmt="transforms").colmap_mode == "none"


def test_import_options_are_the_imports_only() -> None:
    opts = {"downscale": 2, "holdout": {"every": 8}, "depth": {"scale": 1e-4}, "masks": {"dilation_px": 2},
            "geometry": {"plane": "none"}, "prompt": {"frame": "f"}, "field": {"max_steps": 3}, "format": "rgbd",
            "removal_truth": "none", "remove": True, "colmap": "evaluate"}
    s = spec(opts)
    assert s.import_options() == {"downscale": 2, "holdout": {"every": 8}, "depth": {"scale": 1e-4}}
    assert spec().import_options() == {}
    s.import_options()["holdout"]["every"] = 3
    assert s.options["holdout"] == {"every": 8}  # a copy


def test_every_option_the_importers_read_is_an_import_option() -> None:
    """The importers, and the steps that call them (the COLMAP accuracy check reads the scene's
    own poses with ``read_raw``), read no scene option outside ``IMPORT_OPTIONS``."""
    src = ROOT / "src" / "nerase"
    files = [*(src / "importers").rglob("*.py")]
    files += [p for p in src.rglob("*.py") if p not in files and re.search(r"\b(read_raw|import_scene)\(", p.read_text())]
    read = set()
    for path in files:
        read |= set(re.findall(r"options(?:\.get\(|\[)\s*[\"'](\w+)[\"']", path.read_text()))
    assert read, "the importers read no option: the pattern is stale"
    assert read - {"format"} <= set(IMPORT_OPTIONS), read - set(IMPORT_OPTIONS)


def test_a_preset_run_takes_the_presets_budget_and_the_scenes_other_field_options() -> None:
    s = spec({"presets": ["fast", "quality"], "field": {"preset": "balanced", "max_time_s": 30, "max_steps": 9,
                                                        "pose_refinement": "on"}})
    assert s.presets == ["fast", "quality"] and spec().presets == []
    assert s.preset_field_options("quality") == {"preset": "quality", "pose_refinement": "on"}


def test_every_scene_option_belongs_to_a_step() -> None:
    keys = set(SCENE_SCHEMA["properties"])
    assert not set(IMPORT_OPTIONS) & set(NOT_IMPORTED)
    assert keys == set(IMPORT_OPTIONS) | set(NOT_IMPORTED)


def test_geometry_options_and_their_schema_defaults() -> None:
    geo = SCENE_SCHEMA["properties"]["geometry"]["properties"]
    assert geo["tau"]["default"] == GEOMETRY_TAU == 0.9 and geo["plane"]["default"] == "fit"
    assert (spec().geometry_plane, spec().geometry_tau) == ("fit", 0.9)
    assert (spec({"geometry": {"plane": "none"}}).geometry_plane, spec({"geometry": {"plane": "none"}}).geometry_tau) == (
        "none", 0.9)
    assert spec({"geometry": {"tau": 0.75}}).geometry_tau == 0.75


def test_editing_rules_run_where_they_can() -> None:
    assert not spec().meshes and spec({"mesh": True}).meshes and not spec().boosts and spec({"boost": True}).boosts
    prompt = {"prompt": {"frame": "f", "points": [[1, 2]]}}
    assert spec({**prompt, "isolate": True}).isolates and not spec(prompt).isolates
    assert not spec({"isolate": True}).isolates  # no masks: nothing to isolate
    # no support plane: the isolated box has nothing to stand on
    assert not spec({**prompt, "isolate": True, "geometry": {"plane": "none"}}).isolates


def test_edits_are_checked_at_discovery(sim_spec: Path) -> None:
    prompt = {"prompt": {"frame": "f", "points": [[1, 2]], "object": "box"}, "isolate": True}
    move = {"name": "move", "kind": "move", "offset": [0.1, 0, 0]}
    s = spec({**prompt, "edits": [move, {"name": "gone", "kind": "remove"}]}, simulate=sim_spec)
    assert [e["name"] for e in s.edits] == ["move", "gone"] and s.edit("gone")["kind"] == "remove"
    assert edit_targets(s, True) == (["move", "gone"], True)
    assert edit_targets(spec({**prompt, "edits": [move]}), True) == (["move"], False)  # no truth: not scored
    with pytest.raises(InputError, match="removal: {enabled: true}"):
        edit_targets(s, False)
    with pytest.raises(InputError, match="isolate: true"):
        _ = spec({"prompt": prompt["prompt"], "edits": [move]}).edits
    with pytest.raises(InputError, match="used twice"):
        _ = spec({**prompt, "edits": [move, move]}).edits
    with pytest.raises(InputError, match=r"edits\[0\].*flip needs"):
        _ = spec({**prompt, "edits": [{"name": "f", "kind": "flip"}]}).edits
    assert edit_targets(spec(prompt), False) == ([], False)
    with pytest.raises(InputError, match="no edit 'spin'.*move, gone"):
        s.edit("spin")
    # every object removed together: the simulator's truth of an edit moves one
    together = {**prompt, "prompt": {"frame": "f", "points": [[1, 2]]}, "edits": [move]}
    with pytest.raises(InputError, match="moves one object.*box, can, ball"):
        edit_targets(spec(together, simulate=ROOT / "config" / "sim" / "multi.yaml"), True)


def test_mask_options() -> None:
    assert spec().prompt is None and spec().mask_options == {}
    s = spec({"prompt": {"frame": "f"}, "masks": {"dilation_px": 2}})
    assert s.prompt == {"frame": "f"} and s.mask_options == {"dilation_px": 2}


def test_field_options_merge_over_the_config() -> None:
    base = {"preset": "balanced", "max_time_s": 240}
    assert spec().field_options(base) == base
    assert spec({"field": {"max_time_s": 10, "appearance": True}}).field_options(base) == {
        "preset": "balanced", "max_time_s": 10, "appearance": True}
    assert base == {"preset": "balanced", "max_time_s": 240}


def test_removal_methods(sim_spec: Path) -> None:
    baselines = ["per_frame", "skip", "unrectified"]
    assert removal_methods(spec(simulate=sim_spec), baselines) == [
        ("nerase (stage two)", "method", "stage2"),
        ("nerase (erased frames)", "method", "erased"),
        ("per-frame 2D inpainting (a)", "per_frame", "erased"),
        ("skip render, no inpainting (b)", "skip", "erased"),
        ("no plane estimation (c)", "unrectified", "erased"),
    ]
    # stage2_baselines: the baselines' stage-two fields are trained, and scored
    assert removal_methods(spec(simulate=sim_spec), ["skip", "pca_box"], True)[-2:] == [
        ("skip render, no inpainting (b), stage two", "skip", "stage2"),
        ("box on principal axes (d), stage two", "pca_box", "stage2"),
    ]
    assert removal_methods(spec({"removal_truth": "held_out"}), ["skip"]) == [
        ("nerase (stage two)", "method", "stage2"),
        ("skip render, no inpainting (b), stage two", "skip", "stage2"),
    ]
    # every baseline the config schema allows has its rows in the variant table, next to the method
    assert set(VARIANTS) - {METHOD} == set(CONFIG_SCHEMA_BASELINES)


def test_input_quality_says_which_inputs_are_perfect() -> None:
    """The removal table's label of perfect inputs: a simulated capture without a prompt uses the
    simulator's true masks; its depth and poses are exact unless the spec adds noise to them."""
    clean, noisy = ROOT / "config" / "sim" / "demo.yaml", ROOT / "config" / "sim" / "phone_box.yaml"
    q = spec(simulate=clean).input_quality()
    assert q["masks"] == "the simulator's true masks" and q["perfect"] == ["masks", "depth", "poses"]
    q = spec({"prompt": {"frame": "f", "points": [[1, 2]]}}, simulate=clean).input_quality()
    assert q["masks"] == "from a prompt (click), propagated" and q["perfect"] == ["depth", "poses"]
    q = spec({"prompt": {"frame": "f", "box": [1, 2, 3, 4]}}, simulate=noisy).input_quality()
    assert q["perfect"] == [] and "noise" in q["depth"] and "noise" in q["poses"] and "(box)" in q["masks"]
    q = spec({"prompt": {"frame": "f", "points": [[1, 2]]}}).input_quality()
    assert q["perfect"] == [] and q["masks"].startswith("from a prompt") and q["depth"] == "sensor"


def test_stage2_variants() -> None:
    assert stage2_variants({"baselines": ["skip"], "stage2_baselines": False}) == ["method"]
    assert stage2_variants({"baselines": ["skip", "per_frame"], "stage2_baselines": True}) == ["method", "skip", "per_frame"]
    # a list: those baselines (of removal.baselines, in its order), not one that is not scored
    assert stage2_variants({"baselines": ["skip", "per_frame", "unrectified"],
                            "stage2_baselines": ["unrectified", "per_frame", "pca_box"]}) == ["method", "per_frame",
                                                                                              "unrectified"]


def test_an_object_free_simulated_scene_must_not_remove() -> None:
    """A field benchmark's object-free sim (config/ff_field.yaml's) has nothing to remove: without
    remove: false discovery says so before any job, naming the scene and its spec."""
    sim = str(ROOT / "config" / "sim" / "ff_bench_b_free.yaml")
    with pytest.raises(InputError, match=r"scene free: simulator spec .*ff_bench_b_free.yaml has no objects.*remove: false"):
        discover({"scenes": {"demo": {"enabled": False}, "free": {"simulate": sim}}}, ROOT)
    got = discover({"scenes": {"demo": {"enabled": False}, "free": {"simulate": sim, "remove": False}}}, ROOT)
    assert not got["free"].removes


def test_the_colour_camera_offset_is_refused_where_an_object_is_placed() -> None:
    """rig_offset (the field's colour camera offset) with the removal chain is refused when the
    field options are asked for (before any job); a field-only scene takes it."""
    sim = str(ROOT / "config" / "sim" / "demo_rig.yaml")
    got = discover({"scenes": {"demo": {"enabled": False}, "rig": {"simulate": sim},
                              "plain": {"simulate": sim, "remove": False}}}, ROOT)
    assert got["rig"].field_options({"preset": "balanced"})["preset"] == "balanced"
    with pytest.raises(InputError, match=r"scene rig: field rig_offset 'on' with the object removed.*rig_offset: off"):
        got["rig"].field_options({"preset": "balanced", "rig_offset": "on"})
    assert got["plain"].field_options({"rig_offset": "on"})["rig_offset"] == "on"
    assert got["rig"].field_options({"rig_offset": "off"})["rig_offset"] == "off"
