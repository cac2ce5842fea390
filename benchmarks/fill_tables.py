"""The fill's tables: each 2D painter and each way of filling what no photo saw, for the method and
its baselines, on the erased frames and on stage two at the held-out cameras; and publication.

    .venv/bin/python benchmarks/fill_tables.py results_ff:telea results_ff_fill:"patch, carried" \\
        [--sweep results_ff/fill_sweep/all.json] [--publish ff_fill --title ... --note ... --figure FILE=CAPTION]

Per scene and run (``RESULTS:LABEL``, the label naming the run's fill) every method of its
``removal/metrics.json``: the erased frames scored at the training frames, each stage-two field at
the held-out cameras (the free sweep's object-free views; its masked PSNR at the training views
beside it): masked PSNR, SSIM over the mask's box, the texture ratio (fill over truth, where the
truth is textured; 1 is the truth's texture, 0 a smear) and its distance from 1, flicker through
the true plane. ``--sweep`` adds the table of ``benchmarks/fill_sweep.py``'s record (erased frames
only, every fill; its seconds are left out: a sweep may share the machine, the runs' benchmark
files are the timings). ``--sims 360`` reads the 360-degree sims of ``config/removal_sims.yaml``
(``config/sims_fill.yaml``, ``config/sims_telea.yaml``) rather than the forward-facing ones.
``--spread RESULTS...`` (runs of one fill whose stage two was trained
with other seeds, ``--config seed=N --rerun-triggers mtime --forcerun train_stage2`` on a copy of
a finished run) adds each stage two's run-to-run spread; ``--aims RESULTS`` the table of the
method's stage two against each baseline's with whether the issue's aims hold. Which scenes the fill's weights were
tuned on: :data:`TUNED` (the rest are reported only).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.publish import make_record, rounded, run_provenance, table, write_record  # noqa: E402
from nerase.steps.variants import METHOD, VARIANTS  # noqa: E402

#: The scenes the fill's choices (painter, depth weight, carry) were made on; the rest are reported.
TUNED = {"ff_bench", "ff_bench_rgb"}
#: What each family of sims is (``--sims``): its scenes, the record's summary and its inputs.
SIMS = {
    "ff": {
        "scenes": ("ff_bench", "ff_bench_rgb", "ff_bench_b_own", "ff_bench_phone_own", "ff_bench_phone_rgb",
                   "ff_bench_b_rgb"),
        "summary": "The forward-facing sims (config/removal_sims_ff.yaml): 60 photos on a 30-40 degree sweep, 40 "
                   "object-free photos of a second sweep held out, scored against the simulator's truth inside its "
                   "object masks.",
        "inputs": {"perfect": ["poses (not ff_bench_phone_*'s)", "depth (ff_bench only)", "masks (*_own only)"],
                   "estimated": ["depth (all but ff_bench: from the photos)",
                                 "masks (one click; *_own: the capture's own, exact)",
                                 "poses (ff_bench_phone_*: simulated tracking noise)"],
                   "note": "ff_bench has the simulator's exact sensor depth; the others estimate depth from the "
                           "photos."},
    },
    "360": {
        "scenes": ("multi_box", "multi_all", "grazing", "tilted_far", "phone_box", "phone_shadow"),
        "summary": "The 360-degree sims (config/removal_sims.yaml): 60 views orbiting the object, every 10th "
                   "(5, 15, ..., 55) held out, scored against the simulator's object-free truth inside its "
                   "object masks; none of them is a scene the fill was tuned on.",
        "inputs": {"perfect": ["poses (not phone_*'s)", "depth (multi_*, grazing, tilted_far: exact sensor depth)"],
                   "estimated": ["masks (one click per object)",
                                 "depth (phone_*: LiDAR-like noise, holes and dropouts)",
                                 "poses (phone_*: simulated tracking noise)"],
                   "note": "phone_* also bring exposure and white-balance drift, mild blur and cast shadows."},
    },
    "demo": {
        "scenes": ("demo",),
        "summary": "The demo (config/config.yaml's scene, config/sim/demo.yaml): a textured box on a wooden-looking "
                   "table, 60 views orbiting it, every 10th (5, 15, ..., 55) held out, scored against the simulator's "
                   "object-free truth inside its object masks; the fill was not tuned on it.",
        "inputs": {"perfect": ["poses", "depth (exact sensor depth)"], "estimated": ["masks (one click)"],
                   "note": "clean rendering: no noise, drift, blur or shadows."},
    },
}
COLUMNS = ["scene", "scenes' role", "fill", "method", "scored on", "masked PSNR", "masked PSNR train", "box SSIM",
           "texture ratio", "texture distance", "flicker"]
SWEEP_COLUMNS = ["scene", "scenes' role", "variant", "painter", "rest", "depth weight", "masked PSNR", "box SSIM",
                 "texture ratio", "texture distance", "flicker"]
DIGITS = {"masked PSNR": 2, "masked PSNR train": 2, "box SSIM": 3, "texture ratio": 3, "texture distance": 3,
          "flicker": 4}


def role(scene: str) -> str:
    return "tuned on" if scene in TUNED else "reported"


def scene_rows(results: Path, label: str, scene: str) -> list[list]:
    """One row per method of ``RESULTS/SCENE/removal/metrics.json``: erased frames at the training
    frames, stage two at the held-out ones."""
    p = results / scene / "removal" / "metrics.json"
    if not p.is_file():
        return []
    rows = []
    for name, v in json.loads(p.read_text())["methods"].items():
        sp = v.get("splits", {})
        stage2 = v.get("output") == "stage2"
        s = sp.get("eval", {}) if stage2 else v
        rows.append([scene, role(scene), label, name, "held-out views" if stage2 else "training frames",
                     rounded(s.get("masked_psnr"), 2),
                     rounded(sp.get("train", {}).get("masked_psnr"), 2) if stage2 else None,
                     rounded(s.get("box_ssim"), 3), rounded(s.get("texture_ratio"), 3),
                     rounded(s.get("texture_distance"), 3), rounded(s.get("flicker"), 4)])
    return rows


def sweep_rows(path: Path) -> list[list]:
    rec = json.loads(path.read_text())
    rows = []
    for scene, s in rec["scenes"].items():
        for f in s["fills"].values():
            o = f["options"]
            kind = f["report"].get("kind")
            variant = "method" if kind in (METHOD, "nsa") else kind  # "nsa": the method's name in records before 2026-12-24
            rows.append([scene, role(scene), variant, o["method"], o.get("rest") if variant != "per_frame" else "-",
                         o.get("depth_weight", 0.0) if o["method"] == "patch" and variant != "per_frame" else "-",
                         rounded(f["masked_psnr"], 2), rounded(f["box_ssim"], 3), rounded(f["texture_ratio"], 3),
                         rounded(f["texture_distance"], 3), rounded(f.get("flicker"), 4)])
    return rows


SPREAD_COLUMNS = ["scene", "scenes' role", "method", "runs", "masked PSNR per run", "masked PSNR mean",
                  "masked PSNR spread", "box SSIM per run", "box SSIM spread"]


def spread_rows(runs: list[Path], scenes: list[str]) -> list[list]:
    """Per scene and stage-two method present in every run of ``runs`` (one fill, stage two trained
    with another seed in each): its held-out masked PSNR and box SSIM per run, their mean and
    spread (largest minus smallest)."""
    rows = []
    for scene in scenes:
        found = [json.loads(p.read_text())["methods"] for r in runs
                 if (p := r / scene / "removal" / "metrics.json").is_file()]
        if len(found) < 2 or len(found) < len(runs):
            continue
        for name, v in found[0].items():
            if v.get("output") != "stage2" or not all(name in f for f in found):
                continue
            psnr = [f[name]["splits"]["eval"]["masked_psnr"] for f in found]
            ssim = [f[name]["splits"]["eval"]["box_ssim"] for f in found]
            rows.append([scene, role(scene), name, len(found), " / ".join(f"{x:.3f}" for x in psnr),
                         rounded(sum(psnr) / len(psnr), 3), rounded(max(psnr) - min(psnr), 3),
                         " / ".join(f"{x:.3f}" for x in ssim), rounded(max(ssim) - min(ssim), 3)])
    return rows


AIMS_COLUMNS = ["scene", "scenes' role", "baseline", "method's masked PSNR", "baseline's masked PSNR", "PSNR lead",
                "method's box SSIM", "baseline's box SSIM", "box SSIM lead", "spread (PSNR / box SSIM)", "aim", "met"]
#: The issue's aims for the method's stage two against each baseline's: ahead of (a), (b) and (c);
#: not behind (d) (only the box changed) by more than stage two's run-to-run spread.
AIM_BASELINES = {"per_frame": "ahead", "skip": "ahead", "unrectified": "ahead", "pca_box": "within spread"}


def aims_rows(results: Path, scenes: list[str], spread: list[list]) -> list[list]:
    """Per scene of ``results`` and baseline of :data:`AIM_BASELINES` with a stage two: the method's
    stage two against the baseline's at the held-out views (masked PSNR, box SSIM), the leads, the
    scene's measured run-to-run spread of the method's stage two (``spread``: :func:`spread_rows`;
    an unmeasured spread counts as 0) and whether the aim holds on both scores."""
    sc = {c: i for i, c in enumerate(SPREAD_COLUMNS)}
    rows = []
    for scene in scenes:
        p = results / scene / "removal" / "metrics.json"
        if not p.is_file():
            continue
        methods = json.loads(p.read_text())["methods"]
        me = methods.get(VARIANTS[METHOD].stage2_label)
        if me is None:
            continue
        sp = next((r for r in spread if r[sc["scene"]] == scene and r[sc["method"]] == VARIANTS[METHOD].stage2_label),
                  None)
        s_psnr, s_ssim = (sp[sc["masked PSNR spread"]], sp[sc["box SSIM spread"]]) if sp else (0.0, 0.0)
        for name, aim in AIM_BASELINES.items():
            b = methods.get(VARIANTS[name].stage2_label)
            if b is None:
                continue
            m_ev, b_ev = me["splits"]["eval"], b["splits"]["eval"]
            lead = m_ev["masked_psnr"] - b_ev["masked_psnr"]
            lead_ssim = m_ev["box_ssim"] - b_ev["box_ssim"]
            met = (lead > 0 and lead_ssim > 0) if aim == "ahead" else (lead >= -s_psnr and lead_ssim >= -s_ssim)
            rows.append([scene, role(scene), VARIANTS[name].stage2_label, rounded(m_ev["masked_psnr"], 2),
                         rounded(b_ev["masked_psnr"], 2), rounded(lead, 2), rounded(m_ev["box_ssim"], 3),
                         rounded(b_ev["box_ssim"], 3), rounded(lead_ssim, 3),
                         f"{s_psnr:.3f} / {s_ssim:.3f}" if sp else "not measured", aim, "yes" if met else "no"])
    return rows


def markdown(cols: list[str], rows: list[list]) -> str:
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    return "\n".join(out + ["| " + " | ".join("-" if c is None else str(c) for c in r) + " |" for r in rows])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="*", help="RESULTS:LABEL (the label names the run's fill)")
    ap.add_argument("--sweep", type=Path, action="append", default=[], help="a benchmarks/fill_sweep.py record")
    ap.add_argument("--spread", nargs="+", type=Path, metavar="RESULTS",
                    help="runs of one fill whose stage two differs only in its seed: each stage two's spread")
    ap.add_argument("--aims", type=Path, metavar="RESULTS",
                    help="a run whose method's stage two is set against each baseline's (the issue's aims)")
    ap.add_argument("--sims", choices=sorted(SIMS), default="ff", help="which family of sims the runs are")
    ap.add_argument("--scenes", nargs="*", help="the scenes shown (all of --sims' scenes by default)")
    ap.add_argument("--publish", metavar="ID")
    ap.add_argument("--made-by", action="append", default=[], help="a command that made the results (repeatable)")
    ap.add_argument("--note", action="append", default=[], help="a note on the runs (repeatable)")
    ap.add_argument("--title", default="The fill: painters, the carry by depth, stage two")
    ap.add_argument("--order", type=int, default=16, help="the record's place on the results page")
    ap.add_argument("--figure", action="append", default=[], metavar="FILE=CAPTION",
                    help="a picture in docs/results/ (benchmarks/fill_sheet.py) shown with the record (repeatable)")
    args = ap.parse_args()
    sims = SIMS[args.sims]
    args.scenes = args.scenes or list(sims["scenes"])
    runs = [(Path(r.split(":", 1)[0]), r.split(":", 1)[1] if ":" in r else Path(r).name) for r in args.results]
    rows = [r for scene in args.scenes for results, label in runs for r in scene_rows(results, label, scene)]
    sweep = [r for p in args.sweep for r in sweep_rows(p)]  # the tuned scenes: not filtered by --scenes
    tables = []
    if sweep:
        print(markdown(SWEEP_COLUMNS, sweep) + "\n")
        tables.append(table("Erased frames, every fill (benchmarks/fill_sweep.py: the erase step alone on the "
                            "run's inputs)", SWEEP_COLUMNS, sweep, group="scene",
                            digits={k: v for k, v in DIGITS.items() if k in SWEEP_COLUMNS},
                            best={"masked PSNR": "max", "box SSIM": "max", "texture distance": "min"}))
    if rows:
        print(markdown(COLUMNS, rows))
        tables.append(table("The method and its baselines per fill: erased frames (training frames) and stage "
                            "two (held-out views)", COLUMNS, rows,
                            digits={k: v for k, v in DIGITS.items() if k in COLUMNS}))
    spread = spread_rows(args.spread, args.scenes) if args.spread else []
    if spread:
        print("\n" + markdown(SPREAD_COLUMNS, spread))
        tables.append(table("Run-to-run spread of stage two (the same erased frames, stage two trained with "
                            "another seed in each run; held-out views)", SPREAD_COLUMNS, spread,
                            digits={"masked PSNR mean": 3, "masked PSNR spread": 3, "box SSIM spread": 3}))
    aims = aims_rows(args.aims, args.scenes, spread) if args.aims else []
    if aims:
        print("\n" + markdown(AIMS_COLUMNS, aims))
        tables.append(table(f"The method's stage two against each baseline's ({args.aims.name}; held-out views): "
                            "ahead of (a), (b) and (c) on both scores; not behind (d) by more than the method's "
                            "measured run-to-run spread (0 where not measured)", AIMS_COLUMNS, aims,
                            digits={"PSNR lead": 2, "box SSIM lead": 3}))
    if not args.publish:
        return 0
    if not tables:
        print("nothing to publish", file=sys.stderr)
        return 2
    first = runs[0][0] if runs else args.sweep[0].parent.parent
    code, date, host = run_provenance(first, checkout=True)
    here = shlex.join(["benchmarks/fill_tables.py", *sys.argv[1:]])
    rec = make_record(
        args.publish, args.title,
        sims["summary"] + " The fill of what no photo saw: a 2D painter (OpenCV Telea or shiftmap, or the patch "
        "painter, nerase.inpaint.patch) and where its painting goes (painted in each frame, or painted once "
        "in a few reference frames and carried to the others by depth). Texture ratio: the fill's gradient "
        "energy over the truth's where the truth is textured (0 a smear, 1 the truth's texture); its "
        "distance from 1 scores a smear and as much noise alike. Flicker: the change between consecutive "
        "frames through the true plane, against the truth's own. ff_bench and ff_bench_rgb are the scenes "
        "the fill's choices were made on; the others are reported.",
        [*args.made_by, here], tables,
        inputs=sims["inputs"],
        figures=[{"file": f.split("=", 1)[0], "caption": f.split("=", 1)[1] if "=" in f else ""} for f in args.figure],
        files=[str(p.resolve().relative_to((ROOT / "docs" / "results").resolve())) for p in args.sweep
               if p.resolve().is_relative_to((ROOT / "docs" / "results").resolve())],
        notes=args.note, order=args.order, base=ROOT, code=code, date=date, host=host)
    print(f"wrote {write_record(ROOT / 'docs' / 'results', rec)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
