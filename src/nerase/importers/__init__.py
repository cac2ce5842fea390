"""Capture importers: detect a folder's format and import it into the normalized scene.

Formats, in detection order: ``transforms`` (nerfstudio / instant-ngp / Blender), ``llff``,
``colmap`` (sparse model), ``polycam`` (raw export folder or .zip), ``rgbd`` (frame folders) and
``images`` (plain photos without poses, posed by the COLMAP fallback).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from nerase.importers import colmap_model, llff, polycam, rgbd, transforms
from nerase.importers.writer import write_scene
from nerase.io import InputError, list_images

FORMATS = ("transforms", "llff", "colmap", "polycam", "rgbd", "images")


def image_folder(folder: Path) -> Path:
    """Where the photos of a plain-images scene are: ``images/`` when present, else the folder."""
    return folder / "images" if list_images(folder / "images") else folder


def detect_format(path: str | Path) -> str:
    """Name the capture format of ``path`` from its files alone (cheap: used at workflow parse time)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: scene folder does not exist")
    if path.is_file():
        if path.suffix.lower() == ".zip":
            return "polycam"
        raise InputError(f"{path}: a scene must be a folder or a Polycam .zip")
    if not any(path.iterdir()):
        raise InputError(f"{path}: scene folder is empty")
    if transforms.transforms_files(path):
        return "transforms"
    if (path / "poses_bounds.npy").is_file():
        return "llff"
    if colmap_model.find_model_dir(path) is not None:
        return "colmap"
    if (path / "keyframes").is_dir() or any((p / "keyframes").is_dir() for p in path.iterdir() if p.is_dir()):
        return "polycam"
    if rgbd.has_frames(path) or rgbd.sequences(path):
        return "rgbd"
    if list_images(image_folder(path)):
        return "images"
    raise InputError(
        f"{path}: capture format not recognised (expected transforms.json, poses_bounds.npy, a COLMAP "
        "model, a Polycam keyframes/ export, RGB-D frames *.color/*.depth/*.pose.txt, or images)"
    )


def read_raw(path: Path, fmt: str, options: dict, colmap_dir: Path | None = None, scratch: Path | None = None):
    """Read a capture's metadata (no pixel work). ``colmap_dir``: the fallback's model, if used."""
    if colmap_dir is not None:
        src = sfm_image_dir(path, fmt, options)
        raw = colmap_model.read_colmap(path, options, model_dir=colmap_dir, image_dir=src)
        down = int(round(float(options.get("downscale", 1))))
        if fmt == "llff" and down > 1 and src.name == f"images_{down}":  # as the LLFF reader: already that small
            raw = dataclasses.replace(raw, downscale_done=float(down))
        return raw
    if fmt == "transforms":
        return transforms.read_transforms(path, options)
    if fmt == "llff":
        return llff.read_llff(path, options)
    if fmt == "colmap":
        return colmap_model.read_colmap(path, options)
    if fmt == "rgbd":
        return rgbd.read_rgbd(path, options)
    if fmt == "images":
        raise InputError(f"{path}: plain images have no poses; the COLMAP fallback must run first")
    raise InputError(f"{path}: unknown format {fmt!r}; known: {', '.join(FORMATS)}")


def sfm_image_dir(path: Path, fmt: str, options: dict | None = None) -> Path:
    """The folder of photos the COLMAP fallback poses for a scene of format ``fmt``: the one the
    import reads (the scene's ``image_folder`` option where set; an LLFF capture's ``images_N``
    for ``downscale: N``), so the model's image names are the import's."""
    options = options or {}
    if options.get("image_folder"):
        folder = path / options["image_folder"]
        if not list_images(folder):
            raise InputError(f"{folder}: image_folder holds no photos")
        return folder
    if fmt == "transforms":
        return transforms_image_dir(path)
    if fmt == "llff":
        return llff.image_dir(path, options)
    return image_folder(path)


def transforms_image_dir(path: Path) -> Path:
    """The folder holding a transforms.json scene's photos (for running COLMAP on them alone)."""
    raw = transforms.read_transforms(path, {})
    parents = {f.image.parent for f in raw.frames}
    if len(parents) != 1:
        raise InputError(f"{path}: the COLMAP fallback needs all images in one folder, found {len(parents)}")
    return parents.pop()


def import_scene(
    path: str | Path,
    out_dir: str | Path,
    scene_name: str,
    options: dict | None = None,
    colmap_dir: str | Path | None = None,
) -> dict:
    """Import the capture at ``path`` into ``out_dir`` (written whole or not at all)."""
    options = dict(options or {})
    path, out_dir = Path(path), Path(out_dir)
    fmt = options.get("format") or "auto"
    fmt = detect_format(path) if fmt == "auto" else fmt
    colmap_dir = Path(colmap_dir) if colmap_dir else None
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "polycam":
        with polycam.opened_capture(path, scratch=out_dir.parent) as root:
            return write_scene(polycam.read_polycam(root, options), out_dir, scene_name, options)
    raw = read_raw(path, fmt, options, colmap_dir=colmap_dir)
    return write_scene(raw, out_dir, scene_name, options)
