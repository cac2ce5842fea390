"""Scene discovery: turn the workflow config into the list of scenes to run.

A scene comes from one of three places: a sub-folder (or Polycam .zip) of a ``datasets`` folder,
an explicit ``scenes.NAME.path``, or a simulator spec ``scenes.NAME.simulate``. A ``scenes``
entry without ``path`` or ``simulate`` adds options to the dataset scene of that name. Options
merge as ``defaults`` < scene options. Only file names are read here, never pixels, so
discovery is cheap enough for every Snakemake start (dry runs and ``--lint`` included).

The scene's decisions live here too (``SceneSpec`` properties and the module functions below):
what its removal is scored against, which scenes run the removal chain, whether the geometry step
needs the stage-one field, which methods are scored, and which options each step reads, so that a
rule's params hold only those (Snakemake reruns a job whose params change).
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from nerase.importers import detect_format
from nerase.io import InputError
from nerase.placement import Edit
from nerase.sim.spec import load_spec
from nerase.steps.variants import METHOD, VARIANTS

NAME_RE = re.compile(r"[^A-Za-z0-9_.-]+")


#: Field options that set a training's budget: a preset run takes its preset's own.
BUDGET_KEYS = ("max_time_s", "max_steps", "lr_decay_steps")

#: Scene options the import reads (``nerase.importers``: the format readers and ``write_scene``;
#: the COLMAP accuracy check reads the scene's own poses through the same readers). ``format`` is
#: not among them: the import is given the detected format (``SceneSpec.format``) instead.
IMPORT_OPTIONS = (
    "downscale",
    "frames",
    "holdout",
    "skip_missing_images",
    "sequence",
    "image_folder",
    "mask_folder",
    "test_mask_folder",
    "background",
    "depth",
    "polycam_corrected",
)

#: Occupancy vote threshold of the geometry step when the scene sets no ``geometry.tau``.
GEOMETRY_TAU = 0.9

#: Formats whose captures bring sensor depth: their geometry step needs no stage-one field.
DEPTH_FORMATS = ("rgbd", "polycam")

@dataclass
class SceneSpec:
    name: str
    path: Path
    format: str
    options: dict = field(default_factory=dict)
    simulate: Path | None = None

    @property
    def colmap_mode(self) -> str:
        """``none``, ``pose`` (COLMAP gives the poses) or ``evaluate`` (COLMAP measured only)."""
        mode = self.options.get("colmap", "auto")
        if self.format == "images" or mode == "always":
            return "pose"
        return "evaluate" if mode == "evaluate" else "none"

    @property
    def has_sensor_depth(self) -> bool:
        """Whether the capture's format brings depth (``DEPTH_FORMATS``); without it the geometry
        step takes its depth from the stage-one field."""
        return self.format in DEPTH_FORMATS

    @property
    def depth_source(self) -> str:
        """Where every step's depth comes from (scene option ``depth_source``): ``sensor`` (the
        capture's), ``estimated`` (rule ``estimate_depth``: multi-view depth from the photos, the
        capture's own depth withheld at import) or ``none`` (the geometry takes the stage-one
        field's rendered depth). ``auto`` (default): ``sensor`` when the capture's format brings
        depth, else ``estimated``.

        Raises:
            InputError: ``sensor`` for a capture whose format brings no depth.
        """
        source = self.options.get("depth_source", "auto")
        if source == "auto":
            return "sensor" if self.has_sensor_depth else "estimated"
        if source == "sensor" and not self.has_sensor_depth:
            raise InputError(f"scene {self.name}: depth_source sensor, but a {self.format} capture brings no depth "
                             "(use auto or estimated: multi-view depth from the photos)")
        return source

    @property
    def depth_estimation(self) -> dict:
        """The depth step's options (scene option ``depth_estimation``), ``{}`` when unset."""
        return dict(self.options.get("depth_estimation") or {})

    @property
    def removes(self) -> bool:
        """Whether the removal chain runs (scene option ``remove``; default: the scene has a
        prompt or is simulated, i.e. has masks)."""
        return self.options.get("remove", bool(self.options.get("prompt") or self.simulate))

    @property
    def meshes(self) -> bool:
        """Whether the stage-one field's mesh is extracted (scene option ``mesh``; off by default:
        a field with no surface at the mesh level is an error, which would stop a batch run)."""
        return bool(self.options.get("mesh", False))

    @property
    def isolates(self) -> bool:
        """Whether the masked object is isolated in 3D (scene option ``isolate``, off by default;
        only for scenes with masks, :attr:`removes`, and a support plane: its box stands on it)."""
        return self.removes and self.geometry_plane != "none" and bool(self.options.get("isolate", False))

    @property
    def edits(self) -> list[dict]:
        """The scene's edits of its masked object (scene option ``edits``), each checked by
        :meth:`nerase.placement.Edit.from_dict` and their names unique. An edit pastes the isolated
        object into the removal chain's stage-two field, so it needs :attr:`isolates`.

        Raises:
            InputError: an edit that is not valid, a name used twice, or edits without ``isolate``.
        """
        raw = self.options.get("edits") or []
        if raw and not self.isolates:
            raise InputError(f"scene {self.name}: edits need the object isolated in 3D (isolate: true, masks and a "
                             "support plane)")
        names: list[str] = []
        for k, d in enumerate(raw):
            e = Edit.from_dict(d, where=f"scene {self.name}: edits[{k}]")
            if e.name in names:
                raise InputError(f"scene {self.name}: edit name {e.name!r} used twice")
            names.append(e.name)
        return [copy.deepcopy(d) for d in raw]

    def edit(self, name: str) -> dict:
        """The scene's edit called ``name`` (:attr:`edits`).

        Raises:
            InputError: the scene has no edit of that name.
        """
        edits = self.edits
        for e in edits:
            if e["name"] == name:
                return e
        raise InputError(f"scene {self.name}: no edit {name!r} (its edits: {', '.join(e['name'] for e in edits) or 'none'})")

    @property
    def boosts(self) -> bool:
        """Whether NeRF This! boosting runs on the stage-one field (scene option ``boost``; off by
        default: it costs two continued trainings)."""
        return bool(self.options.get("boost", False))

    @property
    def truth_kind(self) -> str:
        """What the scene's removal is scored against: simulator, held_out or none (scene option
        removal_truth; auto: the simulator's truth for simulated scenes, none otherwise).

        Raises:
            InputError: ``simulator`` for a scene that is not simulated.
        """
        kind = self.options.get("removal_truth", "auto")
        if kind == "auto":
            return "simulator" if self.simulate else "none"
        if kind == "simulator" and not self.simulate:
            raise InputError(f"scene {self.name}: removal_truth simulator needs a simulated scene")
        return kind

    def truth_folder(self) -> str:
        """The true object-free views, relative to the truth folder. Simulator: without the
        prompted object (``removed/OBJECT``), or without every object (``removed_all``) when the
        scene's own (all-object) masks are used or every object is prompted (removed together).
        Held out: the scene's ``images`` folder.

        Raises:
            InputError: several objects prompted but not all of the simulator spec's objects.
        """
        if self.truth_kind == "held_out":
            return "images"
        prompt = self.options.get("prompt") or {}
        prompts = prompt if isinstance(prompt, list) else [prompt]
        objs = [p.get("object") for p in prompts if p.get("object")]
        if not objs:
            return "removed_all"
        if len(objs) == 1:
            return f"removed/{objs[0]}"
        with open(self.simulate) as fh:
            spec_objects = [o["name"] for o in yaml.safe_load(fh).get("objects", [])]
        if sorted(objs) != sorted(spec_objects):
            raise InputError(
                f"scene {self.name}: the simulator has no truth without exactly {', '.join(objs)} "
                f"(it renders each object removed alone and all of {', '.join(spec_objects)} removed)"
            )
        return "removed_all"

    def removed_objects(self) -> list[str]:
        """The simulator objects the removal takes away (its truth folder's): the prompted object,
        or every object of the spec (``removed_all``)."""
        folder = self.truth_folder()
        if folder.startswith("removed/"):
            return [folder.split("/", 1)[1]]
        return [o["name"] for o in load_spec(self.simulate).get("objects", [])]

    def input_quality(self) -> dict:
        """How perfect the removal chain's inputs are, for the removal table: ``masks``, ``depth``
        and ``poses`` described, and ``perfect`` listing those that are exact (a simulator's truth:
        its own masks without a prompt, depth without ``depth_noise``, poses without ``pose_noise``)."""
        prompts = self.prompt if isinstance(self.prompt, list) else [self.prompt] if self.prompt else []
        kinds = sorted({"click" if p.get("points") else "box" if p.get("box") else "mask" for p in prompts})
        effects = (load_spec(self.simulate).get("effects") or {}) if self.simulate else {}
        if prompts:
            masks = f"from a prompt ({', '.join(kinds)}), propagated"
        else:
            masks = "the simulator's true masks" if self.simulate else "the capture's own masks"
        source = self.depth_source
        depth = {"estimated": "estimated (multi-view, from the photos; sensor depth withheld)" if self.has_sensor_depth
                 else "estimated (multi-view, from the photos)", "none": "none (the stage-one field's)"}.get(source, "sensor")
        if self.simulate:
            if source == "sensor":
                depth = "sensor, simulated phone noise and holes" if "depth_noise" in effects else "sensor, exact (simulator)"
            poses = "simulated tracking noise" if "pose_noise" in effects else "exact (simulator)"
        else:
            poses = "COLMAP" if self.colmap_mode == "pose" else "the capture's"
        exact_depth = self.simulate and source == "sensor" and "depth_noise" not in effects
        perfect = [k for k, exact in (("masks", self.simulate and not prompts), ("depth", exact_depth),
                                      ("poses", self.simulate and "pose_noise" not in effects)) if exact]
        return {"masks": masks, "depth": depth, "poses": poses, "perfect": perfect}

    def import_options(self) -> dict:
        """The scene options the import reads (``IMPORT_OPTIONS``, those the scene sets): the
        mask, geometry, field and removal options stay out, so changing them re-imports nothing."""
        opts = {k: copy.deepcopy(self.options[k]) for k in IMPORT_OPTIONS if k in self.options}
        if self.has_sensor_depth and self.depth_source != "sensor":
            # depth withheld: the import never reads it, so it shapes nothing (not even the normalization)
            opts["depth"] = {**opts.get("depth", {}), "withhold": True}
        return opts

    @property
    def prompt(self):
        """The mask step's object prompt (a dict, a list of them, or None: the scene's own masks)."""
        return self.options.get("prompt")

    @property
    def mask_options(self) -> dict:
        """The scene's ``masks`` options (method, dilation_px, segmenter), ``{}`` when unset."""
        return self.options.get("masks") or {}

    @property
    def geometry_plane(self) -> str | dict:
        """``geometry.plane``: ``fit`` (default), ``none`` or three clicks ``{frame, points}``."""
        return (self.options.get("geometry") or {}).get("plane", "fit")

    @property
    def geometry_tau(self) -> float:
        """``geometry.tau``: the occupancy vote threshold (default ``GEOMETRY_TAU``)."""
        return (self.options.get("geometry") or {}).get("tau", GEOMETRY_TAU)

    @property
    def presets(self) -> list[str]:
        """The field presets the scene's stage one is also trained with (scene option ``presets``)."""
        return list(self.options.get("presets") or [])

    def preset_field_options(self, preset: str) -> dict:
        """A preset run's field options: the preset at its own budget, with the scene's own field
        options other than the budget (``BUDGET_KEYS``) and the preset; the config's field section
        stays out (it sets the pipeline's budget, not the preset's)."""
        own = {k: v for k, v in (self.options.get("field") or {}).items() if k not in BUDGET_KEYS and k != "preset"}
        return {**copy.deepcopy(own), "preset": preset}

    def field_options(self, field_config: dict) -> dict:
        """The config's field section, overridden by the scene's own field options.

        Raises:
            InputError: the colour camera's offset (``rig_offset`` other than off) on a scene that
                removes, isolates or boosts an object: those steps place the object through the
                given poses, which the offset's field no longer follows.
        """
        opts = merge(field_config, self.options.get("field") or {})
        rig = opts.get("rig_offset", "off")
        if rig not in ("off", False, None) and (self.removes or self.isolates or self.boosts):
            raise InputError(f"scene {self.name}: field rig_offset {rig!r} with the object removed, isolated or "
                             "boosted: those steps place the object through the given poses, which a field "
                             "trained with the colour camera's offset does not follow; set rig_offset: off or "
                             "remove: false (and no isolate / boost)")
        return opts


def trained_baselines(baselines: list[str], stage2_baselines: bool | list[str]) -> list[str]:
    """The baselines (of ``baselines``, in its order) whose frames train a stage-two field:
    ``stage2_baselines`` true (all), false (none) or a list of them (those also in ``baselines``)."""
    if isinstance(stage2_baselines, bool):
        return list(baselines) if stage2_baselines else []
    return [b for b in baselines if b in stage2_baselines]


def removal_methods(spec: SceneSpec, baselines: list[str],
                    stage2_baselines: bool | list[str] = False) -> list[tuple[str, str, str]]:
    """``(label, variant, output)`` per scored method, in the removal table's order; ``output``
    is ``stage2`` (the variant's stage-two field rendered at the truth's cameras) or ``erased``
    (its erased frames), ``label`` the variant's row for it (``EraseVariant.label``, a key of
    metrics.json). Against the simulator's truth (the same cameras): stage two of the full method
    (``METHOD``), its erased frames, and the baselines' erased frames (and the stage-two
    fields of those ``stage2_baselines`` names, :func:`trained_baselines`). Against held-out
    object-free photos (other cameras): every method's stage-two field (the SPIn-NeRF protocol)."""
    if spec.truth_kind == "held_out":
        rows = [(METHOD, "stage2")] + [(b, "stage2") for b in baselines]
    else:
        rows = [(METHOD, "stage2"), (METHOD, "erased")] + [(b, "erased") for b in baselines]
        # the baselines whose stage-two fields are trained: score them too
        rows += [(b, "stage2") for b in trained_baselines(baselines, stage2_baselines)]
    return [(VARIANTS[v].label(output), v, output) for v, output in rows]


def edit_targets(spec: SceneSpec, removal_enabled: bool) -> tuple[list[str], bool]:
    """The names of the scene's edits and whether they are scored (a simulated scene: the
    simulator renders each edit's truth).

    Raises:
        InputError: edits that are not valid (:attr:`SceneSpec.edits`), or edits while the removal
            chain, whose stage-two field an edit starts from, is off.
    """
    edits = spec.edits
    if edits and not removal_enabled:
        raise InputError(f"scene {spec.name}: edits start from the removal chain's stage-two field "
                         "(removal: {enabled: true})")
    scored = bool(edits) and spec.truth_kind == "simulator"
    if scored and len(spec.removed_objects()) != 1:
        raise InputError(f"scene {spec.name}: the simulator's truth of an edit moves one object; the scene's masks "
                         f"hold {', '.join(spec.removed_objects())} (prompt one object, or set removal_truth: none)")
    return [e["name"] for e in edits], scored


def chain_targets(spec: SceneSpec, removal: dict, results: str = "results") -> list[str]:
    """The outputs of one scene's import, stage one and erasing chain, as the config asks for them
    (paths under ``results``): the import, stage one with its accumulation and the render sheet;
    with an object to remove (a prompt, or a simulated scene, whose masks are provided) its masks
    and geometry, and with ``removal.enabled`` the stage-two fields, the novel paths and their
    accumulation, scored where the scene has a truth.

    Raises:
        InputError: a scene whose truth to score against is not valid.
    """
    base = f"{results}/{spec.name}"
    out = [f"{base}/scene", f"{base}/stage1/render_metrics.json", f"{base}/accumulation/stage1.json"]
    if spec.removes:
        out += [f"{base}/masks_report.json", f"{base}/geometry_report.json"]
        if removal["enabled"]:
            variants = stage2_variants(removal)
            out += [f"{base}/stage2/{v}/render_metrics.json" for v in variants]
            if spec.truth_kind != "none":
                out.append(f"{base}/removal/metrics.json")
            out += [f"{base}/path/{which}.json" for which in ("with_object", "without_object")]
            out += [f"{base}/accumulation/{renders}.json"
                    for renders in [f"stage2.{v}" for v in variants] + ["path.with_object", "path.without_object"]]
    return out + [f"{base}/render_sheet.png"]


def scene_targets(spec: SceneSpec, removal: dict, results: str = "results") -> list[str]:
    """Every output the default job makes for one scene: :func:`chain_targets`, and the meshes,
    isolation, edits, boosting, COLMAP evaluation and preset curves the scene asks for.

    Raises:
        InputError: a scene option that is not valid (edits, the truth to score against).
    """
    base = f"{results}/{spec.name}"
    out = chain_targets(spec, removal, results)
    if spec.meshes:
        out.append(f"{base}/mesh")
    if spec.isolates:
        out.append(f"{base}/isolate")
    names, scored = edit_targets(spec, removal["enabled"])
    out += [f"{base}/edit/{name}" for name in names]
    if scored:
        out.append(f"{base}/edit/metrics.json")
    if spec.boosts:
        out += [f"{base}/boost"] + [f"{base}/accumulation/boost.{run}.json" for run in ("boosted", "control")]
    if spec.colmap_mode == "evaluate":
        out.append(f"{base}/colmap/accuracy.json")
    return out + [f"{base}/presets/{p}/curve.csv" for p in spec.presets]


def stage2_variants(removal: dict) -> list[str]:
    """Erase methods whose frames train a stage-two field: the full method (``METHOD``), and the
    baselines ``removal.stage2_baselines`` names (:func:`trained_baselines`)."""
    return [METHOD] + trained_baselines(removal["baselines"], removal["stage2_baselines"])


def scene_name(path: Path) -> str:
    stem = path.stem if path.is_file() else path.name
    return NAME_RE.sub("_", stem).strip("_") or "scene"


def merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def dataset_scenes(folder: Path) -> dict[str, Path]:
    if not folder.exists():
        raise InputError(f"{folder}: dataset folder does not exist")
    if not folder.is_dir():
        raise InputError(f"{folder}: a dataset must be a folder whose sub-folders are scenes")
    found: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if p.name.startswith(".") or not (p.is_dir() or p.suffix.lower() == ".zip"):
            continue
        name = scene_name(p)
        if name in found:
            raise InputError(f"{folder}: scenes {found[name].name} and {p.name} both map to the name {name!r}")
        found[name] = p
    if not found:
        raise InputError(f"{folder}: dataset folder has no scene sub-folders")
    return found


def discover(config: dict, base: Path | str = ".") -> dict[str, SceneSpec]:
    """Scenes of a validated config, keyed by name, in a stable order. ``base``: relative paths' root."""
    base = Path(base)
    results = config.get("results", "results")
    defaults = config.get("defaults") or {}
    entries = config.get("scenes") or {}
    sources: dict[str, Path] = {}
    for ds in config.get("datasets") or []:
        for name, p in dataset_scenes(base / ds).items():
            if name in sources:
                raise InputError(f"{base / ds}: scene {name!r} also comes from {sources[name].parent}")
            sources[name] = p
    scenes: dict[str, SceneSpec] = {}
    for name in sorted(set(sources) | set(entries)):
        opts = merge(defaults, entries.get(name) or {})
        if not opts.get("enabled", True):
            continue
        if NAME_RE.search(name):
            raise InputError(f"scene name {name!r}: use letters, digits, '_', '-', '.' only")
        if opts.get("simulate"):
            spec = base / opts["simulate"]
            if not spec.is_file():
                raise InputError(f"scene {name}: simulator spec {spec} does not exist")
            sim = load_spec(spec)  # schema errors name the spec file before any job starts
            if not sim["objects"] and opts.get("remove", True):
                raise InputError(f"scene {name}: simulator spec {spec} has no objects, nothing to remove: "
                                 "set remove: false (a field benchmark's object-free capture)")
            if "exposure" in (sim.get("effects") or {}):
                # the capture's exposure drifts: train per-image appearance codes unless told otherwise
                opts["field"] = {"appearance": True, **(opts.get("field") or {})}
            path = Path(results) / "sim" / name / "capture"
            scenes[name] = SceneSpec(name, path, "rgbd", opts, simulate=spec)
            continue
        if opts.get("path"):
            path = base / opts["path"]
        elif name in sources:
            path = sources[name]
        else:
            raise InputError(f"scene {name}: no path, no simulate, and no dataset folder holds a scene of that name")
        fmt = opts.get("format", "auto")
        scenes[name] = SceneSpec(name, path, detect_format(path) if fmt == "auto" else fmt, opts)
    if not scenes:
        raise InputError("the config names no scene: set datasets and/or scenes")
    return scenes
