"""The cast-shadow step's tables: the removal with the removed objects' shadows lifted against the same
removal without, and what the step found; and publication.

    .venv/bin/python benchmarks/shadow_tables.py results_sims_shadow:on results_sims_fill:off \\
        --scenes phone_shadow phone_box [--publish sims_shadow --note ... --figure FILE=CAPTION]

Per scene and run (``RESULTS:LABEL``, the label saying whether the shadows step ran) every method of
its ``removal/metrics.json`` (erased frames at the training frames, stage two at the held-out
views): masked PSNR inside the truth's object masks, box SSIM, ``shadow PSNR`` (the truth's shadow
pixels outside the object masks: where the cast shadow was, ``gt/shadow_masks``), the whole image's
PSNR, the texture ratio and flicker. And per run with the step (and per ``--found-only`` scene, whose shadows step alone ran: the scenes
without shadows, which must find none) its ``shadows/shadows.json``: found or why not, the gain, the light fitted against the simulator's (``gt/scene.json``), the frames relit
and the step's seconds.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.publish import make_record, render_table, rounded, run_provenance, table, write_record  # noqa: E402

#: The scenes the shadow step's constants were chosen on; the rest are reported.
TUNED = {"phone_shadow", "phone_box"}
COLUMNS = ["scene", "scenes' role", "shadows", "method", "scored on", "masked PSNR", "box SSIM", "shadow PSNR",
           "PSNR", "texture ratio", "flicker"]
FOUND_COLUMNS = ["scene", "scenes' role", "found", "gain (R, G, B)", "light elevation", "true elevation",
                 "light azimuth", "frames relit", "seconds"]
DIGITS = {"masked PSNR": 2, "box SSIM": 3, "shadow PSNR": 2, "PSNR": 2, "texture ratio": 3, "flicker": 4,
          "light elevation": 1, "true elevation": 1, "light azimuth": 1, "seconds": 1}


def role(scene: str) -> str:
    return "tuned on" if scene in TUNED else "reported"


def score_rows(results: Path, label: str, scene: str) -> list[list]:
    """One row per method of ``RESULTS/SCENE/removal/metrics.json``."""
    p = results / scene / "removal" / "metrics.json"
    if not p.is_file():
        return []
    rows = []
    for name, v in json.loads(p.read_text())["methods"].items():
        stage2 = v.get("output") == "stage2"
        s = v.get("splits", {}).get("eval", {}) if stage2 else v
        rows.append([scene, role(scene), label, name, "held-out views" if stage2 else "training frames",
                     rounded(s.get("masked_psnr"), 2), rounded(s.get("box_ssim"), 3), rounded(s.get("shadow_psnr"), 2),
                     rounded(s.get("psnr"), 2), rounded(s.get("texture_ratio"), 3), rounded(s.get("flicker"), 4)])
    return rows


def true_elevation(results: Path, scene: str) -> float | None:
    """The simulator's light elevation (degrees) of ``RESULTS/sim/SCENE``."""
    p = results / "sim" / scene / "gt" / "scene.json"
    if not p.is_file():
        return None
    d = np.asarray(json.loads(p.read_text())["spec"]["light"]["direction"], float)
    return float(np.degrees(np.arcsin(d[2] / np.linalg.norm(d))))


def found_rows(results: Path, scene: str) -> list[list]:
    """Per object of ``RESULTS/SCENE/shadows/shadows.json``: what the step found."""
    p = results / scene / "shadows" / "shadows.json"
    if not p.is_file():
        return []
    rec = json.loads(p.read_text())
    rows = []
    for o in rec["objects"]:
        rows.append([scene, role(scene), "yes" if o["found"] else f"no: {o['reason']}",
                     " / ".join(f"{g:.2f}" for g in o["gain"]), rounded(o.get("light_elevation_deg"), 1),
                     rounded(true_elevation(results, scene), 1), rounded(o.get("light_azimuth_deg"), 1),
                     rec.get("frames_changed"), rounded(rec.get("seconds"), 1)])
    return rows


def markdown(cols: list[str], rows: list[list]) -> str:
    return "\n".join(render_table(table("", cols, rows)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="+", help="RESULTS:LABEL (the label: whether the shadows step ran)")
    ap.add_argument("--scenes", nargs="+", required=True)
    ap.add_argument("--found-only", nargs="*", default=[], metavar="RESULTS/SCENE",
                    help="scenes whose shadows step alone ran (shadows/shadows.json): what it found, no scores")
    ap.add_argument("--publish", metavar="ID")
    ap.add_argument("--made-by", action="append", default=[], help="a command that made the results (repeatable)")
    ap.add_argument("--note", action="append", default=[], help="a note on the runs (repeatable)")
    ap.add_argument("--title", default="Cast shadows lifted with the object, against the removal without")
    ap.add_argument("--order", type=int, default=18, help="the record's place on the results page")
    ap.add_argument("--figure", action="append", default=[], metavar="FILE=CAPTION",
                    help="a picture in docs/results/ shown with the record (repeatable)")
    args = ap.parse_args()
    runs = [(Path(r.split(":", 1)[0]), r.split(":", 1)[1] if ":" in r else Path(r).name) for r in args.results]
    rows = [r for scene in args.scenes for results, label in runs for r in score_rows(results, label, scene)]
    found = [r for scene in args.scenes for results, _ in runs for r in found_rows(results, scene)]
    found += [r for p in args.found_only for r in found_rows(Path(p).parent, Path(p).name)]
    print(markdown(FOUND_COLUMNS, found) + "\n\n" + markdown(COLUMNS, rows))
    if not args.publish:
        return 0
    if not rows:
        print("nothing to publish", file=sys.stderr)
        return 2
    code, date, host = run_provenance(runs[0][0], checkout=True)
    tables = [
        table("What the shadows step found (shadows/shadows.json): the gain that lifts the shadow per channel, "
              "the light fitted to the shadow's shape against the simulator's", FOUND_COLUMNS, found,
              digits={k: v for k, v in DIGITS.items() if k in FOUND_COLUMNS}),
        table("The method and its baselines with the shadows step and without: erased frames (training frames) "
              "and stage two (held-out views)", COLUMNS, rows,
              digits={k: v for k, v in DIGITS.items() if k in COLUMNS}),
    ]
    rec = make_record(
        args.publish, args.title,
        "The removed objects' cast shadows on the support found from every photo and lifted by relighting "
        "before any variant erases (the remove_shadows step, nerase.inpaint.shadow; method.md#cast-shadows), "
        "against the same removal without it. Scored against the simulator's object-free truth: inside its "
        "object masks (masked PSNR, box SSIM, texture ratio, flicker) and on its shadow pixels outside them "
        "(shadow PSNR: where the removed object's shadow fell, gt/shadow_masks), and the whole image (PSNR). "
        "The shadow step's constants were chosen on phone_shadow and phone_box; the other scenes are reported.",
        [*args.made_by, shlex.join(["benchmarks/shadow_tables.py", *sys.argv[1:]])], tables,
        inputs={"perfect": ["masks (ff_bench_phone_own only: the capture's own)"],
                "estimated": ["masks (phone_*: one click per object)",
                              "depth (phone_*: LiDAR-like noise, holes and dropouts; ff_bench_phone_own: from the photos)",
                              "poses (simulated tracking noise)"],
                "note": "the truth's shadow masks are the simulator's, for the scoring only; no step sees them"},
        figures=[{"file": f.split("=", 1)[0], "caption": f.split("=", 1)[1] if "=" in f else ""} for f in args.figure],
        notes=args.note, order=args.order, base=ROOT, code=code, date=date, host=host)
    print(f"wrote {write_record(ROOT / 'docs' / 'results', rec)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
