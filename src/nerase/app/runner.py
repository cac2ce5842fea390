"""The app's runs: the pipeline's own ``snakemake`` started in the background for a scene's targets,
one run at a time, its output in ``RESULTS/app/runs/N.log``. Arguments are a list (no shell);
every word in it is a fixed flag, a config file the workspace knows or a target path
:func:`nerase.app.state.targets` built from a configured scene name."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from nerase.app.state import Workspace, progress, targets
from nerase.io import InputError


@dataclass
class Run:
    number: int
    scene: str
    stage: str
    command: list[str]
    log: Path
    started: float = field(default_factory=time.time)
    process: subprocess.Popen | None = None

    @property
    def returncode(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def status(self, root: Path) -> dict:
        code = self.returncode
        state = "running" if code is None else ("done" if code == 0 else "failed")
        return {"number": self.number, "scene": self.scene, "stage": self.stage, "state": state, "returncode": code,
                "seconds": round(time.time() - self.started, 1), "log": str(self.log.relative_to(root))
                if self.log.is_relative_to(root) else str(self.log), **progress(self.log, root)}


class Runner:
    """Starts and watches the workflow's runs for the app."""

    def __init__(self, ws: Workspace, cores: int = 2, python: str = sys.executable):
        self.ws, self.cores, self.python = ws, int(cores), python
        self.runs: list[Run] = []
        self._lock = threading.Lock()

    @property
    def current(self) -> Run | None:
        return self.runs[-1] if self.runs else None

    def command(self, scene: str, stage: str) -> list[str]:
        goals = targets(self.ws, scene, stage)
        cmd = [self.python, "-m", "snakemake", *goals, "-s", str(self.ws.root / "Snakefile"), "-d", str(self.ws.root),
               "--cores", str(self.cores), "--rerun-incomplete"]
        return [*cmd, "--configfile", *map(str, self.ws.config_files)]

    def start(self, scene: str, stage: str) -> Run:
        with self._lock:
            if self.current is not None and self.current.returncode is None:
                raise InputError(f"run {self.current.number} ({self.current.stage} of {self.current.scene}) is still "
                                 "running: wait for it")
            cmd = self.command(scene, stage)
            number = len(self.runs) + 1
            log = self.ws.results / "app" / "runs" / f"{number:03d}.{scene}.{stage}.log"
            log.parent.mkdir(parents=True, exist_ok=True)
            run = Run(number, scene, stage, cmd, log)
            fh = open(log, "w")  # noqa: SIM115 - the child writes it; closed when the run is reaped
            fh.write("$ " + " ".join(cmd) + "\n")
            fh.flush()
            run.process = subprocess.Popen(cmd, cwd=self.ws.root, stdout=fh, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL)
            fh.close()
            self.runs.append(run)
            return run

    def stop_all(self) -> None:
        for run in self.runs:
            if run.process is not None and run.process.poll() is None:
                run.process.terminate()
