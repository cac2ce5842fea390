"""Issue 18's accuracy-versus-time curves: stage one trained with each field preset (fast,
balanced, quality, each at its own budget) on fox /8, lego /4 and the demo, by the workflow's
``train_preset`` rule; then the summary step's tables and plot over them, and a table of the
held-out PSNR each preset had reached at 1, 2.5, 5, 10 and 15 training minutes.

    .venv/bin/python benchmarks/presets.py [--results results]

Needs ../shared/data (fox, lego). Writes docs/issue18/accuracy_time.png, benchmarks/out/presets_curves.csv
and benchmarks/out/presets.md.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.steps.summary import curve_table, plot_accuracy_time  # noqa: E402

SCENES = ("fox", "lego", "demo")
PRESETS = ("fast", "balanced", "quality")
MINUTES = (1, 2.5, 5, 10, 15)


def reached(curve: pd.DataFrame, minutes: float) -> float | None:
    """The held-out PSNR of the last evaluation at or before ``minutes`` of training (None before the first)."""
    before = curve[curve["seconds"] <= minutes * 60 + 1e-6]
    return None if before.empty else float(before.sort_values("seconds")["psnr"].iloc[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results")
    args = ap.parse_args()
    targets = [f"{args.results}/{s}/presets/{p}/curve.csv" for s in SCENES for p in PRESETS]
    cmd = [sys.executable, "-m", "snakemake", *targets, "--cores", "2", "--config", f"results={args.results}",
           "--configfile", "config/config.yaml", "config/shared_data.yaml", "config/presets.yaml"]
    subprocess.run(cmd, cwd=ROOT, check=True)
    curves = curve_table(ROOT / args.results, list(SCENES))
    curves = curves[curves["run"].str.startswith("preset.")]
    out = ROOT / "benchmarks" / "out"
    out.mkdir(parents=True, exist_ok=True)
    curves.to_csv(out / "presets_curves.csv", index=False)
    plot_accuracy_time(curves, ROOT / "docs" / "issue18" / "accuracy_time.png")
    lines = ["| scene | preset | " + " | ".join(f"{m:g} min" for m in MINUTES) + " | last point |",
             "|---|---|" + "---|" * (len(MINUTES) + 1)]
    for s in SCENES:
        for p in PRESETS:
            c = curves[(curves["scene"] == s) & (curves["preset"] == p)]
            if c.empty:
                continue
            cells = [reached(c, m) for m in MINUTES]
            last = c.sort_values("seconds").iloc[-1]
            lines.append(f"| {s} | {p} | " + " | ".join("" if v is None else f"{v:.2f}" for v in cells)
                         + f" | {last['psnr']:.2f} dB / {last['ssim']:.3f} at {last['seconds'] / 60:.1f} min |")
    (out / "presets.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
