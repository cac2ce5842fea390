"""Pictures of the fill: the same frames side by side, cropped to where the object was.

    .venv/bin/python benchmarks/fill_sheet.py results_ff/ff_bench_rgb \\
        "telea=results_ff/ff_bench_rgb/erased/method/images" "per frame (e)=results_ff/ff_bench_rgb/erased/rest_per_frame/images" \\
        --frames 3 --out docs/removal/ff_bench_rgb_fill.jpg

Per row one frame (``--frames`` training frames spread over the capture, or ``--views`` named
ones, e.g. held-out views for stage two's renders); per column the truth (the simulator's
object-free view the run's scores used, as ``RESULTS/SCENE/removal/metrics.json`` records it in
``truth_images``) and each ``LABEL=FOLDER`` (images named
``FRAME.png``), cropped to the truth mask's box grown by half its size (``--no-crop``: whole
frames), the mask's outline drawn in every tile. Writes a JPEG (or PNG by its suffix).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.io import atomic_file  # noqa: E402
from nerase.morphology import dilate  # noqa: E402
from nerase.scene import Scene  # noqa: E402

LABEL_H = 14


def scored_truth(scene_dir: Path) -> tuple[Path, list[str]]:
    """The object-free views the run's scores used and the objects they removed, as the run's
    ``removal/metrics.json`` records them (``truth_images``, ``removed``)."""
    p = scene_dir / "removal" / "metrics.json"
    if not p.is_file():
        raise SystemExit(f"{p}: missing; the pictures show the truth the scores used, so score the run first")
    record = json.loads(p.read_text())
    if "truth_images" not in record:
        raise SystemExit(f"{p}: records no truth_images (scored before they were recorded); score it again: "
                         f"snakemake {p} --forcerun removal_metrics ...")
    return Path(record["truth_images"]), list(record["removed"])


def truth_mask(gt: Path, name: str, removed: list[str] | None = None) -> np.ndarray | None:
    """The removed objects' true mask of frame ``name`` (every removed object's, united; every
    object's when ``removed`` is None)."""
    out = None
    for obj in sorted((gt / "masks").iterdir()) if (gt / "masks").is_dir() else []:
        if removed is not None and obj.name not in removed:
            continue
        p = obj / f"{name}.png"
        if p.is_file():
            m = np.asarray(Image.open(p).convert("L")) > 127
            out = m if out is None else out | m
    return out


def crop_box(mask: np.ndarray | None, shape: tuple[int, int], grow: float = 0.5) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) of ``mask``'s box grown by ``grow`` of its size, in the image."""
    h, w = shape
    if mask is None or not mask.any():
        return 0, 0, w, h
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    t, b, left, r = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    dy, dx = int(grow * (b - t)) + 2, int(grow * (r - left)) + 2
    return max(left - dx, 0), max(t - dy, 0), min(r + dx, w), min(b + dy, h)


def sheet(scene: Scene, gt: Path, names: list[str], columns: list[tuple[str, Path]], crop: bool, scale: int,
          truth: Path, removed: list[str] | None = None) -> Image.Image:
    tiles = []
    for name in names:
        mask = truth_mask(gt, name, removed)
        fr = scene.frames[scene.names.index(name)]
        box = crop_box(mask, (fr.height, fr.width)) if crop else (0, 0, fr.width, fr.height)
        row = []
        for title, folder in [("truth", truth), *columns]:
            p = folder / f"{name}.png"
            img = np.asarray(Image.open(p).convert("RGB")) if p.is_file() else np.zeros((fr.height, fr.width, 3), np.uint8)
            if mask is not None:
                edge = dilate(mask, 1) & ~mask
                img = img.copy()
                img[edge] = (255, 0, 255)
            tile = Image.fromarray(img).crop(box)
            tile = tile.resize((tile.width * scale, tile.height * scale), Image.NEAREST)
            row.append((f"{name} {title}" if title == "truth" else title, tile))
        tiles.append(row)
    tw = max(t.width for row in tiles for _, t in row)
    th = max(t.height for row in tiles for _, t in row)
    out = Image.new("RGB", (tw * len(tiles[0]), (th + LABEL_H) * len(tiles)), (0, 0, 0))
    draw = ImageDraw.Draw(out)
    for r, row in enumerate(tiles):
        for c, (label, tile) in enumerate(row):
            out.paste(tile, (c * tw, r * (th + LABEL_H)))
            draw.text((c * tw + 2, r * (th + LABEL_H) + th + 1), label, fill=(255, 255, 255))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", type=Path, help="RESULTS/SCENE (its scene/ and RESULTS/sim/SCENE/gt are read)")
    ap.add_argument("columns", nargs="+", help="LABEL=FOLDER of FRAME.png images")
    ap.add_argument("--frames", type=int, default=3, help="training frames spread over the capture")
    ap.add_argument("--views", nargs="*", help="these frames instead (e.g. held-out views)")
    ap.add_argument("--no-crop", action="store_true")
    ap.add_argument("--scale", type=int, default=2, help="tiles enlarged this many times (nearest)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    scene = Scene(args.scene / "scene")
    gt = args.scene.parent / "sim" / args.scene.name / "gt"
    if not gt.is_dir():
        raise SystemExit(f"{gt}: no simulator truth for {args.scene}")
    columns = []
    for c in args.columns:
        label, _, folder = c.partition("=")
        if not folder:
            raise SystemExit(f"{c!r}: a column is LABEL=FOLDER")
        columns.append((label, Path(folder)))
    if args.views:
        names = args.views
    else:
        train = [f.name for f in scene.frames if f.split == "train"]
        names = [train[int(round(k * (len(train) - 1) / max(args.frames - 1, 1)))] for k in range(args.frames)]
    truth, removed = scored_truth(args.scene)
    img = sheet(scene, gt, names, columns, not args.no_crop, args.scale, truth, removed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(args.out, "wb") as fh:
        img.save(fh, format="JPEG" if args.out.suffix.lower() in (".jpg", ".jpeg") else "PNG", quality=90)
    print(f"wrote {args.out} ({img.width}x{img.height}): {', '.join(names)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
