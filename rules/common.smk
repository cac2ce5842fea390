# Shared set-up: config validation, scene discovery, target lists and input functions.
import re
import sys
from pathlib import Path

import yaml
from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version, validate

min_version("9.0")

sys.path.insert(0, str(Path(workflow.basedir) / "src"))

from nerase.discovery import discover, merge  # noqa: E402
from nerase.io import InputError  # noqa: E402

validate(config, schema="../config/schemas/config.schema.yaml", set_default=True)

RESULTS = config["results"]
try:
    SCENES = discover(config, base=Path(workflow.basedir))
except InputError as exc:
    raise WorkflowError(f"scene discovery failed: {exc}") from None


wildcard_constraints:
    scene="|".join(re.escape(name) for name in sorted(SCENES)) or "(?!)",


def scene(wildcards):
    return SCENES[wildcards.scene]


def scene_source(wildcards):
    """The capture the import reads: the simulator's output or the user's folder."""
    return str(scene(wildcards).path)


def import_inputs(wildcards):
    s = scene(wildcards)
    inputs = {"source": str(s.path)}
    if s.colmap_mode == "pose":
        inputs["colmap"] = f"{RESULTS}/{s.name}/colmap/sparse"
    return inputs


def colmap_images(wildcards):
    return str(scene(wildcards).path)


def field_options(wildcards):
    """The config's field section, overridden by the scene's own field options."""
    return merge(config["field"], scene(wildcards).options.get("field") or {})


def geometry_inputs(wildcards):
    """Scene and masks; the stage-one field too when the capture brings no depth."""
    s = scene(wildcards)
    inputs = {
        "scene": f"{RESULTS}/{s.name}/scene",
        "masks": f"{RESULTS}/{s.name}/masks",
    }
    if s.format not in ("rgbd", "polycam"):
        inputs["checkpoint"] = f"{RESULTS}/{s.name}/stage1/field.pt"
    return inputs


def truth_kind(s):
    """What a scene's removal is scored against: simulator, held_out or none (scene option
    removal_truth; auto: the simulator's truth for simulated scenes, none otherwise)."""
    kind = s.options.get("removal_truth", "auto")
    if kind == "auto":
        return "simulator" if s.simulate else "none"
    if kind == "simulator" and not s.simulate:
        raise WorkflowError(
            f"scene {s.name}: removal_truth simulator needs a simulated scene"
        )
    return kind


BASELINE_NAMES = {
    "per_frame": "per-frame 2D inpainting (a)",
    "skip": "skip render, no inpainting (b)",
    "unrectified": "box not on the plane (c)",
}


def removal_methods(wildcards):
    """(label, folder of object-free images) per scored method. Against the simulator's truth (the
    same cameras): stage two of the full method, its erased frames, and the baselines' erased
    frames. Against held-out object-free photos (other cameras): every method's stage-two field
    rendered there (the SPIn-NeRF protocol)."""
    base = f"{RESULTS}/{wildcards.scene}"
    baselines = config["removal"]["baselines"]
    if truth_kind(scene(wildcards)) == "held_out":
        return [("nerase (stage two)", f"{base}/stage2/nsa/renders/rgb")] + [
            (f"{BASELINE_NAMES[b]}, stage two", f"{base}/stage2/{b}/renders/rgb")
            for b in baselines
        ]
    methods = [
        ("nerase (stage two)", f"{base}/stage2/nsa/renders/rgb"),
        ("nerase (erased frames)", f"{base}/erased/nsa/images"),
    ]
    methods += [(BASELINE_NAMES[b], f"{base}/erased/{b}/images") for b in baselines]
    return methods


def path_checkpoint(wildcards):
    stage = "stage1" if wildcards.which == "with_object" else "stage2/nsa"
    return f"{RESULTS}/{wildcards.scene}/{stage}/field.pt"


def removal_truth(wildcards):
    """The true object-free views in the simulator's truth folder: without the prompted object,
    without every object when the scene's own (all-object) masks are used or every object is
    prompted (removed together). Held out: the scene's images folder."""
    s = scene(wildcards)
    if truth_kind(s) == "held_out":
        return "images"
    prompt = s.options.get("prompt") or {}
    prompts = prompt if isinstance(prompt, list) else [prompt]
    objs = [p.get("object") for p in prompts if p.get("object")]
    if not objs:
        return "removed_all"
    if len(objs) == 1:
        return f"removed/{objs[0]}"
    with open(s.simulate) as fh:
        spec_objects = [o["name"] for o in yaml.safe_load(fh).get("objects", [])]
    if sorted(objs) != sorted(spec_objects):
        raise WorkflowError(
            f"scene {s.name}: the simulator has no truth without exactly {', '.join(objs)} "
            f"(it renders each object removed alone and all of {', '.join(spec_objects)} removed)"
        )
    return "removed_all"


def removal_metric_inputs(wildcards):
    base = f"{RESULTS}/{wildcards.scene}"
    methods = removal_methods(wildcards)
    held_out = truth_kind(scene(wildcards)) == "held_out"
    return {
        "scene": f"{base}/scene",
        "masks": f"{base}/masks",
        "geometry": f"{base}/geometry",
        # held out: the object-free photos are the scene's own held-out frames
        "truth": f"{base}/scene" if held_out else f"{RESULTS}/sim/{wildcards.scene}/gt",
        "methods": [m[1].rsplit("/", 1)[0] for m in methods],
    }


def all_targets():
    targets = [f"{RESULTS}/{name}/scene" for name in SCENES]
    targets += [f"{RESULTS}/{name}/stage1/render_metrics.json" for name in SCENES]
    # masks: scenes with a prompt, and simulated scenes (their masks are provided)
    masked = [
        s.name
        for s in SCENES.values()
        if s.options.get("remove", bool(s.options.get("prompt") or s.simulate))
    ]
    targets += [f"{RESULTS}/{name}/masks_report.json" for name in masked]
    targets += [f"{RESULTS}/{name}/geometry_report.json" for name in masked]
    if config["removal"]["enabled"]:
        variants = ["nsa"] + (
            config["removal"]["baselines"]
            if config["removal"]["stage2_baselines"]
            else []
        )
        targets += [
            f"{RESULTS}/{name}/stage2/{v}/render_metrics.json"
            for name in masked
            for v in variants
        ]
        targets += [
            f"{RESULTS}/{s.name}/removal/metrics.json"
            for s in SCENES.values()
            if s.name in masked and truth_kind(s) != "none"
        ]
        targets += [
            f"{RESULTS}/{name}/path/{which}.json"
            for name in masked
            for which in ("with_object", "without_object")
        ]
    targets += [
        f"{RESULTS}/{s.name}/colmap/accuracy.json"
        for s in SCENES.values()
        if s.colmap_mode == "evaluate"
    ]
    return targets
