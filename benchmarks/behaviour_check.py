"""Fingerprints of a results folder, to show a refactor changed no output.

    python benchmarks/behaviour_check.py write RESULTS SCENE [SCENE ...] -o before.json
    python benchmarks/behaviour_check.py compare before.json after.json

``write`` hashes (SHA-256) every erased frame of every variant (images and masks), the geometry
records (box.json, plane.json, nsa.json) and the removal metrics (metrics.json, metrics.csv) of
each scene; ``compare`` lists every file whose hash differs or that only one side has, and exits 1
when any does. Training must be step-limited (``max_steps`` with a large ``max_time_s``) for the
numbers to repeat: a time budget trains a different number of steps on each run.
``benchmarks/behaviour_check.yaml`` is such a config (demo, multi_all, grazing; 46 jobs, about 13
minutes on 2 cores); run it with the old code (a worktree with its own ``src`` first on
``PYTHONPATH``) and the new into two results folders, ``write`` each, ``compare``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

PATTERNS = (
    "erased/*/images/*",
    "erased/*/masks/*",
    "geometry/box.json",
    "geometry/plane.json",
    "geometry/nsa.json",
    "removal/metrics.json",
    "removal/metrics.csv",
)


def fingerprints(results: Path, scenes: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for name in scenes:
        root = results / name
        if not root.is_dir():
            raise SystemExit(f"{root}: no results for scene {name}")
        for pattern in PATTERNS:
            for p in sorted(root.glob(pattern)):
                data = p.read_bytes()
                if p.suffix in (".json", ".csv"):  # records may name the results folder itself
                    data = data.replace(str(results).encode(), b"{results}")
                out[str(p.relative_to(results))] = hashlib.sha256(data).hexdigest()
    return out


def compare(before: dict[str, str], after: dict[str, str]) -> list[str]:
    diffs = [f"only before: {k}" for k in sorted(set(before) - set(after))]
    diffs += [f"only after: {k}" for k in sorted(set(after) - set(before))]
    diffs += [f"differs: {k}" for k in sorted(set(before) & set(after)) if before[k] != after[k]]
    return diffs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write")
    w.add_argument("results", type=Path)
    w.add_argument("scenes", nargs="+")
    w.add_argument("-o", "--output", type=Path, required=True)
    c = sub.add_parser("compare")
    c.add_argument("before", type=Path)
    c.add_argument("after", type=Path)
    args = ap.parse_args(argv)
    if args.cmd == "write":
        fp = fingerprints(args.results, args.scenes)
        args.output.write_text(json.dumps(fp, indent=1, sort_keys=True))
        print(f"{len(fp)} files fingerprinted -> {args.output}")
        return 0
    before, after = (json.loads(p.read_text()) for p in (args.before, args.after))
    diffs = compare(before, after)
    print("\n".join(diffs) if diffs else f"identical: {len(before)} files")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
