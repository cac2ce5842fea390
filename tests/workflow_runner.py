"""Running the real Snakemake workflow from the integration tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def snakemake(workdir: Path, config: dict, *args: str, check: bool = True,
              python: str | Path = sys.executable) -> subprocess.CompletedProcess:
    """Run the workflow in ``workdir`` with ``config`` (written to ``workdir/test_config.yaml``) and the
    Snakemake ``args`` under ``python``; raises AssertionError with the log's tail when it fails and
    ``check`` is set."""
    cfg = workdir / "test_config.yaml"
    cfg.write_text(yaml.safe_dump(config))
    # targets and flags first: --configfile takes every word that follows it
    cmd = [str(python), "-m", "snakemake", *args, "-s", str(ROOT / "Snakefile"), "-d", str(workdir), "--cores", "2",
           "--configfile", str(cfg)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}")
    return proc
