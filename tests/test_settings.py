"""One home for every setting: each config dataclass's fields against the schema that validates
the config section it is built from. Every field has a schema entry (or a named reason it has
none), every schema entry is a field (or a named reason), and every default the schema states is
the dataclass's. ``field.schema.yaml`` states no defaults: it is validated with defaults filled at
three levels (the config's field section, stage two's, a scene's), so a default there would fill
every level and override the presets and a scene's options over the config's."""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import pytest
import yaml

from nerase.boost.loop import BoostConfig
from nerase.boost.masks import MaskConfig
from nerase.boost.walk import WalkConfig
from nerase.edit.isolate import IsolateConfig
from nerase.edit.mesh import MeshConfig
from nerase.edit.place import EditConfig
from nerase.field.config import TrainConfig

SCHEMAS = Path(__file__).resolve().parents[1] / "config" / "schemas"

#: fields with no schema entry, each with its reason
NOT_IN_SCHEMA = {
    TrainConfig: {
        "seed": "the config's top-level seed (one seed for the simulator, SfM and training)",
        "device": "the config's top-level device",
        "threads": "the rule's threads",
    },
}
#: schema entries that are no field, each with its reason
NOT_A_FIELD = {
    TrainConfig: {"preset": "names the preset the fields start from (nerase.field.config.PRESETS)"},
    BoostConfig: {"model": "the ONNX model's path, loaded once by the step and passed beside the config"},
}
#: each dataclass and the schema properties of the section it is built from
SECTIONS = {
    TrainConfig: ("field.schema.yaml",),
    BoostConfig: ("config.schema.yaml", "boost"),
    WalkConfig: ("config.schema.yaml", "boost", "walk"),
    MaskConfig: ("config.schema.yaml", "boost", "mask"),
    MeshConfig: ("config.schema.yaml", "mesh"),
    EditConfig: ("config.schema.yaml", "edit"),
    IsolateConfig: ("config.schema.yaml", "isolate"),
}


def properties(file: str, *section: str) -> dict:
    node = yaml.safe_load((SCHEMAS / file).read_text())
    for key in section:
        node = node["properties"][key]
    return node["properties"]


def default_of(f: dc.Field):
    if f.default is not dc.MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not dc.MISSING else dc.MISSING


def mismatches(cls, props: dict) -> list[str]:
    """What keeps ``cls`` and ``props`` from being one home: every finding as a sentence."""
    out = []
    names = {f.name for f in dc.fields(cls)}
    skip_fields, skip_props = NOT_IN_SCHEMA.get(cls, {}), NOT_A_FIELD.get(cls, {})
    out += [f"{cls.__name__}.{n} has no schema entry" for n in sorted(names - set(props) - set(skip_fields))]
    out += [f"the schema's {n!r} is no field of {cls.__name__}" for n in sorted(set(props) - names - set(skip_props))]
    out += [f"{cls.__name__}.{n} is named as having no schema entry but has one" for n in sorted(set(skip_fields) & set(props))]
    out += [f"{n!r} is named as no field of {cls.__name__} but is one" for n in sorted(set(skip_props) & names)]
    for f in dc.fields(cls):
        d = default_of(f)
        if f.name in props and "default" in props[f.name] and not dc.is_dataclass(d):
            if props[f.name]["default"] != d:
                out.append(f"{cls.__name__}.{f.name}: the schema's default {props[f.name]['default']!r}, the "
                           f"dataclass's {d!r}")
    return out


@pytest.mark.parametrize("cls", list(SECTIONS), ids=lambda c: c.__name__)
def test_every_setting_has_one_home(cls):
    assert mismatches(cls, properties(*SECTIONS[cls])) == []


def test_the_field_schema_states_no_defaults():
    def defaults(node, where="field.schema.yaml"):
        if isinstance(node, dict):
            return ([where] if "default" in node else []) + [
                x for k, v in node.items() for x in defaults(v, f"{where}.{k}")]
        return [x for i, v in enumerate(node) for x in defaults(v, f"{where}[{i}]")] if isinstance(node, list) else []
    assert defaults(yaml.safe_load((SCHEMAS / "field.schema.yaml").read_text())) == []


def test_the_agreement_check_sees_a_default_that_differs_and_a_field_without_an_entry():
    """The check itself: a schema whose default differs, and a dataclass field with no entry."""
    props = properties("config.schema.yaml", "mesh")
    changed = {**props, "opacity": {**props["opacity"], "default": 0.2}}
    assert mismatches(MeshConfig, changed) == ["MeshConfig.opacity: the schema's default 0.2, the dataclass's 0.1"]
    fewer = {k: v for k, v in props.items() if k != "box"}
    assert mismatches(MeshConfig, fewer) == ["MeshConfig.box has no schema entry"]
