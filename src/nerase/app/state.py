"""What the app knows and writes, as plain functions over the workflow's files (no web server here):
the scenes of the config, a scene's frames and outputs, the prompt written into the app's own user
config file, the Snakemake targets of each run, the progress of a run read from its log and the
rule logs, and the one gate every served file passes (inside the results or a dataset folder).

The app never runs a step itself: every result it shows is a pipeline output that a batch run with
the same config files reproduces (``snakemake --configfile config/config.yaml ... APP_CONFIG``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from nerase import discovery
from nerase.discovery import SceneSpec, discover, merge
from nerase.io import InputError, atomic_file, read_benchmark, read_json, validate_with_defaults
from nerase.publish import best_cells, table

#: The stages a user starts from the app, each a set of the scene's pipeline targets.
STAGES = ("import", "masks", "chain")

STEP_RE = re.compile(r"^(\d+) of (\d+) steps \(")
RULE_RE = re.compile(r"^(?:local)?rule (\w+):")
LOG_RE = re.compile(r"^\s+log: ([^\s,]+)")
JOBID_RE = re.compile(r"^\s+jobid: (\d+)")
BENCH_RE = re.compile(r"^\s+benchmark: (\S+)")
FINISHED_RE = re.compile(r"^Finished jobid: (\d+)")
ERROR_RE = re.compile(r"^Error in rule (\w+):")
BAR_RE = re.compile(r"(\w+):\s+(\d+)%\|")


@dataclass
class Workspace:
    """The workflow folder the app serves: ``root`` (the repository: Snakefile and config/),
    ``extra`` config files given to the app (e.g. a short budget), and ``user`` (the app's own
    config file, holding the prompts it wrote; default ``RESULTS/app/config.yaml``)."""

    root: Path
    extra: list[Path] = field(default_factory=list)
    user: Path | None = None

    def __post_init__(self) -> None:
        self.root = Path(self.root).resolve()
        self.extra = [Path(p).resolve() for p in self.extra]
        if self.user is None:
            self.user = self.results / "app" / "config.yaml"
        self.user = Path(self.user).resolve()

    @property
    def config_files(self) -> list[Path]:
        """Every config file, in the order Snakemake reads them (later ones override)."""
        files = [self.root / "config" / "config.yaml", *self.extra]
        return files + ([self.user] if self.user and self.user.is_file() else [])

    def config(self) -> dict:
        return _merged(self.config_files)

    def pipeline_config(self) -> dict:
        """The merged config as the workflow sees it: checked against its schema, defaults filled."""
        schemas = self.root / "config" / "schemas"
        schema = _read_yaml(schemas / "config.schema.yaml")
        return validate_with_defaults(self.config(), schema, "the workflow config (" + ", ".join(
            _rel(self, p) for p in self.config_files) + ")", folder=schemas)

    @property
    def results(self) -> Path:
        """The results folder, as the repository's and the extra configs set it (the app's own
        config, which lies in it, holds prompts only)."""
        cfg = _merged([self.root / "config" / "config.yaml", *self.extra])
        return (self.root / cfg.get("results", "results")).resolve()

    def scenes(self, cfg: dict | None = None) -> dict[str, SceneSpec]:
        return discover(self.config() if cfg is None else cfg, base=self.root)

    def scene(self, name: str) -> SceneSpec:
        """The configured scene called ``name``; an InputError for any other name (so a name from
        the browser never becomes a path or a target unless the config has it)."""
        scenes = self.scenes()
        if name not in scenes:
            raise InputError(f"no scene {name!r} in the config (scenes: {', '.join(scenes)})")
        return scenes[name]

    def allowed_roots(self) -> list[Path]:
        """Folders whose files the app may serve: the results and every configured dataset / scene folder."""
        cfg = self.config()
        roots = [self.results]
        roots += [(self.root / d).resolve() for d in cfg.get("datasets") or []]
        for s in self.scenes(cfg).values():
            roots.append((self.root / s.path).resolve() if not Path(s.path).is_absolute() else Path(s.path).resolve())
        return roots

    def safe_path(self, path: str | Path) -> Path:
        """``path`` (relative to the repository, or absolute) resolved, if it lies inside an allowed
        root and is a file; an InputError otherwise (``..``, links out, anything else)."""
        p = Path(path)
        p = (p if p.is_absolute() else self.root / p).resolve()
        if not any(p == r or p.is_relative_to(r) for r in self.allowed_roots()):
            raise InputError(f"{path}: outside the results and dataset folders")
        if not p.is_file():
            raise InputError(f"{path}: no such file")
        return p


def _merged(paths: list[Path]) -> dict:
    """The config files merged as Snakemake merges --configfile files (later ones override)."""
    cfg: dict = {}
    for path in paths:
        cfg = merge(cfg, _read_yaml(path))
    return cfg


def _read_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"{path}: not a readable YAML config ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: a config must be a mapping")
    return data


def scene_summary(ws: Workspace, name: str, s: SceneSpec) -> dict:
    """A scene's line in the app's list: its name, whether it is simulated, removes an object and
    is imported."""
    return {"name": name, "simulated": s.simulate is not None, "removes": s.removes,
            "imported": (ws.results / name / "scene" / "cameras.json").is_file()}


def scene_info(ws: Workspace, name: str) -> dict:
    """What the app shows of one scene: its :func:`scene_summary`, its frames (names, splits,
    sizes, image paths), the prompt in use, and which of its outputs exist."""
    s = ws.scene(name)
    base = ws.results / name
    try:
        inputs = s.input_quality()
    except (InputError, OSError) as exc:  # a simulated scene whose spec no longer reads: say so, show the rest
        inputs = {"error": str(exc)}
    info = {**scene_summary(ws, name, s), "format": s.format, "prompt": s.options.get("prompt"), "frames": [],
            "inputs": inputs}
    if info["imported"]:
        meta = read_json(base / "scene" / "cameras.json")
        info["frames"] = [{"name": f["name"], "split": f["split"], "width": f["width"], "height": f["height"],
                           "image": _rel(ws, base / "scene" / f["image"]),
                           "mask": _rel(ws, base / "masks" / f"{f['name']}.png")
                           if (base / "masks" / f"{f['name']}.png").is_file() else None}
                          for f in meta["frames"]]
    info["outputs"] = outputs(ws, name)
    return info


def _rel(ws: Workspace, p: Path) -> str:
    return str(p.relative_to(ws.root)) if p.is_relative_to(ws.root) else str(p)


def outputs(ws: Workspace, name: str) -> dict:
    """The scene's results the app displays, those that exist (paths relative to the repository)."""
    base = ws.results / name
    files = {"mask_sheet": base / "mask_sheet.png", "masks_report": base / "masks_report.json",
             "geometry": base / "geometry" / "geometry.png", "render_sheet": base / "render_sheet.png",
             "with_object": base / "path" / "with_object" / "rgb.mp4",
             "without_object": base / "path" / "without_object" / "rgb.mp4",
             "removal": base / "removal" / "metrics.json", "curve": base / "stage1" / "curve.csv",
             "curve_stage2": base / "stage2" / "method" / "curve.csv",
             "stage1_renders": base / "stage1" / "renders" / "rgb", "stage2_renders": base / "stage2" / "method" / "renders" / "rgb"}
    out = {k: _rel(ws, p) for k, p in files.items() if p.exists()}
    if (base / "removal" / "metrics.json").is_file():
        out.update(removal_table(read_json(base / "removal" / "metrics.json")))
    for key in ("curve", "curve_stage2"):
        if key in out:
            out[f"{key}_points"] = _curve_points(ws.root / out[key])
    return out


#: The removal table's columns the app shows: (key in metrics.json, label, the better direction,
#: the decimals shown; the best is chosen at those decimals).
REMOVAL_COLUMNS = (("frames", "frames", None, 0), ("psnr", "PSNR (dB)", "max", 2), ("ssim", "SSIM", "max", 3),
                   ("masked_psnr", "masked PSNR (dB)", "max", 2), ("flicker", "flicker", "min", 4))


def removal_table(data: dict) -> dict:
    """The removal metrics as the app shows them: one row per method (``removal_table``), each
    cell with ``best`` set where it is the column's best (highest PSNR / SSIM, lowest flicker),
    the decimals each column is shown with (``removal_digits``, aligned with ``removal_columns``),
    which inputs were perfect and how each was made (``removal_inputs``), and what the masked
    scores are inside (``removal_mask_source``)."""
    methods = data.get("methods", {})
    rows = [[label, *(m.get(key) for key, *_ in REMOVAL_COLUMNS)] for label, m in methods.items()]
    t = table("removal", ["method", *(label for _, label, *_ in REMOVAL_COLUMNS)], rows,
              best={label: how for _, label, how, _ in REMOVAL_COLUMNS if how},
              digits={label: d for _, label, _, d in REMOVAL_COLUMNS})
    best = best_cells(t)
    return {"removal_columns": t["columns"], "removal_digits": [None, *(d for *_, d in REMOVAL_COLUMNS)],
            "removal_table": [{"method": r[0], "cells": [{"value": v, "best": (i, c + 1) in best}
                                                        for c, v in enumerate(r[1:])]} for i, r in enumerate(rows)],
            "removal_inputs": data.get("inputs") or {}, "removal_mask_source": data.get("mask_source")}


def _curve_points(path: Path) -> list[dict]:
    lines = path.read_text().splitlines()
    if not lines:
        return []
    head = lines[0].split(",")
    rows = [dict(zip(head, ln.split(","), strict=False)) for ln in lines[1:] if ln]
    points = [{"seconds": float(r["train_time_s"]), "psnr": float(r["psnr"])} for r in rows]
    return [q for q in points if math.isfinite(q["seconds"]) and math.isfinite(q["psnr"])]


def object_name(spec: SceneSpec) -> str:
    """The name of the object the scene's prompt takes (its first prompt's ``object``; ``object``
    when none is given): a simulated scene's removal is scored against the truth of that object."""
    prompt = spec.options.get("prompt")
    first = prompt[0] if isinstance(prompt, list) and prompt else prompt
    return str(first.get("object") or "object") if isinstance(first, dict) else "object"


def write_prompt(ws: Workspace, name: str, frame: str, points: list | None = None, negative: list | None = None,
                 box: list | None = None, obj: str | None = None) -> dict:
    """The scene's prompt (positive / negative clicks or a box in ``frame``, the object named
    ``obj``, by default the name the scene's prompt gives it), checked against the imported scene
    by the mask step's own parser, written into the app's user config (never the repository's).
    Written as a one-item list, so that it replaces the config's prompt whole."""
    from nerase.masks.prompt import parse_prompt
    from nerase.scene import Scene

    s = ws.scene(name)
    prompt: dict = {"frame": str(frame), "object": str(obj) if obj else object_name(s)}
    if box:
        prompt["box"] = [int(round(float(v))) for v in box]
    if points:
        prompt["points"] = [[int(round(float(u))), int(round(float(v)))] for u, v in points]
    if negative:
        prompt["negative"] = [[int(round(float(u))), int(round(float(v)))] for u, v in negative]
    if "points" not in prompt and "box" not in prompt:
        raise InputError("prompt: click the object at least once (or draw a box) before running the mask step")
    scene_dir = ws.results / name / "scene"
    if not (scene_dir / "cameras.json").is_file():
        raise InputError(f"scene {name}: import it first (no {scene_dir / 'cameras.json'})")
    parse_prompt(prompt, Scene(scene_dir))  # a click outside the image, a held-out frame: an error now
    user = _read_yaml(ws.user) if ws.user.is_file() else {}
    scenes = user.setdefault("scenes", {})
    scenes.setdefault(s.name, {})["prompt"] = [prompt]
    with atomic_file(ws.user) as fh:
        fh.write("# Written by the nerase app: the prompts clicked in it. A batch run reproduces the app's:\n"
                 "#   snakemake --cores N --configfile config/config.yaml [extra configs] THIS_FILE\n")
        yaml.safe_dump(user, fh, sort_keys=False)
    return prompt


def targets(ws: Workspace, name: str, stage: str) -> list[str]:
    """The pipeline targets (paths relative to the repository) of ``stage`` for the scene."""
    if stage not in STAGES:
        raise InputError(f"stage must be one of {', '.join(STAGES)}, got {stage!r}")
    s = ws.scene(name)
    base = ws.results / name
    if stage == "import":
        return [_rel(ws, base / "scene")]
    if stage == "masks":
        return [_rel(ws, base / "masks_report.json")]
    # the default job's import, stage one and erasing chain for the scene (the pipeline's own list)
    return discovery.chain_targets(s, ws.pipeline_config()["removal"], _rel(ws, ws.results))


def _block(lines: list[str], k: int) -> tuple[str | None, str | None, str | None]:
    """The ``log:``, ``jobid:`` and ``benchmark:`` of the job block that starts at line ``k`` (its
    indented lines)."""
    log = jobid = bench = None
    for line in lines[k + 1:]:
        if not line.startswith((" ", "\t")):
            break
        if (m := LOG_RE.match(line)) and log is None:
            log = m.group(1)
        elif m := JOBID_RE.match(line):
            jobid = m.group(1)
        elif m := BENCH_RE.match(line):
            bench = m.group(1)
    return log, jobid, bench


def progress(run_log: Path, root: Path) -> dict:
    """A run's progress from Snakemake's output (``run_log``) and the running jobs' own logs:
    steps done of total, the jobs started and not finished (with their progress bars), and on a
    failure the failed rule and the tail of its log."""
    text = run_log.read_text(errors="replace") if run_log.is_file() else ""
    done = total = 0
    started: dict[str, tuple[str, str | None, str | None]] = {}  # jobid -> (rule, log, benchmark)
    finished: set[str] = set()
    failed = None
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if m := STEP_RE.match(line):
            done, total = int(m.group(1)), int(m.group(2))
        elif m := RULE_RE.match(line):
            log, jobid, bench = _block(lines, k)
            started[jobid or f"line{k}"] = (m.group(1), log, bench)
        elif m := FINISHED_RE.match(line):
            finished.add(m.group(1))
        elif m := ERROR_RE.match(line):
            failed = {"rule": m.group(1), "log": _block(lines, k)[0]}
    active, done_jobs = [], []
    for jobid, (rule, log, bench) in started.items():
        if rule == "all":
            continue
        if jobid in finished:  # its time from its benchmark file
            done_jobs.append({"rule": rule, "log": log,
                              "seconds": (read_benchmark(root / bench) or {}).get("s") if bench else None})
            continue
        bar = None
        if log and (root / log).is_file():
            tail = (root / log).read_text(errors="replace")[-2000:].replace("\r", "\n")
            bars = BAR_RE.findall(tail)
            bar = {"name": bars[-1][0], "percent": int(bars[-1][1])} if bars else None
        active.append({"rule": rule, "log": log, "bar": bar})
    if failed and failed["log"] and (root / failed["log"]).is_file():
        failed["tail"] = (root / failed["log"]).read_text(errors="replace")[-3000:]
    nothing = "Nothing to be done" in text
    return {"done": done, "total": total, "percent": 100 if nothing else (round(100 * done / total) if total else 0),
            "running": active, "finished": done_jobs, "failed": failed, "nothing_to_do": nothing}
