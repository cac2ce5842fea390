# Shared set-up: config validation, scene discovery, target lists and input functions.
# The decisions (truth, which scenes remove, which methods are scored, which options each step
# reads) are nerase.discovery's; these functions only turn them into paths and params, and
# a decision's InputError into a WorkflowError (one line, no traceback).
import re
import sys
from pathlib import Path

from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version, validate

min_version("9.0")

sys.path.insert(0, str(Path(workflow.basedir) / "src"))

from nerase import discovery  # noqa: E402
from nerase.discovery import discover, merge  # noqa: E402
from nerase.io import InputError  # noqa: E402
from nerase.steps.accumulation import render_set  # noqa: E402
from nerase.steps.variants import METHOD  # noqa: E402
from nerase.steps.variants import VARIANTS as ERASE_VARIANTS  # noqa: E402

validate(config, schema="../config/schemas/config.schema.yaml", set_default=True)


def decided(decision, prefix=""):
    """``decision()``, a decision of nerase's; its InputError as a WorkflowError (one line, no
    traceback), after ``prefix``."""
    try:
        return decision()
    except InputError as exc:
        raise WorkflowError(f"{prefix}{exc}") from None


RESULTS = config["results"]
SCENES = decided(
    lambda: discover(config, base=Path(workflow.basedir)), "scene discovery failed: "
)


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


def import_options(wildcards):
    """The scene options the import reads (nerase.discovery.IMPORT_OPTIONS)."""
    return scene(wildcards).import_options()


def field_options(wildcards):
    """The config's field section, overridden by the scene's own field options."""
    return scene(wildcards).field_options(config["field"])


def stage2_field_options(wildcards):
    """Stage one's field options, overridden by the removal's stage-two options."""
    return merge(field_options(wildcards), config["removal"]["stage2"])


def depth_source(wildcards):
    """Where the scene's depth comes from: sensor, estimated or none (SceneSpec.depth_source)."""
    return decided(lambda: scene(wildcards).depth_source)


def depth_inputs(wildcards):
    """The depth step's folder, for the steps that read depth, when the depth is estimated."""
    if depth_source(wildcards) == "estimated":
        return {"depth": f"{RESULTS}/{wildcards.scene}/depth"}
    return {}


def geometry_inputs(wildcards):
    """Scene, masks (and their report: how far they were grown) and the depth; the stage-one
    field when the scene has no depth at all."""
    s = scene(wildcards)
    inputs = {
        "scene": f"{RESULTS}/{s.name}/scene",
        "masks": f"{RESULTS}/{s.name}/masks",
        "masks_report": f"{RESULTS}/{s.name}/masks_report.json",
        **depth_inputs(wildcards),
    }
    if depth_source(wildcards) == "none":
        inputs["checkpoint"] = f"{RESULTS}/{s.name}/stage1/field.pt"
    return inputs


def shadow_inputs(wildcards):
    """The shadows step's inputs: the geometry step's and its folder (plane and boxes)."""
    return {
        **geometry_inputs(wildcards),
        "geometry": f"{RESULTS}/{wildcards.scene}/geometry",
    }


def erase_inputs(wildcards):
    """The erase step's inputs for one variant, as its entry in nerase.steps.variants.VARIANTS
    needs them: the field's variants the geometry and the stage-one field, a variant that reuses
    another's renders (the method: skip's) that variant's folder.
    """
    base = f"{RESULTS}/{wildcards.scene}"
    variant = ERASE_VARIANTS[wildcards.variant]
    # the depth: the field's variants reproject other photos through it, and every erased scene
    # carries it to stage two (each baseline changes one thing)
    inputs = {
        "scene": f"{base}/scene",
        "masks": f"{base}/masks",
        # the removed objects' cast shadows lifted from the photos, for every variant alike
        "shadows": f"{base}/shadows",
        **depth_inputs(wildcards),
    }
    if variant.field:
        inputs["geometry"] = f"{base}/geometry"
        inputs["checkpoint"] = f"{base}/stage1/field.pt"
    if variant.renders_from:
        inputs["renders"] = f"{base}/erased/{variant.renders_from}"
    return inputs


def erase_options(wildcards):
    """The removal.inpaint options the variant reads (EraseVariant.options)."""
    return ERASE_VARIANTS[wildcards.variant].options(config["removal"]["inpaint"])


def truth_kind(s):
    """What a scene's removal is scored against: simulator, held_out or none."""
    return decided(lambda: s.truth_kind)


METHOD_FOLDERS = {"stage2": "stage2/{}/renders/rgb", "erased": "erased/{}/images"}


def scored_method_folders(wildcards):
    """(label, folder of object-free images, output) per scored method (nerase.discovery.removal_methods)."""
    base = f"{RESULTS}/{wildcards.scene}"
    methods = decided(
        lambda: discovery.removal_methods(
            scene(wildcards),
            config["removal"]["baselines"],
            config["removal"]["stage2_baselines"],
        )
    )
    return [
        (label, f"{base}/{METHOD_FOLDERS[output].format(variant)}", output)
        for label, variant, output in methods
    ]


def path_checkpoint(wildcards):
    """With the object: the stage-one field; without it: the method's stage-two field."""
    stage = "stage1" if wildcards.which == "with_object" else f"stage2/{METHOD}"
    return f"{RESULTS}/{wildcards.scene}/{stage}/field.pt"


def removal_truth(wildcards):
    """The truth the removal is scored against: protocol, the object-free views' folder in the
    simulator's truth folder and the objects removed (SceneSpec.truth_folder, removed_objects).
    """
    s = scene(wildcards)
    protocol = truth_kind(s)
    if protocol == "held_out":
        return {"protocol": protocol, "folder": "", "removed": []}
    return decided(
        lambda: {
            "protocol": protocol,
            "folder": s.truth_folder(),
            "removed": s.removed_objects(),
        }
    )


def removal_metric_inputs(wildcards):
    base = f"{RESULTS}/{wildcards.scene}"
    methods = scored_method_folders(wildcards)
    inputs = {
        "scene": f"{base}/scene",
        "geometry": f"{base}/geometry",
        "methods": [m[1].rsplit("/", 1)[0] for m in methods],
    }
    # held out: the truth is the scene's own held-out photos; simulator: its truth folder
    if truth_kind(scene(wildcards)) != "held_out":
        inputs["truth"] = f"{RESULTS}/sim/{wildcards.scene}/gt"
    return inputs


def accumulation_inputs(wildcards):
    """The render set ``renders`` names (stage1, stage2.VARIANT, path.WHICH, boost.RUN): its folder (whose
    acc/ the step reads) and, for a stage's renders, its render_metrics.json (the views' splits).
    """
    base = f"{RESULTS}/{wildcards.scene}"
    kind, _, name = wildcards.renders.partition(".")
    if kind == "path":
        return {"renders": f"{base}/path/{name}"}
    if kind == "boost":
        return {"renders": f"{base}/boost"}
    stage = "stage1" if kind == "stage1" else f"stage2/{name}"
    return {
        "renders": f"{base}/{stage}/renders",
        "metrics": f"{base}/{stage}/render_metrics.json",
    }


def boost_inputs(wildcards):
    """The user's ONNX inpainting model of boost.inpaint onnx, when set (a change reruns the boost)."""
    model = config["boost"].get("model")
    return {"model": model} if model else {}


def scene_edits(wildcards):
    """The scene's edits (SceneSpec.edits)."""
    return decided(lambda: scene(wildcards).edits)


def edit_metric_inputs(wildcards):
    """Per edit its field's folder, its 2D baseline's and its simulated truth."""
    base = f"{RESULTS}/{wildcards.scene}"
    names = [e["name"] for e in scene_edits(wildcards)]
    return {
        "scene": f"{base}/scene",
        "fields": [f"{base}/edit/{n}" for n in names],
        "baselines": [f"{base}/edit_baseline/{n}" for n in names],
        "truths": [f"{RESULTS}/sim/{wildcards.scene}/edit/{n}" for n in names],
    }


def accumulation_set(wildcards):
    """Where in its input folder a render set's acc/ lies and the split of views without
    render metrics (nerase.steps.accumulation.render_set)."""
    folder, split = render_set(wildcards.renders)
    return {"folder": folder, "split": split}


def all_targets():
    """Every scene's outputs of the default job (nerase.discovery.scene_targets)."""
    return decided(
        lambda: [
            t
            for s in SCENES.values()
            for t in discovery.scene_targets(s, config["removal"], RESULTS)
        ]
    )


def render_sheet_inputs(wildcards):
    """Stage one's renders, and where the scene removes its object the method's erased frames
    and its stage-two renders: the columns of the scene's render sheet."""
    base = f"{RESULTS}/{wildcards.scene}"
    inputs = {"scene": f"{base}/scene", "stage1": f"{base}/stage1/renders"}
    if scene(wildcards).removes and config["removal"]["enabled"]:
        inputs["erased"] = f"{base}/erased/{METHOD}"
        inputs["stage2"] = f"{base}/stage2/{METHOD}/renders"
    return inputs
