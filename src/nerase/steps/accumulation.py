"""Step ``accumulation``: the accumulation (opacity) maps of one render set, measured.

A render set is a folder of ``acc/NAME.png`` opacity maps (0-255) that a render step wrote:
stage one's and stage two's renders of the capture's views, a novel path's frames. Each view gets
a row in a CSV (``view``, ``split``, ``ratio``: the share of pixels with opacity at least
``threshold``, ``mean``: the mean opacity, ``threshold``), and the set a summary JSON (per split
and over all views: count, mean / min / max ratio, mean opacity), so that NeRF This!'s
accumulation ratio (:mod:`nerase.boost.masks`) is on record for every field the pipeline makes.
The splits come from the render step's ``render_metrics.json`` when the set has one (views
without one are the set's own kind: a path's frames ``path``, boosting's walked views ``walked``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from PIL import Image

from nerase.boost.masks import accumulation_stats
from nerase.io import InputError, atomic_file, read_json, write_json


def render_set(name: str) -> tuple[str, str]:
    """A render set's name (``stage1``, ``stage2.VARIANT``, ``path.WHICH``, ``boost.RUN``) to where
    its ``acc/`` lies in its render folder and the split of views without a ``render_metrics.json``."""
    kind, _, sub = name.partition(".")
    if kind == "boost":
        return f"renders/{sub}", "walked"
    return "", "path"


def _splits(metrics_json: str | Path | None) -> dict[str, str]:
    if metrics_json is None or not Path(metrics_json).is_file():
        return {}
    return {v["name"]: v["split"] for v in read_json(metrics_json).get("views", []) if "name" in v and "split" in v}


def accumulation_table(acc_dir: str | Path, out_csv: str | Path, out_json: str | Path, threshold: float = 0.5,
                       metrics_json: str | Path | None = None, label: str = "", default_split: str = "path") -> dict:
    """Measure every ``acc_dir/*.png``; write the per-view CSV and the summary JSON; return the summary."""
    acc_dir = Path(acc_dir)
    paths = sorted(acc_dir.glob("*.png"))
    if not paths:
        raise InputError(f"{acc_dir}: no accumulation maps (*.png) to measure (a render folder made before its "
                         "render step wrote acc/? rerun that step, e.g. snakemake --forcerun render_path)")
    splits = _splits(metrics_json)
    rows = []
    for p in paths:
        a = np.asarray(Image.open(p))
        if a.ndim != 2 or a.dtype != np.uint8:
            raise InputError(f"{p}: an accumulation map must be a single-channel 8-bit image, got shape {a.shape}, "
                             f"{a.dtype}")
        s = accumulation_stats(a.astype(np.float64) / 255.0, threshold)
        rows.append({"view": p.stem, "split": splits.get(p.stem, default_split), "ratio": s["ratio"], "mean": s["mean"],
                     "threshold": threshold})
    with atomic_file(out_csv) as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    groups = {"all": rows, **{sp: [r for r in rows if r["split"] == sp] for sp in sorted({r["split"] for r in rows})}}
    summary = {"renders": label or str(acc_dir.parent), "threshold": threshold,
               "definition": f"ratio: share of pixels with opacity >= {threshold}; mean: mean opacity",
               "splits": {k: _summarise(v) for k, v in groups.items()}}
    write_json(out_json, summary)
    return summary


def _summarise(rows: list[dict]) -> dict:
    r = np.array([x["ratio"] for x in rows])
    m = np.array([x["mean"] for x in rows])
    return {"views": len(rows), "ratio_mean": float(r.mean()), "ratio_min": float(r.min()),
            "ratio_max": float(r.max()), "mean_opacity": float(m.mean())}
