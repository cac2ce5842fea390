"""RGB-D frame folders (LabelFusion, 7-Scenes, 3DMatch style, and the nerase simulator).

Per frame ``PREFIX.color.(png|jpg)``, ``PREFIX.depth.png`` (uint16), ``PREFIX.pose.txt`` (4x4
camera-to-world, OpenCV camera axes), optional ``PREFIX.mask.png`` (object mask) and
``PREFIX.segm.png`` (label ids). Intrinsics: ``intrinsics.json`` (fx, fy, cx, cy, width, height,
optional OpenCV k1 k2 p1 p2 k3, depth_scale, depth_shift) or a 3x3 matrix in
``camera-intrinsics*.txt`` / ``intrinsics.txt``. Depth in metres is
``(value >> depth_shift) * depth_scale``; config ``depth.scale``/``depth.shift`` override the
file, the default is millimetres. A folder whose frames lie in several sub-folders (sequences)
needs the ``sequence`` option to pick one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.importers.checks import check_intrinsics, check_pose
from nerase.importers.common import intrinsics_matrix
from nerase.io import InputError, natural_key
from nerase.scene import RawFrame, RawScene


def has_frames(folder: Path) -> bool:
    return folder.is_dir() and any(folder.glob("*.pose.txt"))


def sequences(folder: Path) -> list[Path]:
    """Sub-folders holding RGB-D frames, when ``folder`` itself holds none."""
    return sorted(p for p in folder.iterdir() if p.is_dir() and has_frames(p))


def _intrinsics(folder: Path) -> dict:
    js = folder / "intrinsics.json"
    if js.is_file():
        try:
            data = json.loads(js.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{js}: not valid JSON ({exc})") from None
        lacking = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
        if lacking:
            raise InputError(f"{js}: missing fields {', '.join(lacking)}")
        data["source"] = js
        return data
    txts = sorted(folder.glob("camera-intrinsics*.txt")) + sorted(folder.glob("intrinsics.txt"))
    if not txts:
        raise InputError(f"{folder}: no intrinsics.json, camera-intrinsics*.txt or intrinsics.txt")
    txt = next((t for t in txts if "color" in t.name), txts[0])
    try:
        K = np.loadtxt(txt, dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"{txt}: cannot parse a 3x3 matrix ({exc})") from None
    if K.shape != (3, 3):
        raise InputError(f"{txt}: expected a 3x3 intrinsics matrix, got shape {K.shape}")
    return {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "source": txt}


def read_rgbd(folder: Path, options: dict) -> RawScene:
    if not has_frames(folder):
        seqs = sequences(folder)
        seq = options.get("sequence")
        if seq:
            folder = folder / seq
            if not has_frames(folder):
                raise InputError(f"{folder}: sequence {seq!r} holds no RGB-D frames (*.pose.txt)")
        elif len(seqs) == 1:
            folder = seqs[0]
        elif seqs:
            names = ", ".join(p.name for p in seqs)
            raise InputError(f"{folder}: several RGB-D sequences ({names}); choose one with the scene option 'sequence'")
        else:
            raise InputError(f"{folder}: no RGB-D frames (*.pose.txt)")
    intr = _intrinsics(folder)
    depth_cfg = options.get("depth", {}) or {}
    scale = float(depth_cfg.get("scale", intr.get("depth_scale", 1e-3)))
    shift = int(depth_cfg.get("shift", intr.get("depth_shift", 0)))
    dist = np.array([float(intr.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3")])

    poses = {p.name[: -len(".pose.txt")]: p for p in folder.glob("*.pose.txt")}
    colors = {}
    for ext in (".png", ".jpg", ".jpeg"):
        for p in folder.glob(f"*.color{ext}"):
            colors[p.name[: -len(f".color{ext}")]] = p
    no_pose = sorted(set(colors) - set(poses), key=natural_key)
    no_image = sorted(set(poses) - set(colors), key=natural_key)
    if no_pose:
        raise InputError(
            f"{folder}: {len(colors)} colour images but {len(poses)} poses; images without a pose: {', '.join(no_pose)}"
        )
    missing = [str(folder / f"{n}.color.png") for n in no_image]
    frames = []
    for name in sorted(colors, key=natural_key):
        pose_file = poses[name]
        try:
            c2w = np.loadtxt(pose_file, dtype=np.float64)
        except ValueError as exc:
            raise InputError(f"{pose_file}: cannot parse a 4x4 pose ({exc})") from None
        c2w = check_pose(c2w, str(pose_file))
        w = int(intr.get("width", 0)) or None
        h = int(intr.get("height", 0)) or None
        if w is None or h is None:
            with Image.open(colors[name]) as im:
                w, h = im.size
        check_intrinsics(intr["fx"], intr["fy"], intr["cx"], intr["cy"], w, h, str(intr["source"]))
        depth = folder / f"{name}.depth.png"
        mask = folder / f"{name}.mask.png"
        segm = folder / f"{name}.segm.png"
        frames.append(
            RawFrame(
                name=name,
                image=colors[name],
                width=w,
                height=h,
                K=intrinsics_matrix(intr["fx"], intr["fy"], intr["cx"], intr["cy"]),
                c2w=c2w,
                dist=dist if np.any(dist != 0) else None,
                depth=depth if depth.is_file() else None,
                depth_scale=scale,
                depth_shift=shift,
                mask=mask if mask.is_file() else None,
                segm=segm if segm.is_file() else None,
            )
        )
    return RawScene(format="rgbd", source=folder, frames=frames, missing=missing)
