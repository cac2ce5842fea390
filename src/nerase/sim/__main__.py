"""``python -m nerase.sim SPEC.yaml OUTDIR``: simulate a scene into OUTDIR/capture and OUTDIR/gt."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from nerase.io import InputError, setup_logging
from nerase.sim.render import simulate
from nerase.sim.spec import load_spec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nerase.sim", description=__doc__)
    ap.add_argument("spec", type=Path, help="scene spec (YAML, see config/schemas/sim.schema.yaml)")
    ap.add_argument("outdir", type=Path, help="writes OUTDIR/capture and OUTDIR/gt")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    setup_logging(None)
    t0 = time.perf_counter()
    try:
        spec = load_spec(args.spec)
        timing = simulate(spec, args.outdir / "capture", args.outdir / "gt", progress=not args.quiet)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"simulated {spec['name']}: {spec['frames']} frames {spec['image']['width']}x{spec['image']['height']} "
        f"in {time.perf_counter() - t0:.2f} s (render {timing['render_s']:.2f} s, write {timing['write_s']:.2f} s, "
        f"nsa {timing['nsa_s']:.2f} s) -> {args.outdir}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
