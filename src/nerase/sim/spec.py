"""Scene specs: read a YAML spec, validate it against ``config/schemas/sim.schema.yaml``, fill defaults."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from nerase.io import InputError, validate_with_defaults

#: The JSON schema (draft-07, YAML) of a scene spec.
SCHEMA_PATH = Path(__file__).resolve().parents[3] / "config" / "schemas" / "sim.schema.yaml"


def load_schema() -> dict:
    """Return the simulator spec schema as a dict."""
    with open(SCHEMA_PATH) as fh:
        return yaml.safe_load(fh)


def validate_spec(spec: Any, source: str | os.PathLike = "<spec>", base_dir: str | os.PathLike | None = None) -> dict:
    """Validate ``spec`` (a parsed YAML mapping) and return a deep copy with every default filled in.

    ``source`` names the spec in error messages; relative ``mesh_path`` values are resolved against
    ``base_dir`` (default: the current directory). Raises :class:`InputError` on any problem.
    """
    if not isinstance(spec, dict):
        raise InputError(f"{source}: a scene spec must be a YAML mapping, got {type(spec).__name__}")
    spec = validate_with_defaults(spec, load_schema(), f"{source}: invalid scene spec")
    names = [o["name"] for o in spec["objects"]]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"{source}: object names must be unique, repeated: {', '.join(dup)}")
    if not names and spec["path"]["look_at"] is None:
        raise InputError(f"{source}: a scene without objects needs path.look_at (the cameras aim at the "
                         "objects' centre by default)")
    free = spec.get("free_sweep") or {}
    unknown = sorted(set(free.get("path", {})) - set(load_schema()["properties"]["path"]["properties"]))
    if unknown:
        raise InputError(f"{source}: free_sweep.path: unknown path field(s) {', '.join(unknown)}")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    for obj in spec["objects"]:
        if obj["shape"] == "mesh":
            mesh = Path(obj["mesh_path"])
            if not mesh.is_absolute():
                mesh = base / mesh
            if not mesh.is_file():
                raise InputError(f"{source}: object {obj['name']!r}: mesh file not found: {mesh}")
            obj["mesh_path"] = str(mesh.resolve())
    return spec


def load_spec(path: str | os.PathLike) -> dict:
    """Read the YAML scene spec at ``path``; return it validated with defaults filled in."""
    path = Path(path)
    try:
        with open(path) as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({exc})") from None
    return validate_spec(data, source=path, base_dir=path.parent)
