"""The cluster check: the demo (half its frames and size, a short field budget) run through a
real SLURM cluster with ``profiles/slurm`` (snakemake-executor-plugin-slurm, job states from
squeue), and the same config run locally with ``--cores 2``; the jobs seen in squeue while it ran,
the job count, and the two runs' outputs compared (fields tensor for tensor, metrics, renders).

    benchmarks/slurm_local.sh start
    .venv/bin/python benchmarks/slurm_demo.py [--work /tmp/nerase_slurm]

Publishes docs/results/slurm.json (the comparison; the raw figures under its ``raw`` key).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
sys.path.insert(0, str(ROOT / "src"))

from nerase.publish import make_record, table, write_record  # noqa: E402

FIELD = {"preset": "fast", "max_time_s": 100000, "max_steps": 200, "resolution_schedule": [[0, 32]], "batch_rays": 2048}


def config(work: Path) -> dict:
    spec = yaml.safe_load((ROOT / "config" / "sim" / "demo.yaml").read_text())
    spec["frames"] //= 2
    spec["image"].update(width=128, height=96)
    (work / "demo_half.yaml").write_text(yaml.safe_dump(spec))
    return {"field": FIELD, "removal": {"path": {"frames": 8}, "stage2": {"max_steps": 150, "max_time_s": 100000}},
            "scenes": {"demo": {"simulate": str(work / "demo_half.yaml"), "edits": [],
                                "prompt": {"frame": "frame-000000", "points": [[64, 47]], "object": "box"}}},
            "mesh": {"resolution": 96, "opacity": 0.05}, "isolate": {"opacity": 0.05}}


def run(work: Path, *args: str) -> tuple[subprocess.CompletedProcess, float]:
    work.mkdir(parents=True, exist_ok=True)
    (work / "config.yaml").write_text(yaml.safe_dump(config(work)))
    cmd = [sys.executable, "-m", "snakemake", *args, "-s", str(ROOT / "Snakefile"), "-d", str(work),
           "--configfile", str(work / "config.yaml")]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600, cwd=work)
    return proc, time.perf_counter() - t0


def watch_squeue(lines: list[str], stop: threading.Event) -> None:
    fmt = "%.8i %.10P %.40j %.8u %.2t %.8M %.4C %.8m %R"
    while not stop.is_set():
        out = subprocess.run(["squeue", "-h", "-o", fmt], capture_output=True, text=True).stdout
        for line in out.splitlines():
            lines.append(f"{time.strftime('%H:%M:%S')} {line.strip()}")
        stop.wait(2.0)


def fields(res: Path) -> dict[str, dict[str, bytes]]:
    out = {}
    for ckpt in sorted(res.glob("demo/**/field.pt")):
        state = torch.load(ckpt, map_location="cpu", weights_only=False)["field"]
        out[str(ckpt.relative_to(res))] = {k: v.numpy().tobytes() for k, v in state.items() if torch.is_tensor(v)}
    return out


def digests(res: Path, pattern: str) -> dict[str, str]:
    return {str(p.relative_to(res)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(res.glob(pattern))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/nerase_slurm")
    ap.add_argument("--compare-only", action="store_true", help="compare an earlier call's two runs again")
    args = ap.parse_args()
    root = Path(args.work)
    if args.compare_only:  # the two runs' folders from an earlier call: compare them again
        previous = json.loads((OUT / "slurm.json").read_text())["raw"]
        lines, cluster_s, local_s = previous["squeue_lines"], previous["cluster_s"], previous["local_s"]
        cluster = local = subprocess.CompletedProcess([], 0, "", "Finished jobid" * previous["snakemake_jobs"])
    else:
        subprocess.run(["rm", "-rf", str(root)], check=True)
        lines = []
        stop = threading.Event()
        watcher = threading.Thread(target=watch_squeue, args=(lines, stop), daemon=True)
        watcher.start()
        cluster, cluster_s = run(root / "slurm", "--profile", str(ROOT / "profiles" / "slurm"), "--slurm-no-account",
                                 "--jobs", "4")
        stop.set()
        watcher.join()
        assert cluster.returncode == 0, (cluster.stdout[-3000:], cluster.stderr[-5000:])
        local, local_s = run(root / "local", "--cores", "2")
        assert local.returncode == 0, local.stderr[-5000:]
    a, b = root / "slurm" / "results", root / "local" / "results"
    rows = [ln.split() for ln in lines if len(ln.split()) > 3 and ln.split()[1].isdigit()]
    jobs = sorted({r[1] for r in rows}, key=int)
    names = sorted({r[3] for r in rows})
    if args.compare_only:
        jobs, names = previous["job_ids"], previous["job_names"]
    fa, fb = fields(a), fields(b)
    same_fields = fa.keys() == fb.keys() and all(fa[k] == fb[k] for k in fa)
    metrics = ["demo/removal/metrics.json", "demo/stage1/render_metrics.json", "demo/stage2/method/render_metrics.json"]

    def numbers(p: Path) -> str:
        """The file's scores, NaN written the same on both sides (NaN never equals NaN); paths and
        render seconds (wall-clock) left out."""
        data = json.loads(p.read_text())
        if "methods" in data:
            data = data["methods"]
            for v in data.values():
                v.pop("images", None)
        else:
            data = [(v["name"], v["psnr"], v["ssim"]) for v in data["views"]]
        return json.dumps(data, sort_keys=True)

    same_metrics = {m: numbers(a / m) == numbers(b / m) for m in metrics}
    ra, rb = digests(a, "demo/*/renders/rgb/*.png"), digests(b, "demo/*/renders/rgb/*.png")
    ra.update(digests(a, "demo/stage2/*/renders/rgb/*.png"))
    rb.update(digests(b, "demo/stage2/*/renders/rgb/*.png"))
    out = {"cluster_s": cluster_s, "local_s": local_s, "slurm_jobs_seen": len(jobs), "job_ids": jobs,
           "job_names": names, "squeue_lines": lines[:40] + (["..."] if len(lines) > 40 else []),
           "squeue_samples": previous["squeue_samples"] if args.compare_only else len(lines), "fields_compared": sorted(fa), "fields_equal": same_fields,
           "metrics_equal": same_metrics, "renders_compared": len(ra), "renders_equal": ra == rb,
           "snakemake_jobs": (cluster.stdout + cluster.stderr).count("Finished jobid"),
           "cluster_log_tail": (cluster.stderr or "")[-1200:]}
    rec = make_record(
        "slurm", "A cluster run: the demo through a real single-node SLURM cluster against a local run",
        "The demo at half its frames and size (stage one 200 steps, stage two 150) run through "
        "`profiles/slurm` (snakemake-executor-plugin-slurm, job states from squeue) on a single-node cluster "
        "started on this machine (`benchmarks/slurm_local.sh start`: Debian's slurmctld, slurmd and munge), "
        "and the same config locally with `--cores 2`; squeue sampled every 2 s while it ran. The cluster "
        "run is slower because the plugin polls squeue between jobs, which costs a tiny job far more than "
        "its own work.",
        ["benchmarks/slurm_local.sh start", " ".join(["benchmarks/slurm_demo.py", *sys.argv[1:]])],
        [table("Cluster against local", ["cluster s", "local s", "snakemake jobs", "jobs seen in squeue",
                                         "fields equal, tensor for tensor", "renders equal", "metrics equal"],
               [[round(cluster_s, 1), round(local_s, 1), out["snakemake_jobs"], len(jobs), same_fields,
                 f"{ra == rb} ({len(ra)} renders)", all(same_metrics.values())]])],
        inputs={"perfect": ["depth", "poses (the simulator's)"], "estimated": ["masks (one click)"]},
        notes=["squeue, first lines: " + "; ".join(f"`{ln}`" for ln in lines[:3])] if lines else [],
        order=60, base=ROOT)
    rec["raw"] = out
    write_record(OUT, rec)
    print(json.dumps({k: v for k, v in out.items() if k not in ("squeue_lines", "cluster_log_tail")}, indent=1))
    print("\n".join(lines[:25]))


if __name__ == "__main__":
    main()
