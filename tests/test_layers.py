"""The package's import graph: no cycle, no upward or sideways import, no Snakemake.

Every ``import`` of ``src/nerase`` is read from the source (function-level imports included), so a
lazy import cannot hide a cycle. Packages sit on floors (``LAYERS``, ground floor first); a module
may import its own package's modules and anything on a LOWER floor, nothing on its own floor or
above. Run alone: ``.venv/bin/python -m pytest -q tests/test_layers.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Floors of the package, ground floor first (top-level modules and sub-packages of ``nerase``).
LAYERS: list[tuple[str, ...]] = [
    ("io",),  # errors, atomic files, JSON, logging
    ("camera", "morphology", "align", "metrics", "onnxrt", "video", "publish"),  # camera math, mask morphology, pose alignment, image metrics, ONNX, H.264 video, published result records
    ("placement",),  # edits of an object as rigid placements (the pipeline's and the simulator's truth)
    ("rays", "scene"),  # rays against boxes; the normalized scene on disk
    ("colmap", "sim"),  # structure from motion; the simulator
    ("importers",),  # every capture format into the normalized scene
    ("depth",),  # multi-view depth estimation (plane sweep) for captures without depth
    ("field",),  # the radiance field: kernels, training, rendering
    ("geometry",),  # occupancy, plane, box, never-seen area
    ("masks",),  # object masks from a prompt
    ("inpaint",),  # 2D inpainting, reprojection from other photos, the NSA carry
    ("boost",),  # NeRF This!: accumulation ratios, camera walking, low-accumulation masks
    ("edit",),  # scene editing (seed 001): meshes from the field, object isolation, edits
    ("steps",),  # one module per pipeline step: read files, call the floors below, write files
    ("discovery",),  # the workflow config into scenes and their decisions
    ("app",),  # the local web app: the config's scenes, prompts, runs of the workflow, its outputs
]
FLOOR = {pkg: i for i, floor in enumerate(LAYERS) for pkg in floor}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """``nerase`` modules (or names of modules) a source file imports, anywhere in it."""
    mod = module_name(path)
    package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] in ("nerase", "snakemake")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] in ("nerase", "snakemake"):
                # "from nerase.x import y" may import the module nerase.x.y
                out.add(target)
                out |= {f"{target}.{a.name}" for a in node.names}
    return out


def graph() -> dict[str, set[str]]:
    files = sorted((SRC / "nerase").rglob("*.py"))
    modules = {module_name(p): p for p in files}
    edges = {}
    for name, path in modules.items():
        edges[name] = {t for t in imports_of(path) if t in modules and t != name} | {
            t for t in imports_of(path) if t.startswith("snakemake")
        }
    return edges


def top(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_package_has_a_floor() -> None:
    missing = sorted({top(m) for m in graph()} - set(FLOOR) - {""})
    assert not missing, f"packages without a floor in LAYERS: {missing}"


def test_no_upward_or_sideways_import() -> None:
    bad = []
    for mod, deps in graph().items():
        if not top(mod):
            continue
        for dep in deps:
            if dep.startswith("snakemake"):
                bad.append(f"{mod} imports {dep} (the package never imports Snakemake)")
            elif top(dep) in FLOOR and top(mod) in FLOOR and top(dep) != top(mod) and FLOOR[top(dep)] >= FLOOR[top(mod)]:
                where = "sideways" if FLOOR[top(dep)] == FLOOR[top(mod)] else "upward"
                bad.append(f"{mod} imports {dep} ({where})")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_cycle() -> None:
    edges = graph()
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(edges.get(m, ())):
            if d.startswith("snakemake"):
                continue
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d] if d in stack else [m, d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


@pytest.mark.parametrize(
    "source, imported",
    [
        ("from nerase.camera import project_points\n", {"nerase.camera", "nerase.camera.project_points"}),
        ("from . import plane\n", {"nerase.geometry", "nerase.geometry.plane"}),
        ("def f():\n    import nerase.field.grid\n", {"nerase.field.grid"}),
    ],
)
def test_imports_are_read_everywhere(tmp_path: Path, source: str, imported: set[str], monkeypatch) -> None:
    """The walker sees relative and function-level imports (so the checks above can fail)."""
    pkg = tmp_path / "nerase" / "geometry"
    pkg.mkdir(parents=True)
    f = pkg / "box.py"
    f.write_text(source)
    monkeypatch.setattr(__import__(__name__), "SRC", tmp_path)
    assert imports_of(f) == imported
