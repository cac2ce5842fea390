"""Step ``summary``: every run's cost and every metric of a results folder, gathered into tidy tables,
plots and a provenance record.

Tables (CSV, one observation per row):

* ``benchmarks.csv``: Snakemake's own benchmark TSV of every job (``benchmarks/RULE/NAME.tsv``):
  scene, rule, variant (the rest of the job's name: a stage-two variant, a render set, an edit),
  preset (the field preset of the training jobs), seconds, max RSS (MB), mean load, CPU seconds;
* ``curves.csv``: every training's accuracy-versus-time log (stage one, each stage two, each preset
  run): scene, run, preset, step, training seconds, held-out PSNR / SSIM;
* ``metrics.csv``: every metrics JSON the pipeline wrote, its numeric leaves flattened: scene,
  source (which file), item (a method, an edit, a split), metric (the key path), value.

Plots (PNG): held-out PSNR against training minutes per scene and run (``accuracy_time.png``), the
removal table's masked PSNR against the stage-one + stage-two training budget
(``removal_budget.png``), time and memory per rule (``time_memory.png``).

``provenance.json``: the package versions, the Python, the machine (cores, memory, GPU), the git
commit (and whether the tree had changes), the seed and the whole config.
"""

from __future__ import annotations

import csv
import json
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from nerase.io import atomic_file, read_benchmark, read_json, write_json
from nerase.publish import code_state, machine
from nerase.steps.variants import VARIANTS

BENCH_COLUMNS = {"s": "seconds", "max_rss": "max_rss_mb", "mean_load": "mean_load", "cpu_time": "cpu_s"}
PACKAGES = ("nerase", "numpy", "torch", "numba", "opencv-contrib-python-headless", "scipy", "scikit-image",
            "open3d", "pycolmap", "onnxruntime", "snakemake", "pandas", "matplotlib")


def split_job_name(name: str, scenes: list[str]) -> tuple[str, str]:
    """A benchmark file's stem (``SCENE`` or ``SCENE.VARIANT``) to ``(scene, variant)``: the longest
    configured scene name that the stem starts with (a scene name may itself hold dots); a stem of
    no configured scene is ``("", stem)``."""
    for s in sorted(scenes, key=len, reverse=True):
        if name == s:
            return s, ""
        if name.startswith(s + "."):
            return s, name[len(s) + 1:]
    return "", name  # not a configured scene's job (the summary's own, a scene no longer configured)


def _train_report(results: Path, scene: str, rule: str, variant: str) -> Path | None:
    if rule == "train_stage1":
        return results / scene / "stage1" / "train_report.json"
    if rule == "train_stage2":
        return results / scene / "stage2" / variant / "train_report.json"
    if rule == "train_preset":
        return results / scene / "presets" / variant / "train_report.json"
    return None


def _preset(report: Path | None) -> str:
    if report is None or not report.is_file():
        return ""
    return str(read_json(report).get("preset", ""))


def benchmark_table(results: str | Path, scenes: list[str]) -> pd.DataFrame:
    """One row per benchmark TSV under ``results/benchmarks`` (a job's; its last row where a rule
    repeats its benchmark)."""
    results = Path(results)
    rows = []
    for tsv in sorted((results / "benchmarks").glob("*/*.tsv")):
        rule = tsv.parent.name
        scene, variant = split_job_name(tsv.stem, scenes)
        last = read_benchmark(tsv)
        if last is None:  # e.g. cut short as a disk filled up
            continue
        row = {"scene": scene, "rule": rule, "variant": variant,
               "preset": _preset(_train_report(results, scene, rule, variant))}
        row.update({dst: last.get(src, np.nan) for src, dst in BENCH_COLUMNS.items()})
        rows.append(row)
    return pd.DataFrame(rows, columns=["scene", "rule", "variant", "preset", *BENCH_COLUMNS.values()])


def _training_runs(results: Path, scene: str) -> list[tuple[str, Path]]:
    base = results / scene
    runs = [("stage1", base / "stage1")]
    runs += [(f"stage2.{d.name}", d) for d in sorted((base / "stage2").glob("*")) if d.is_dir()]
    runs += [(f"preset.{d.name}", d) for d in sorted((base / "presets").glob("*")) if d.is_dir()]
    return [(run, d) for run, d in runs if (d / "curve.csv").is_file()]


def curve_table(results: str | Path, scenes: list[str]) -> pd.DataFrame:
    """Every training's held-out accuracy-versus-time log, one row per logged point."""
    results = Path(results)
    frames = []
    for scene in scenes:
        for run, folder in _training_runs(results, scene):
            curve = pd.read_csv(folder / "curve.csv")
            if curve.empty:
                continue
            curve = curve.rename(columns={"train_time_s": "seconds"})
            curve.insert(0, "preset", _preset(folder / "train_report.json"))
            curve.insert(0, "run", run)
            curve.insert(0, "scene", scene)
            frames.append(curve[["scene", "run", "preset", "step", "seconds", "psnr", "ssim"]])
    if not frames:
        return pd.DataFrame(columns=["scene", "run", "preset", "step", "seconds", "psnr", "ssim"])
    return pd.concat(frames, ignore_index=True)


def _flatten(obj, prefix: str = "") -> dict[str, float]:
    """A JSON value's finite numeric leaves (booleans left out) by their dotted key path."""
    if isinstance(obj, bool) or obj is None:
        return {}
    if isinstance(obj, int | float):
        return {prefix: float(obj)} if np.isfinite(obj) else {}
    if isinstance(obj, dict):
        out: dict[str, float] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {}


def _metric_sources(base: Path) -> list[tuple[str, Path, str | None]]:
    """(source, file, the key whose entries are the items, or None for one item) per metrics JSON."""
    sources = [("render.stage1", base / "stage1" / "render_metrics.json", "summary")]
    sources += [(f"render.stage2.{p.parent.name}", p, "summary")
                for p in sorted((base / "stage2").glob("*/render_metrics.json"))]
    sources += [(f"render.preset.{p.parent.name}", p, "summary")
                for p in sorted((base / "presets").glob("*/render_metrics.json"))]
    sources += [("removal", base / "removal" / "metrics.json", "methods"),
                ("edit", base / "edit" / "metrics.json", "edits"),
                ("boost", base / "boost" / "report.json", None),
                ("masks", base / "masks_report.json", None),
                ("mesh", base / "mesh" / "mesh_report.json", None)]
    sources += [(f"accumulation.{p.stem}", p, "splits") for p in sorted((base / "accumulation").glob("*.json"))]
    return [s for s in sources if s[1].is_file()]


def metrics_table(results: str | Path, scenes: list[str]) -> pd.DataFrame:
    """Every metrics JSON of every scene, flattened to (scene, source, item, metric, value) rows."""
    results = Path(results)
    rows = []
    for scene in scenes:
        for source, path, key in _metric_sources(results / scene):
            data = read_json(path)
            items = data.get(key, {}) if key else {"": data}
            if not isinstance(items, dict):
                continue
            for item, value in items.items():
                for metric, number in _flatten(value).items():
                    rows.append({"scene": scene, "source": source, "item": item, "metric": metric, "value": number})
    return pd.DataFrame(rows, columns=["scene", "source", "item", "metric", "value"])


def removal_budget_table(results: str | Path, scenes: list[str]) -> pd.DataFrame:
    """Per scene and removal method: the masked PSNR and the training budget it had: stage one's
    seconds where its erase variant renders the stage-one field (per-frame 2D inpainting does not),
    plus the method's own stage-two seconds where it is a stage-two field (erased frames are scored
    before any stage two)."""
    results = Path(results)
    rows = []
    for scene in scenes:
        base = results / scene
        if not (base / "removal" / "metrics.json").is_file() or not (base / "stage1" / "train_report.json").is_file():
            continue
        s1 = float(read_json(base / "stage1" / "train_report.json")["train_time_s"])
        s2 = {d.parent.name: float(read_json(d)["train_time_s"]) for d in (base / "stage2").glob("*/train_report.json")}
        data = read_json(base / "removal" / "metrics.json")
        for label, m in data["methods"].items():
            # a stage-two method's images are results/SCENE/stage2/VARIANT/renders/rgb
            images = Path(m.get("images", ""))
            if "output" not in m:  # a table from before the summary: which field it came from is unknown
                seconds = np.nan
            else:
                stage2 = m["output"] == "stage2" and len(images.parts) >= 3
                seconds = s2.get(images.parts[-3], np.nan) if stage2 else 0.0
            # results/SCENE/erased/VARIANT/images or results/SCENE/stage2/VARIANT/renders/rgb
            variant = VARIANTS.get(images.parts[-3 if m.get("output") == "stage2" else -2]) if len(images.parts) >= 3 else None
            first = s1 if variant is None or variant.field else 0.0
            rows.append({"scene": scene, "method": label, "output": m.get("output", ""), "stage1_s": first,
                         "stage2_s": seconds, "budget_s": first + seconds, "masked_psnr": m.get("masked_psnr", np.nan),
                         "psnr": m.get("psnr", np.nan)})
    return pd.DataFrame(rows, columns=["scene", "method", "output", "stage1_s", "stage2_s", "budget_s", "masked_psnr",
                                       "psnr"])


def _plot(path: Path, draw) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = draw(plt)
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)


def _scene_panels(table: pd.DataFrame, path: str | Path, panel, xlabel: str, ylabel: str, empty: str,
                  width: float = 4.4, legend: int = 7) -> None:
    """One panel per scene of ``table``, drawn by ``panel(ax, rows of that scene)``."""
    scenes = sorted(table["scene"].unique()) if not table.empty else []

    def draw(plt):
        n = max(len(scenes), 1)
        fig, axes = plt.subplots(1, n, figsize=(width * n, 3.5), squeeze=False)
        for ax, scene in zip(axes[0], scenes, strict=False):
            panel(ax, table[table["scene"] == scene])
            ax.set_title(scene)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=legend)
        if not scenes:
            axes[0][0].text(0.5, 0.5, empty, ha="center", va="center")
        return fig

    _plot(Path(path), draw)


def plot_accuracy_time(curves: pd.DataFrame, path: str | Path) -> None:
    """Held-out PSNR against training minutes, one panel per scene, one line per training run."""

    def panel(ax, sub):
        for run, g in sub.groupby("run", sort=True):
            g = g.sort_values("seconds")
            preset = g["preset"].iloc[0]
            label = run if not isinstance(preset, str) or not preset or run.startswith("preset") else f"{run} ({preset})"
            ax.plot(g["seconds"] / 60.0, g["psnr"], marker="o", ms=3, label=label)

    _scene_panels(curves, path, panel, "training minutes", "held-out PSNR (dB)", "no training curves")


def plot_removal_budget(table: pd.DataFrame, path: str | Path) -> None:
    """Each removal method's masked PSNR against its training budget, one panel per scene."""

    def panel(ax, sub):
        for _, r in sub.iterrows():
            ax.scatter(r["budget_s"] / 60.0, r["masked_psnr"], s=30, label=r["method"])

    _scene_panels(table, path, panel, "stage one + stage two training minutes", "masked PSNR (dB)",
                  "no removal scored", width=5.0, legend=6)


def plot_time_memory(bench: pd.DataFrame, path: str | Path) -> None:
    """Seconds and peak memory per rule, summed (time) and maxed (memory) over each scene's jobs."""

    def draw(plt):
        fig, (a, b) = plt.subplots(1, 2, figsize=(11, 0.32 * max(len(bench["rule"].unique()), 4) + 1.2))
        if bench.empty:
            a.text(0.5, 0.5, "no benchmarks", ha="center", va="center")
            return fig
        t = bench.pivot_table(index="rule", columns="scene", values="seconds", aggfunc="sum").fillna(0.0)
        m = bench.pivot_table(index="rule", columns="scene", values="max_rss_mb", aggfunc="max").fillna(0.0)
        t = t.loc[t.sum(axis=1).sort_values().index]
        m = m.reindex(t.index).fillna(0.0)  # a job Snakemake could not sample has no max_rss (NA)
        t.plot.barh(stacked=True, ax=a, legend=False)
        m.plot.barh(ax=b)
        a.set_xlabel("seconds (all the rule's jobs)")
        b.set_xlabel("max RSS (MB, the rule's largest job)")
        b.set_yticklabels([])
        b.legend(fontsize=7)
        for ax in (a, b):
            ax.grid(alpha=0.3, axis="x")
        return fig

    _plot(Path(path), draw)


def provenance(config: dict, base: str | Path) -> dict:
    """Who made these results with what: versions, machine, commit, seed and config."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    code = code_state(base)
    m = machine()
    return {
        "git": {"commit": code["commit"], "tree_changed": code["tree_changed"]},
        "python": sys.version.split()[0],
        "packages": versions,
        "machine": {"cores": m["cores"], "affinity_cores": m["affinity_cores"], "memory_gib": m["memory_gib"],
                    "cpu": m["cpu"], "system": m["system"], "gpus": m["gpus"]},
        "seed": config.get("seed"),
        "device": config.get("device"),
        "config": json.loads(json.dumps(config, default=str)),
    }


def _write_csv(frame: pd.DataFrame, path: Path) -> None:
    with atomic_file(path, "w") as fh:
        frame.to_csv(fh, index=False, quoting=csv.QUOTE_MINIMAL, float_format="%.6g")


def summarize(results: str | Path, scenes: list[str], out: dict[str, str | Path], config: dict,
              base: str | Path) -> dict:
    """Every table, plot and the provenance record of ``results`` (``out`` names each file:
    benchmarks, curves, metrics, removal, accuracy_plot, removal_plot, time_plot, provenance);
    returns counts for the log."""
    bench = benchmark_table(results, scenes)
    curves = curve_table(results, scenes)
    metrics = metrics_table(results, scenes)
    removal = removal_budget_table(results, scenes)
    _write_csv(bench, Path(out["benchmarks"]))
    _write_csv(curves, Path(out["curves"]))
    _write_csv(metrics, Path(out["metrics"]))
    _write_csv(removal, Path(out["removal"]))
    plot_accuracy_time(curves, out["accuracy_plot"])
    plot_removal_budget(removal, out["removal_plot"])
    plot_time_memory(bench, out["time_plot"])
    record = provenance(config, base)
    record["results"] = {"scenes": scenes, "jobs": len(bench), "job_seconds": float(bench["seconds"].sum())
                         if not bench.empty else 0.0}
    write_json(out["provenance"], record)
    return {"jobs": len(bench), "curve_points": len(curves), "metrics": len(metrics), "removal_rows": len(removal)}


def _spread(names: list[str], k: int) -> list[str]:
    if k >= len(names):
        return list(names)
    return [names[int(round(i * (len(names) - 1) / max(k - 1, 1)))] for i in range(k)]


def render_sheet(scene_dir: str | Path, stage1: str | Path, out: str | Path, views: int = 4,
                 erased: str | Path | None = None, stage2: str | Path | None = None) -> list[str]:
    """A grid of ``views`` views (held-out first, then training ones spread over the capture): per
    row the photo (labelled with the view), stage one's render and, where given, the method's
    erased frame and stage two's render (labelled with what they are). Returns the views shown."""
    from PIL import Image, ImageDraw

    from nerase.scene import Scene

    scene = Scene(scene_dir)
    held = [f.name for f in scene.frames if f.split == "eval"]
    train = [f.name for f in scene.frames if f.split == "train"]
    n_held = min(len(held), max(views // 2, 1)) if held else 0
    shown = _spread(held, n_held) + _spread(train, views - n_held)
    columns = [("photo", Path(scene_dir) / "images"), ("stage one", Path(stage1) / "rgb")]
    if erased is not None:
        columns.append(("erased frame", Path(erased) / "images"))
    if stage2 is not None:
        columns.append(("stage two", Path(stage2) / "rgb"))
    frame = {f.name: f for f in scene.frames}
    w, h = frame[shown[0]].width, frame[shown[0]].height
    label_h = 14
    sheet = Image.new("RGB", (w * len(columns), (h + label_h) * len(shown)), (0, 0, 0))
    draw = ImageDraw.Draw(sheet)
    for r, name in enumerate(shown):
        for c, (title, folder) in enumerate(columns):
            path = folder / f"{name}.png"
            if title == "photo":
                path = Path(scene_dir) / frame[name].image
            if path.is_file():
                tile = Image.open(path).convert("RGB").resize((w, h))
                sheet.paste(tile, (c * w, r * (h + label_h)))
            split = "held out" if frame[name].split == "eval" else "train"
            label = f"{name} ({split})" if c == 0 else title  # the tiles are small: the view once per row
            draw.text((c * w + 2, r * (h + label_h) + h + 1), label, fill=(255, 255, 255))
    with atomic_file(out, "wb") as fh:
        sheet.save(fh, format="PNG")
    return shown
