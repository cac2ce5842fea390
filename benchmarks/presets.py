"""What accuracy costs in time: stage one trained with each field preset (fast, balanced, quality,
each at its own budget) on fox /8, lego /4 and the demo, by the workflow's ``train_preset`` rule;
then the summary step's curves and plot over them, and a table of the held-out PSNR each preset
had reached at 1, 2.5, 5, 10 and 15 training minutes.

    .venv/bin/python benchmarks/presets.py [--results results] [--scenes fox lego demo]

Needs ../shared/data (fox, lego). Publishes docs/results/presets.json (the table),
docs/results/presets_curves.csv (every evaluation) and docs/results/accuracy_time.png.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.io import atomic_file  # noqa: E402
from nerase.publish import make_record, table, write_record  # noqa: E402
from nerase.steps.summary import curve_table, plot_accuracy_time  # noqa: E402

SCENES = ("fox", "lego", "demo")
#: What each scene's inputs are (the presets run the field alone: no masks).
INPUTS = {"fox": ("", "fox: poses (COLMAP, shipped with the capture)"),
          "lego": ("lego: poses (Blender)", ""),
          "demo": ("demo: depth and poses (the simulator's exact ones)", "")}
#: What depth each scene's field has.
DEPTH = {"fox": "Fox's estimated depth only places the grid (it does not supervise).",
         "lego": "Lego has no depth.", "demo": "The demo's sensor depth supervises."}
OUT = ROOT / "docs" / "results"
PRESETS = ("fast", "balanced", "quality")
MINUTES = (1, 2.5, 5, 10, 15)


def reached(curve: pd.DataFrame, minutes: float) -> float | None:
    """The held-out PSNR of the last evaluation at or before ``minutes`` of training (None before the first)."""
    before = curve[curve["seconds"] <= minutes * 60 + 1e-6]
    return None if before.empty else float(before.sort_values("seconds")["psnr"].iloc[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    args = ap.parse_args()
    scenes = [s for s in SCENES if s in args.scenes]
    targets = [f"{args.results}/{s}/presets/{p}/curve.csv" for s in scenes for p in PRESETS]
    cmd = [sys.executable, "-m", "snakemake", *targets, "--cores", "2", "--config", f"results={args.results}",
           "--configfile", "config/config.yaml", "config/shared_data.yaml", "config/presets.yaml"]
    subprocess.run(cmd, cwd=ROOT, check=True)
    curves = curve_table(ROOT / args.results, scenes)
    curves = curves[curves["run"].str.startswith("preset.")]
    OUT.mkdir(parents=True, exist_ok=True)
    with atomic_file(OUT / "presets_curves.csv") as fh:
        curves.to_csv(fh, index=False, float_format="%.5g")
    plot_accuracy_time(curves, OUT / "accuracy_time.png")
    columns = ["scene", "preset", *(f"{m:g} min" for m in MINUTES), "last PSNR", "last SSIM", "last at (min)", "steps"]
    rows = []
    for s in scenes:
        first = True
        for p in PRESETS:
            c = curves[(curves["scene"] == s) & (curves["preset"] == p)].sort_values("seconds")
            if c.empty:
                continue
            last = c.iloc[-1]
            cells = [reached(c, m) for m in MINUTES]
            rows.append([s if first else "", p, *(None if v is None else round(v, 2) for v in cells),
                         round(float(last["psnr"]), 2), round(float(last["ssim"]), 3),
                         round(float(last["seconds"]) / 60, 1), int(last["step"])])
            first = False
    rec = make_record(
        "presets", "What accuracy costs in time: the field presets",
        "Stage one trained with each preset at its own budget (`fast` 90 s, `balanced` 5 min, `quality` "
        "15 min, each also capped by its steps); the held-out PSNR of the last evaluation at or before each "
        "time (8 held-out views per evaluation, as the training log has them), and the last point. The "
        "field is trained alone (no masks). " + " ".join(DEPTH[s] for s in scenes),
        [" ".join(["benchmarks/presets.py", *sys.argv[1:]])],
        [table("Held-out PSNR (dB) reached by each training time", columns, rows,
               best={f"{m:g} min": "max" for m in MINUTES} | {"last PSNR": "max", "last SSIM": "max"},
               group="scene", digits={f"{m:g} min": 2 for m in MINUTES} | {"last PSNR": 2, "last SSIM": 3,
                                                                          "last at (min)": 1})],
        inputs={"perfect": [INPUTS[s][0] for s in scenes if INPUTS[s][0]],
                "estimated": [INPUTS[s][1] for s in scenes if INPUTS[s][1]]},
        figures=[{"file": "accuracy_time.png", "caption": "Held-out PSNR against training minutes, per scene and preset."}],
        files=["presets_curves.csv"], order=20, base=ROOT)
    print(f"wrote {write_record(OUT, rec)}")
    print("\n".join("| " + " | ".join("" if v is None else str(v) for v in r) + " |" for r in rows))


if __name__ == "__main__":
    main()
