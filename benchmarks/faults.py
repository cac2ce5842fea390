"""Fault checks on a tiny simulated scene, through the real workflow:

* **kill -9**: ``snakemake`` (and the job it runs) killed while ``train_stage1`` trains; a rerun
  is refused while the dead run's lock stays (``snakemake --unlock`` lifts it);
  ``snakemake --rerun-incomplete`` then trains again and finishes, and the stage-one field
  equals an uninterrupted run's, tensor for tensor (training counts steps here, not seconds, so
  both runs take the same steps);
* **a corrupt field.pt**: the checkpoint truncated, the next step that reads it fails naming it;
* **a full disk**: the results folder on a tmpfs a little larger than the import's outputs, then
  stage one: it fails with a "disk full" error naming the checkpoint it could not write;
* **a read-only dataset**: the capture bind-mounted read-only; the import and stage one run;
* **nothing lost**: every output made before the kill, the corruption or the full disk is still
  there, unchanged, and the read-only capture too.

The full-disk and read-only cases mount (tmpfs, a read-only bind mount): they need root and
CAP_SYS_ADMIN, and are reported as skipped without them.

    .venv/bin/python benchmarks/faults.py [--work /tmp/nerase_faults]

Prints a table and publishes it as docs/results/faults.json (every check with the value it must
have, and whether it had it).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from tiny_scene import red_box_spec  # noqa: E402

sys.path.insert(0, str(ROOT / "src"))
from nerase.publish import make_record, table, write_record  # noqa: E402

#: The value each check must have for the fault to be handled (the other keys are descriptions).
EXPECT = {"field.pt after the kill": False, "rerun refused: lock left": True, "--unlock": True,
          "--rerun-incomplete retrained": True, "field equals the uninterrupted run's": True, "import kept": True,
          "failed": True, "error names the checkpoint": True, "no render folder left": True, "no field.pt": True,
          "no temporary file left": True, "writes refused": True, "access(W_OK)": False, "ran": True,
          "dataset unchanged": True}

FIELD = {"preset": "fast", "max_time_s": 100000, "max_steps": 400, "resolution_schedule": [[0, 32]],
         "batch_rays": 2048}


def snakemake(work: Path, *args: str, wait: bool = True):
    cmd = [sys.executable, "-m", "snakemake", *args, "-s", str(ROOT / "Snakefile"), "-d", str(work), "--cores", "2",
           "--configfile", str(work / "config.yaml")]
    if wait:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def setup(work: Path, spec: Path) -> None:
    work.mkdir(parents=True, exist_ok=True)
    cfg = {"scenes": {"demo": {"enabled": False}, "tiny": {"simulate": str(spec), "remove": False}}, "field": FIELD}
    (work / "config.yaml").write_text(yaml.safe_dump(cfg))


def tensors(path: Path) -> dict[str, bytes]:
    state = torch.load(path, map_location="cpu", weights_only=False)["field"]
    return {k: v.numpy().tobytes() for k, v in state.items() if torch.is_tensor(v)}


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def mount(*args: str) -> bool:
    return subprocess.run(["mount", *args], capture_output=True).returncode == 0


def du(folder: Path) -> int:
    """Bytes ``folder`` takes on a tmpfs: whole 4 KiB pages per file, a page per folder."""
    return sum(-(-p.stat().st_size // 4096) * 4096 if p.is_file() else 4096 for p in folder.rglob("*"))


def full_disk(root: Path, spec: Path) -> dict:
    """The import on a normal disk, its results copied onto a tmpfs with 256 KiB to spare, then
    stage one on that tmpfs: its checkpoint cannot be written."""
    case = {"fault": "results folder on a full disk (tmpfs), then train_stage1"}
    work = root / "full"
    setup(work, spec)
    proc = snakemake(work, "results/tiny/scene")
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = work / "results"
    size = du(results)
    (root / "full_saved").mkdir()
    subprocess.run(["cp", "-a", str(results), str(root / "full_saved")], check=True)
    subprocess.run(["rm", "-rf", str(results)], check=True)
    results.mkdir()
    if not mount("-t", "tmpfs", "-o", f"size={size + 256 * 1024}", "tmpfs", str(results)):
        return {**case, "skipped": "mount -t tmpfs refused (needs root and CAP_SYS_ADMIN)"}
    try:
        subprocess.run(["cp", "-a", f"{root / 'full_saved' / 'results'}/.", str(results)], check=True)
        before = digest(results / "tiny" / "scene")
        proc = snakemake(work, "results/tiny/stage1/field.pt")
        log = results / "logs" / "train_stage1" / "tiny.log"
        text = log.read_text(errors="replace") if log.is_file() else ""
        line = next((ln for ln in text.splitlines() if "disk full" in ln), "")
        case.update({"tmpfs_bytes": size + 256 * 1024, "failed": proc.returncode != 0,
                     "error": line.split("ERROR nerase: ")[-1][:200],
                     "error names the checkpoint": "results/tiny/stage1/field.pt: no space left" in line,
                     "no field.pt": not (results / "tiny" / "stage1" / "field.pt").exists(),
                     "no temporary file left": not list((results / "tiny" / "stage1").glob(".*tmp*"))
                     if (results / "tiny" / "stage1").exists() else True,
                     "import kept": digest(results / "tiny" / "scene") == before})
    finally:
        subprocess.run(["umount", str(results)], check=False)
    return case


def read_only_dataset(root: Path, spec: Path) -> dict:
    """The capture simulated into a folder, bind-mounted read-only, imported and trained on."""
    case = {"fault": "read-only dataset folder, import and stage one"}
    sys.path.insert(0, str(ROOT / "src"))
    from nerase.sim.render import simulate

    capture, ro = root / "ro_capture", root / "ro_view"
    simulate(yaml.safe_load(spec.read_text()), capture, root / "ro_gt", progress=False)
    ro.mkdir()
    if not (mount("--bind", str(capture), str(ro)) and mount("-o", "remount,bind,ro", str(ro))):
        subprocess.run(["umount", str(ro)], check=False)
        return {**case, "skipped": "a read-only bind mount was refused (needs root and CAP_SYS_ADMIN)"}
    try:
        writable = os.access(ro, os.W_OK)
        probe = subprocess.run(["touch", str(ro / "probe")], capture_output=True).returncode == 0
        before = digest(capture)
        work = root / "ro"
        work.mkdir()
        cfg = {"scenes": {"demo": {"enabled": False}, "tiny": {"path": str(ro), "remove": False}}, "field": FIELD}
        (work / "config.yaml").write_text(yaml.safe_dump(cfg))
        proc = snakemake(work, "results/tiny/stage1/render_metrics.json")
        case.update({"writes refused": not probe, "access(W_OK)": writable, "ran": proc.returncode == 0,
                     "dataset unchanged": digest(capture) == before,
                     "error": "" if proc.returncode == 0 else (proc.stderr or "")[-300:]})
    finally:
        subprocess.run(["umount", str(ro)], check=False)
    return case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/nerase_faults")
    args = ap.parse_args()
    root = Path(args.work)
    subprocess.run(["rm", "-rf", str(root)], check=True)
    root.mkdir(parents=True)
    spec = root / "tiny.yaml"
    spec.write_text(yaml.safe_dump(red_box_spec("tiny", frames=12, size=(96, 72))))
    target = "results/tiny/stage1/field.pt"
    rows = []

    # the uninterrupted run
    setup(root / "straight", spec)
    t0 = time.perf_counter()
    proc = snakemake(root / "straight", target)
    assert proc.returncode == 0, proc.stderr[-3000:]
    straight_s = time.perf_counter() - t0

    # killed while training: wait for train_stage1's progress in its log, then kill -9 the whole group
    work = root / "killed"
    setup(work, spec)
    job = snakemake(work, target, wait=False)
    log = work / "results" / "logs" / "train_stage1" / "tiny.log"
    deadline = time.time() + 600
    while time.time() < deadline and not (log.is_file() and "train:" in log.read_text(errors="replace")):
        time.sleep(0.5)
    time.sleep(3.0)  # some steps in
    before = digest(work / "results" / "tiny" / "scene")
    os.killpg(job.pid, signal.SIGKILL)
    job.wait()
    killed_field = (work / target).exists()
    # Snakemake's own recovery: the killed run left its lock (--unlock) and the job marked incomplete
    locked = "LockException" in (snakemake(work, target).stderr or "")
    unlocked = snakemake(work, "--unlock").returncode == 0
    proc = snakemake(work, target, "--rerun-incomplete")  # what a user runs after a crash
    assert proc.returncode == 0, proc.stderr[-3000:]
    reran = "train_stage1" in proc.stdout + proc.stderr
    same = tensors(work / target) == tensors(root / "straight" / target)
    kept = digest(work / "results" / "tiny" / "scene") == before
    rows.append({"fault": "kill -9 during train_stage1, then --unlock and --rerun-incomplete",
                 "field.pt after the kill": killed_field, "rerun refused: lock left": locked, "--unlock": unlocked,
                 "--rerun-incomplete retrained": reran, "field equals the uninterrupted run's": same,
                 "import kept": kept})

    # a truncated checkpoint: the next step (render_stage1) names it
    data = (work / target).read_bytes()
    (work / target).write_bytes(data[: len(data) // 2])
    before = digest(work / "results" / "tiny" / "scene")
    proc = snakemake(work, "results/tiny/stage1/render_metrics.json")
    logtext = (work / "results" / "logs" / "render_stage1" / "tiny.log").read_text(errors="replace")
    named = f"{target}: not a readable field checkpoint" in logtext
    rows.append({"fault": "field.pt truncated, then render_stage1", "failed": proc.returncode != 0,
                 "error names the checkpoint": named,
                 "import kept": digest(work / "results" / "tiny" / "scene") == before,
                 "no render folder left": not (work / "results" / "tiny" / "stage1" / "renders").exists()})
    rows.append(full_disk(root, spec))
    rows.append(read_only_dataset(root, spec))
    publish(rows, straight_s)


def publish(rows: list[dict], straight_s: float) -> None:
    """The cases as a table: each check with its value (and the value it must have), the error
    where one was logged, and whether every check held."""
    table_rows = []
    for r in rows:
        checks = {k: v for k, v in r.items() if k in EXPECT}
        held = "skipped: " + r["skipped"] if "skipped" in r else all(v == EXPECT[k] for k, v in checks.items())
        text = "; ".join(f"{k}: {'yes' if v else 'no'}" + ("" if v == EXPECT[k] else f" (must be {EXPECT[k]})")
                         for k, v in checks.items())
        table_rows.append([r["fault"], text, r.get("error") or "", held])
    rec = make_record(
        "faults", "Faults: a killed run, a corrupt checkpoint, a full disk, a read-only dataset",
        "A tiny simulated scene (12 frames at 96x72, stage one 400 steps) broken four ways through the real "
        f"workflow; the uninterrupted run took {straight_s:.0f} s. Every check is listed with the value it "
        "had; a check that did not have the value it must have says so. The full-disk and read-only cases "
        "mount a tmpfs and a read-only bind mount: they need root and are reported as skipped without.",
        [" ".join(["benchmarks/faults.py", *sys.argv[1:]])],
        [table("Each fault and what the checks saw", ["fault", "checks", "error logged", "all held"], table_rows)],
        inputs={"perfect": ["depth", "poses", "masks (the simulator's)"], "estimated": []}, order=40, base=ROOT)
    print(f"wrote {write_record(ROOT / 'docs' / 'results', rec)}")
    for r in table_rows:
        print(" | ".join(str(c) for c in r))


if __name__ == "__main__":
    main()
