"""The bad-input corpus: one table of broken captures, prompts, masks and configs across
the formats. Each case is a clear error (an :class:`~nerase.io.InputError`, or Snakemake's schema
error for a config) that names the file or the key at fault, and nothing already produced is lost:
a capture imported before it broke keeps its imported scene byte for byte. The prompt and config
cases run the workflow in a folder where the capture was imported before (with the import made to
rerun on a prompt change, the prompt cases fail)."""

from __future__ import annotations

import hashlib
import json
import re
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from capture_factory import K_matrix, cameras, write_llff, write_polycam, write_rgbd, write_transforms
from PIL import Image
from workflow_runner import snakemake

from nerase.discovery import merge
from nerase.importers import import_scene
from nerase.io import InputError

ROOT = Path(__file__).resolve().parents[1]
K = K_matrix()
LLFF_K = K_matrix(fx=60.0, fy=60.0, cx=64 / 2 - 0.5, cy=48 / 2 - 0.5)


def _tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _truncate(p: Path) -> None:
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 3])


def _pose(index: int, change) -> callable:
    def corrupt(src: Path) -> None:
        p = src / f"frame-{index:06d}.pose.txt"
        m = np.loadtxt(p)
        change(m)
        np.savetxt(p, m)
    return corrupt


def _transforms(change) -> callable:
    def corrupt(src: Path) -> None:
        meta = json.loads((src / "transforms.json").read_text())
        change(meta)
        (src / "transforms.json").write_text(json.dumps(meta))
    return corrupt


def _unsafe_zip(root: Path) -> Path:
    bad = root / "bad.zip"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("keyframes/cameras/1.json", "{}")
        zf.writestr("../../evil.txt", "x")
    return bad


WRITERS = {"rgbd": lambda r: write_rgbd(r, cameras(), K), "transforms": lambda r: write_transforms(r, cameras(), K),
           "llff": lambda r: write_llff(r, cameras(), LLFF_K), "polycam": lambda r: write_polycam(r, cameras(), K)}

#: (case, format, how the capture breaks, what the error must say: the file or frame at fault)
IMPORT_CASES = [
    ("truncated colour image", "rgbd", lambda s: _truncate(s / "frame-000003.color.png"),
     r"frame-000003\.color\.png: unreadable or corrupt"),
    ("zero-byte colour image", "rgbd", lambda s: (s / "frame-000002.color.png").write_bytes(b""),
     r"frame-000002\.color\.png: unreadable or corrupt"),
    ("missing pose", "rgbd", lambda s: (s / "frame-000002.pose.txt").unlink(), r"5 colour images but 4 poses.*frame-000002"),
    ("NaN pose", "rgbd", _pose(1, lambda m: m.__setitem__((0, 3), np.nan)), r"frame-000001\.pose\.txt.*NaN or inf"),
    ("scaled (non-rigid) pose", "rgbd", _pose(1, lambda m: m.__setitem__((slice(0, 3), 0), m[:3, 0] * 1.2)),
     r"frame-000001\.pose\.txt.*not rigid"),
    ("mirrored pose", "rgbd", _pose(4, lambda m: m.__setitem__((slice(0, 3), 0), -m[:3, 0])),
     r"frame-000004\.pose\.txt.*not rigid"),
    ("depth of another size", "rgbd", lambda s: cv2.imwrite(str(s / "frame-000004.depth.png"), np.zeros((30, 50), np.uint16)),
     r"frame-000004\.depth\.png: depth map size 50x30 does not match"),
    ("zero-byte depth", "rgbd", lambda s: (s / "frame-000001.depth.png").write_bytes(b""), r"frame-000001\.depth\.png"),
    ("missing images", "transforms", lambda s: (s / "images" / "0002.png").unlink(),
     r"referenced image\(s\) missing[\s\S]*0002\.png"),
    ("zero focal length", "transforms", _transforms(lambda m: m["frames"][2].__setitem__("fl_x", 0.0)),
     r"transforms\.json.*frame 2.*focal length must be positive"),
    ("NaN camera matrix", "transforms",
     _transforms(lambda m: m["frames"][1]["transform_matrix"][0].__setitem__(3, float("nan"))),
     r"transforms\.json.*NaN or inf"),
    ("transforms.json not JSON", "transforms", lambda s: (s / "transforms.json").write_text("{frames: ["),
     r"transforms\.json"),
    ("zero-byte image", "transforms", lambda s: (s / "images" / "0001.png").write_bytes(b""),
     r"0001\.png: unreadable or corrupt"),
    ("fewer poses than images", "llff", lambda s: np.save(s / "poses_bounds.npy", np.load(s / "poses_bounds.npy")[:4]),
     r"poses_bounds\.npy.*4 poses but 5 images"),
    ("corrupt camera file", "polycam", lambda s: (s / "keyframes" / "cameras" / sorted(
        p.name for p in (s / "keyframes" / "cameras").iterdir())[0]).write_text("{not json"),
     r"keyframes/cameras/.*\.json"),
]


@pytest.mark.parametrize("case, fmt, corrupt, message", IMPORT_CASES, ids=[c[0] for c in IMPORT_CASES])
def test_a_broken_capture_is_named_and_loses_nothing(tmp_path: Path, case, fmt, corrupt, message) -> None:
    src = WRITERS[fmt](tmp_path / "cap")
    out = tmp_path / "results" / "scene"
    import_scene(src, out, "cap", {})  # an earlier run's import of the good capture
    before = _tree(out)
    corrupt(src)
    with pytest.raises(InputError, match=message):
        import_scene(src, out, "cap", {})
    assert _tree(out) == before, case
    assert not [p for p in out.parent.iterdir() if p.name != "scene"], "no half-written folder is left"


def test_an_unsafe_zip_is_refused_before_anything_is_extracted(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"bad\.zip.*unsafe paths.*\.\./\.\./evil\.txt"):
        import_scene(_unsafe_zip(tmp_path), tmp_path / "out", "z", {})
    assert not (tmp_path / "out").exists() and not (tmp_path.parent / "evil.txt").exists()


@pytest.fixture(scope="module")
def imported(tmp_path_factory) -> tuple[Path, dict, dict]:
    """A workflow folder whose capture (RGB-D, 5 frames of 64x48) the workflow imported once: the
    folder, its config, and the imported scene's files with their hashes."""
    work = tmp_path_factory.mktemp("corpus")
    src = write_rgbd(work / "cap", cameras(), K)
    base = {"scenes": {"demo": {"enabled": False}, "cap": {"path": str(src)}}}
    snakemake(work, base, "results/cap/scene")
    return work, base, _tree(work / "results" / "cap" / "scene")


#: (case, prompt, the mask file it names (written under tmp), what the error must say)
PROMPT_CASES = [
    ("a click outside the image", {"frame": "frame-000000", "points": [[500, 10]]}, None,
     r"points\[0\] = \[500, 10\] is outside the image of frame frame-000000"),
    ("an unknown frame", {"frame": "frame-000099", "points": [[5, 5]]}, None, r"frame-000099"),
    ("a box outside the image", {"frame": "frame-000001", "box": [100, 100, 200, 200]}, None,
     r"box .* outside the image of frame frame-000001"),
    ("an empty mask file", {"frame": "frame-000000"}, np.zeros, r"mask of .*frame-000000.* is empty"),
    ("a full mask file", {"frame": "frame-000000"}, np.ones, r"mask of .*frame-000000.* covers 100%"),
    ("a mask file of another size", {"frame": "frame-000000"}, "small", r"first\.png"),
]


@pytest.mark.parametrize("case, prompt, mask, message", PROMPT_CASES, ids=[c[0] for c in PROMPT_CASES])
def test_a_bad_prompt_is_named_before_any_work(imported, case, prompt, mask, message) -> None:
    """Through the workflow: the mask step fails with the error in its log, writes no masks, and the
    capture's earlier import stays byte for byte (a prompt change does not rerun the import)."""
    work, base, before = imported
    if mask is not None:
        h, w = (10, 10) if mask == "small" else (48, 64)
        arr = np.zeros((h, w)) if mask == "small" else mask((h, w))
        Image.fromarray((arr * 255).astype(np.uint8)).save(work / "first.png")
        prompt = {**prompt, "mask": str(work / "first.png")}
    proc = snakemake(work, merge(base, {"scenes": {"cap": {"prompt": prompt}}}), "results/cap/masks", check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out[-2000:]
    log = work / "results" / "logs" / "object_masks" / "cap.log"
    said = log.read_text() if log.is_file() else out
    assert re.search(message, said), said[-3000:]
    assert not re.search(r"^(local)?rule import_scene:", out, re.M), out[-2000:]
    assert not (work / "results" / "cap" / "masks").exists()
    assert _tree(work / "results" / "cap" / "scene") == before


#: (case, config, what Snakemake's schema error must say: the value and the key at fault)
CONFIG_CASES = [
    ("a budget of the wrong type", {"field": {"max_time_s": "fast"}},
     r"'fast' is not of type 'number'[\s\S]*On instance\['field'\]\['max_time_s'\]"),
    ("an unknown top-level key", {"feild": {"preset": "fast"}}, r"Additional properties are not allowed \('feild' was unexpected\)"),
    ("an unknown scene option", {"scenes": {"demo": {"isolated": True}}},
     r"Additional properties are not allowed \('isolated' was unexpected\)"),
    ("an edit of an unknown kind", {"scenes": {"demo": {"edits": [{"name": "a", "kind": "teleport"}]}}},
     r"'teleport' is not one of"),
]


@pytest.mark.parametrize("case, config, message", CONFIG_CASES, ids=[c[0] for c in CONFIG_CASES])
def test_a_bad_config_is_an_error_at_start(imported, case, config, message) -> None:
    """Through the workflow, a real run (not a dry run) in a folder with an earlier import: the
    schema's error names the value and the key, no job starts, and the import stays byte for byte."""
    work, base, before = imported
    logs = sorted(p.name for p in (work / "results" / "logs").rglob("*.log"))
    proc = snakemake(work, merge(base, config), check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out[-2000:]
    assert re.search(message, out), out[-3000:]
    assert not re.search(r"^(local)?rule \w+:", out, re.M), out[-2000:]  # no job planned, let alone run
    assert sorted(p.name for p in (work / "results" / "logs").rglob("*.log")) == logs
    assert _tree(work / "results" / "cap" / "scene") == before
    yaml.safe_load((work / "test_config.yaml").read_text())  # the config itself was written whole


def _noisy_depth(scene_dir: Path) -> None:
    """Every depth map of an imported scene a random field: no flat support beside the object."""
    rng = np.random.default_rng(0)
    for p in sorted((scene_dir / "depth").glob("*.npy")):
        z = np.load(p)
        np.save(p, np.where(z > 0, rng.uniform(0.2, 3.0, z.shape), 0).astype(np.float32))


#: (case, how the imported scene breaks, what the geometry's error must say)
GEOMETRY_CASES = [
    ("a scene with no support plane", _noisy_depth,
     r"no support plane under the object from the sensor depth[\s\S]*plane fit:[\s\S]*three clicks[\s\S]*plane: none"),
]


@pytest.mark.parametrize("case, corrupt, message", GEOMETRY_CASES, ids=[c[0] for c in GEOMETRY_CASES])
def test_a_scene_the_geometry_cannot_use_is_named(tmp_path: Path, case, corrupt, message) -> None:
    from tiny_scene import red_box_spec, simulate_and_import

    from nerase.steps.geometry import removal_geometry

    scene = simulate_and_import(tmp_path, red_box_spec(frames=6, size=(64, 48)), "nosupport")
    masks = tmp_path / "masks"
    masks.mkdir()
    for i, f in enumerate(scene.frames):
        Image.fromarray(scene.mask(i).astype(np.uint8) * 255).save(masks / f"{f.name}.png")
    corrupt(scene.root)
    before = _tree(scene.root)
    with pytest.raises(InputError, match=message) as err:
        removal_geometry(scene.root, masks, tmp_path / "geometry")
    assert str(scene.root) in str(err.value), case
    assert not (tmp_path / "geometry").exists() and _tree(scene.root) == before


def test_a_full_disk_is_named_and_keeps_what_was_written(tmp_path: Path) -> None:
    """An output that does not fit on its disk: a DiskFullError naming it, the partial file gone,
    the earlier output of that name kept. On a real 64 KiB tmpfs where this machine lets the test
    mount one (root with CAP_SYS_ADMIN), else on a file whose writes fail with ENOSPC."""
    import errno
    import subprocess

    from nerase.io import DiskFullError, atomic_dir, atomic_file

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                             capture_output=True).returncode == 0
    try:
        (disk / "field.pt").write_bytes(b"earlier run")
        with pytest.raises(DiskFullError, match=r"field\.pt: no space left on its device"):
            with atomic_file(disk / "field.pt", "wb") as fh:
                if not mounted:
                    raise OSError(errno.ENOSPC, "No space left on device")
                fh.write(b"x" * 256 * 1024)
        assert (disk / "field.pt").read_bytes() == b"earlier run"
        assert sorted(p.name for p in disk.iterdir()) == ["field.pt"]
        with pytest.raises(DiskFullError, match=r"renders: no space left on its device"):
            with atomic_dir(disk / "renders") as out:
                if not mounted:
                    raise OSError(errno.ENOSPC, "No space left on device")
                (out / "a.png").write_bytes(b"x" * 256 * 1024)
        assert sorted(p.name for p in disk.iterdir()) == ["field.pt"]
        # a writer that wraps the OSError (torch.save raises a RuntimeError while handling it)
        with pytest.raises(DiskFullError, match=r"ckpt\.pt: no space left"):
            with atomic_file(disk / "ckpt.pt", "wb"):
                try:
                    raise OSError(errno.ENOSPC, "No space left on device")
                except OSError:
                    raise RuntimeError("unexpected pos 3392 vs 3286") from None
        assert sorted(p.name for p in disk.iterdir()) == ["field.pt"]
    finally:
        if mounted:
            subprocess.run(["umount", str(disk)], check=False)
