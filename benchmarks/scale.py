"""Scale checks, through the real workflow on simulated captures:

* **a batch**: a dataset folder of ``--scenes`` (20) small simulated captures (each its own seed,
  object, colour and place; 15 frames at 96x72, RGB-D with masks) run by one
  ``snakemake --cores 2 --keep-going``: the whole removal chain per scene (masks, geometry, stage
  one, erase, stage two, renders, the novel paths, accumulation), then the summary;
* **cost against size**: the demo capture at 15 / 30 / 60 / 120 frames (128x96) and at 64x48 /
  128x96 / 256x192 (30 frames), each rule's seconds from the summary's ``benchmarks.csv``; the
  fields train a fixed number of steps (not seconds), so what grows is what reads or writes frames;
* **what a config change reruns**: the inpainting radius changed after the size run; Snakemake's
  ``--list-changes params`` and the dry run's job counts say which jobs rerun.

    .venv/bin/python benchmarks/scale.py [--work /tmp/nerase_scale] [--scenes 20] [--skip-batch]

Publishes docs/results/scale.json (the tables), docs/results/scale_cost.csv (each job's seconds)
and docs/results/scale.png.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
sys.path.insert(0, str(ROOT / "src"))

from nerase.io import atomic_file  # noqa: E402
from nerase.publish import make_record, table, write_record  # noqa: E402
from nerase.sim.render import simulate  # noqa: E402
from nerase.sim.spec import load_spec  # noqa: E402

FIELD = {"preset": "fast", "max_time_s": 100000, "max_steps": 150, "resolution_schedule": [[0, 32]], "batch_rays": 2048}
STAGE2 = {"max_steps": 100, "max_time_s": 100000}
PIPELINE = {"field": FIELD, "removal": {"baselines": [], "stage2": STAGE2, "path": {"frames": 8}}}


def snakemake(work: Path, *args: str, timeout: int = 7200) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "snakemake", *args, "-s", str(ROOT / "Snakefile"), "-d", str(work), "--cores", "2",
           "--configfile", str(work / "config.yaml")]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def demo_spec(frames: int, width: int, height: int, seed: int = 7, name: str = "demo") -> dict:
    spec = yaml.safe_load((ROOT / "config" / "sim" / "demo.yaml").read_text())
    spec.update(name=name, frames=frames, seed=seed)
    spec["image"].update(width=width, height=height)
    return spec


def batch(root: Path, n: int) -> dict:
    """``n`` captures in one dataset folder, run by one snakemake."""
    data = root / "dataset"
    t0 = time.perf_counter()
    for k in range(n):
        spec = demo_spec(15, 96, 72, seed=100 + k, name=f"scene{k:02d}")
        obj = spec["objects"][0]
        obj["position"] = [round(0.15 * ((k % 5) - 2) / 2, 3), round(0.1 * ((k // 5) - 1.5) / 1.5, 3)]
        obj["yaw_deg"] = (17 * k) % 90
        obj["color"] = [round(0.2 + 0.6 * ((k * 37) % 10) / 10, 2), 0.45, round(0.8 - 0.05 * (k % 10), 2)]
        path = root / "batch_specs" / f"scene{k:02d}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(spec))
        simulate(load_spec(path), data / f"scene{k:02d}", root / "batch_truth" / f"scene{k:02d}", progress=False)
    simulate_s = time.perf_counter() - t0
    work = root / "batch"
    work.mkdir()
    cfg = {**PIPELINE, "datasets": [str(data)], "defaults": {"remove": True}, "scenes": {"demo": {"enabled": False}}}
    (work / "config.yaml").write_text(yaml.safe_dump(cfg))
    t0 = time.perf_counter()
    proc = snakemake(work, "--keep-going")
    wall = time.perf_counter() - t0
    bench = pd.read_csv(work / "results" / "summary" / "benchmarks.csv") if (
        work / "results" / "summary" / "benchmarks.csv").is_file() else pd.DataFrame()
    done = sorted(p.parent.parent.name for p in (work / "results").glob("*/stage2/method/render_metrics.json"))
    return {"scenes": n, "frames": 15, "size": "96x72", "simulate_s": simulate_s, "snakemake_s": wall,
            "returncode": proc.returncode, "jobs": int(len(bench)), "job_seconds": float(bench["seconds"].sum())
            if len(bench) else 0.0, "scenes_through_stage_two": len(done),
            "failed": proc.stderr[-2000:] if proc.returncode else ""}


SIZES = {"f15": (15, 128, 96), "f30": (30, 128, 96), "f60": (60, 128, 96), "f120": (120, 128, 96),
         "r64": (30, 64, 48), "r256": (30, 256, 192)}


def cost(root: Path) -> tuple[pd.DataFrame, dict]:
    """The demo at several frame counts and sizes in one run; each rule's seconds per scene."""
    work = root / "cost"
    (work / "specs").mkdir(parents=True)
    scenes = {"demo": {"enabled": False}}
    for name, (frames, w, h) in SIZES.items():
        path = work / "specs" / f"{name}.yaml"
        path.write_text(yaml.safe_dump(demo_spec(frames, w, h, name=name)))
        # the demo's click (frame 0, 256x192 at [128, 95]) scaled to the size
        scenes[name] = {"simulate": str(path), "holdout": {"every": 10, "offset": 5},
                        "prompt": {"frame": "frame-000000", "points": [[round(128 * w / 256), round(95 * h / 192)]],
                                   "object": "box"}}
    (work / "config.yaml").write_text(yaml.safe_dump({**PIPELINE, "scenes": scenes}))
    t0 = time.perf_counter()
    proc = snakemake(work)
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    bench = pd.read_csv(work / "results" / "summary" / "benchmarks.csv")
    bench = bench[bench["scene"].isin(SIZES)]
    bench["frames"] = bench["scene"].map(lambda s: SIZES[s][0])
    bench["pixels"] = bench["scene"].map(lambda s: SIZES[s][1] * SIZES[s][2])

    # a config change: the inpainting radius; which jobs would rerun
    cfg = yaml.safe_load((work / "config.yaml").read_text())
    cfg["removal"]["inpaint"] = {"method": "telea", "radius": 7, "box_margin": "auto"}
    (work / "config.yaml").write_text(yaml.safe_dump(cfg))
    changes = snakemake(work, "--list-changes", "params")
    dry = snakemake(work, "-n")
    text = dry.stdout + dry.stderr
    # the dry run's job counts (its last "Job stats" table) and the rules whose own params changed
    stats = text[text.rfind("Job stats:"):].split("Reasons:")[0]
    counts = {ln.split()[0]: int(ln.split()[1]) for ln in stats.splitlines()[3:] if len(ln.split()) == 2
              and ln.split()[1].isdigit()}
    reason = text[text.find("params have changed since last execution:"):].splitlines()
    changed = reason[1].strip().split(", ") if len(reason) > 1 else []
    listed = [ln for ln in (changes.stdout + changes.stderr).split() if ln.startswith("results/")]
    return bench, {"cost_run_s": wall, "rerun_jobs": counts, "params_changed": changed,
                   "list_changes_params_files": len(listed)}


def plot(bench: pd.DataFrame, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    frames = bench[bench["pixels"] == 128 * 96]
    sizes = bench[bench["frames"] == 30]
    keep = ["import_scene", "object_masks", "removal_geometry", "train_stage1", "render_stage1", "erase_frames",
            "train_stage2", "render_stage2", "render_path"]
    for ax, sub, key, label in ((axes[0], frames, "frames", "frames (128x96)"),
                                (axes[1], sizes, "pixels", "pixels per frame (30 frames)")):
        per = sub.groupby([key, "rule"])["seconds"].sum().unstack("rule").fillna(0.0)
        for rule in keep:
            if rule in per:
                ax.plot(per.index, per[rule], marker="o", ms=3, label=rule)
        ax.plot(per.index, per.sum(axis=1), "k-", marker="s", lw=2, label="all the scene's jobs")
        ax.set_xlabel(label)
        ax.set_ylabel("seconds")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle("cost of one scene's removal chain against its size (fields: fixed steps), 2 cores")
    with atomic_file(out, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110, bbox_inches="tight")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/nerase_scale")
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--skip-batch", action="store_true")
    ap.add_argument("--skip-cost", action="store_true")
    args = ap.parse_args()
    root = Path(args.work)
    subprocess.run(["rm", "-rf", str(root)], check=True)
    root.mkdir(parents=True)
    out = {}
    if not args.skip_cost:
        bench, changes = cost(root)
        OUT.mkdir(parents=True, exist_ok=True)
        with atomic_file(OUT / "scale_cost.csv") as fh:
            bench.to_csv(fh, index=False, float_format="%.5g")
        plot(bench, OUT / "scale.png")
        per = bench.groupby("scene")["seconds"].sum()
        out["cost"] = {"scene_seconds": {s: float(per[s]) for s in SIZES if s in per}, **changes}
        print(json.dumps(out["cost"], indent=1))
    if not args.skip_batch:
        out["batch"] = batch(root, args.scenes)
        print(json.dumps(out["batch"], indent=1))
    publish(out)


def publish(out: dict) -> None:
    tables, figures, files = [], [], []
    if "cost" in out:
        c = out["cost"]
        cols = [f"{SIZES[s][0]} frames at {SIZES[s][1]}x{SIZES[s][2]}" for s in SIZES if s in c["scene_seconds"]]
        tables.append(table("Seconds of all the scene's jobs (Snakemake's benchmark files), per capture size",
                            cols, [[round(c["scene_seconds"][s], 1) for s in SIZES if s in c["scene_seconds"]]]))
        tables.append(table("A config change (the inpainting radius) reruns only what reads it: the dry run's jobs",
                            ["rule", "jobs"], [[k, v] for k, v in c["rerun_jobs"].items()]))
        figures.append({"file": "scale.png", "caption": "Each rule's seconds against the frames and the pixels per frame."})
        files.append("scale_cost.csv")
    if "batch" in out:
        b = out["batch"]
        tables.append(table("A batch: one snakemake --keep-going over a dataset folder of simulated captures",
                            ["scenes", "frames each", "size", "jobs", "scenes through stage two", "wall s",
                             "job seconds", "exit code"],
                            [[b["scenes"], b["frames"], b["size"], b["jobs"], b["scenes_through_stage_two"],
                              round(b["snakemake_s"], 1), round(b["job_seconds"], 1), b["returncode"]]]))
    rec = make_record(
        "scale", "Scale: cost against a capture's size, what a config change reruns, a batch of scenes",
        "The whole removal chain on simulated captures of the demo's room; the fields train a fixed number "
        "of steps (stage one 150, stage two 100), not seconds, so what grows with the capture is what reads, "
        "writes or renders frames. "
        + (f"After the size run the inpainting radius changed: Snakemake's reason for the reruns is that the "
           f"params of {', '.join(out['cost']['params_changed']) or 'no rule'} changed. " if "cost" in out else ""),
        [" ".join(["benchmarks/scale.py", *sys.argv[1:]])], tables,
        inputs={"perfect": ["depth", "poses (the simulator's)"], "estimated": ["masks (one click each)"]},
        figures=figures, files=files, order=50, base=ROOT)
    print(f"wrote {write_record(OUT, rec)}")


if __name__ == "__main__":
    main()
