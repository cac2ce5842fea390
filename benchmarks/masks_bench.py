"""Object-mask benchmark: one automatic click per object, first frame + propagation vs truth.

    .venv/bin/python benchmarks/masks_bench.py                 # all built-in sim scenes + shared data
    .venv/bin/python benchmarks/masks_bench.py demo multi      # some scenes only
    .venv/bin/python benchmarks/masks_bench.py --rebuild       # re-simulate the sim scenes

Simulator scenes (``config/sim/NAME.yaml``) are simulated and imported into
``benchmarks/out/masks/NAME/{capture,gt,scene}`` once. For every object of the spec, the prompt is
ONE click in the first frame where the object covers at least 20 pixels: the most interior pixel
of its true mask (distance-transform maximum). The truth is ``gt/masks/<object>/``, undistorted
like the capture's images when the lens_distortion effect is on. Each object runs three times: with
depth (method ``auto``, i.e. ``depth``), without (``flow``, first frame from colour alone, then
re-anchored on the poses: ``no depth``) and flow without re-anchoring (``flow only``).

Shared real data (``../shared/data``, skipped when absent): ``statue`` (imported with
``{"downscale": 2}``, no depth: flow) and ``labelfusion`` (``{"sequence": "masks", "depth":
{"scale": 1e-4, "shift": 3}}``), with the click from the distance-transform maximum of the given
first-frame mask, compared with the given masks; each also runs from the given first mask
(``provided``), which measures the propagation alone.

``--pedestal``: the pedestal split's report instead. Each object of the given sims (default
:data:`PEDESTAL_SCENES`) runs with depth twice, the split as it is and the split off (the
depth region kept whole), with what the split decided in the first frame and why; the pedestal
sim (a bronze figure on a stone plinth) is where it should split, the others where it should not.
``--publish ID`` writes the table as ``docs/results/ID.json`` with each scene marked as one the
thresholds were set on (:data:`PEDESTAL_TUNED`) or not.

IoU is over the frames where the true mask is not empty; ``false_pos`` counts frames with an empty
truth but a non-empty mask. Time per frame is the wall time of first frame + propagation divided by
the number of frames (2 CPU threads for OpenCV). Results: a table on stdout, the JSON in
``benchmarks/out/masks_bench.json`` and a contact sheet per run in ``benchmarks/out/masks/``.
"""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import shutil
import sys
import time
from pathlib import Path
from unittest import mock

import cv2
import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.importers import import_scene  # noqa: E402
from nerase.io import InputError, write_json  # noqa: E402
from nerase.io import describe_machine as machine  # noqa: E402
from nerase.masks import contact_sheet, first_frame, object_masks  # noqa: E402
from nerase.masks.pedestal import PedestalSplit  # noqa: E402
from nerase.publish import make_record, rounded, write_record  # noqa: E402
from nerase.publish import table as record_table  # noqa: E402
from nerase.scene import Scene  # noqa: E402
from nerase.sim.render import simulate  # noqa: E402
from nerase.sim.spec import load_spec  # noqa: E402

SHARED = ROOT.parent / "shared" / "data"
OUT = ROOT / "benchmarks" / "out"
WORK = OUT / "masks"
SIM = ["demo", "multi", "effects", "border", "small_object", "plain_support", "tall_object", "grazing", "tilted_far",
       "pedestal", "phone_box", "wall_plaque"]
#: the scenes the pedestal split's thresholds were set on (nerase.masks.pedestal's measurements: the
#: SPIn-NeRF statue, the multi scene's ball, the demo's and multi's box faces) and the scenes of its
#: report (--pedestal): the pedestal sim, where it should split, and sims where it should not
PEDESTAL_TUNED = ("statue", "demo", "multi")
PEDESTAL_SCENES = ["demo", "multi", "pedestal", "phone_box", "grazing", "tilted_far", "tall_object", "wall_plaque"]
REAL = {
    "statue": {"downscale": 2},
    "labelfusion": {"sequence": "masks", "depth": {"scale": 1e-4, "shift": 3}},
}
MIN_PROMPT_PX = 20


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else float(np.count_nonzero(a & b) / union)


def interior_click(mask: np.ndarray) -> list[int]:
    """The mask's most interior pixel (maximum of the distance to its outside)."""
    d = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    v, u = np.unravel_index(int(np.argmax(d)), d.shape)
    return [int(u), int(v)]


def build_sim(name: str, rebuild: bool) -> Path:
    root = WORK / name
    if rebuild and root.exists():
        shutil.rmtree(root)
    if not (root / "scene" / "cameras.json").is_file():
        spec = load_spec(ROOT / "config" / "sim" / f"{name}.yaml")
        simulate(spec, root / "capture", root / "gt", progress=False)
        import_scene(root / "capture", root / "scene", name, {})
    return root


def sim_truth(root: Path, scene: Scene, obj: str) -> list[np.ndarray]:
    """gt/masks/<obj>/ per frame, undistorted like the images when the capture has lens distortion."""
    intr = json.loads((root / "capture" / "intrinsics.json").read_text())
    maps = None
    if "k1" in intr:
        K = np.array([[intr["fx"], 0, intr["cx"]], [0, intr["fy"], intr["cy"]], [0, 0, 1]], np.float64)
        dist = np.array([intr[k] for k in ("k1", "k2", "p1", "p2", "k3")], np.float64)
        maps = cv2.initUndistortRectifyMap(K, dist, None, K, (intr["width"], intr["height"]), cv2.CV_32FC1)
    out = []
    for name in scene.names:
        m = np.asarray(Image.open(root / "gt" / "masks" / obj / f"{name}.png"))
        if maps is not None:
            m = cv2.remap(m, maps[0], maps[1], cv2.INTER_NEAREST)
        out.append(m > 0)
    return out


def evaluate(scene: Scene, truth: list[np.ndarray], prompt: dict, method: str, sheet: Path, reanchor: bool = True) -> dict:
    t0 = time.perf_counter()
    try:
        res = object_masks(scene, prompt, method=method, reanchor=reanchor)
    except InputError as exc:
        return {"error": str(exc)}
    seconds = time.perf_counter() - t0
    ious = [iou(m, g) for m, g in zip(res.masks, truth, strict=True) if g.any()]
    false_pos = sum(1 for m, g in zip(res.masks, truth, strict=True) if not g.any() and m.any())
    p = res.prompt
    contact_sheet([scene.image(i) for i in range(len(scene))], res.masks, scene.names, sheet, cols=10, thumb_width=128)
    return {
        "method": res.method,
        "prompt": {"frame": p.frame, "kind": p.kind, "points": p.points.tolist()},
        "first_iou": iou(res.first, truth[p.index]),
        "median_iou": float(np.median(ious)),
        "worst_iou": float(np.min(ious)),
        "mean_iou": float(np.mean(ious)),
        "worst_frame": scene.names[[i for i, g in enumerate(truth) if g.any()][int(np.argmin(ious))]],
        "frames_scored": len(ious),
        "false_pos": false_pos,
        "s_per_frame": seconds / len(scene),
        "frames": len(scene),
        "size": [scene.frames[0].width, scene.frames[0].height],
        "sheet": str(sheet.relative_to(ROOT)),
    }


def sim_prompts(name: str, rebuild: bool):
    """The sim's scene, and per object its true masks and ONE click (the most interior pixel of its
    true mask in the first frame it covers :data:`MIN_PROMPT_PX` pixels or more)."""
    root = build_sim(name, rebuild)
    scene = Scene(root / "scene")
    objects = [o["name"] for o in json.loads((root / "capture" / "objects.json").read_text())]
    for obj in objects:
        truth = sim_truth(root, scene, obj)
        first = next((i for i, g in enumerate(truth) if np.count_nonzero(g) >= MIN_PROMPT_PX), None)
        if first is not None:
            yield root, scene, obj, truth, {"frame": scene.names[first], "points": [interior_click(truth[first])],
                                            "object": obj}


def run_sim(name: str, rebuild: bool) -> list[dict]:
    rows = []
    for root, scene, obj, truth, prompt in sim_prompts(name, rebuild):
        for method, reanchor, run in (("auto", True, "depth"), ("flow", True, "no depth"), ("flow", False, "flow only")):
            r = evaluate(scene, truth, prompt, method, root / f"sheet_{obj}_{run.replace(' ', '_')}.png", reanchor)
            rows.append({"scene": name, "object": obj, "input": "click", "run": run, **r})
    return rows


def run_pedestal(name: str, rebuild: bool) -> list[dict]:
    """Each object with depth, the pedestal split as it is and off; what it decided, and why."""
    real = first_frame.split_pedestal
    rows = []
    for root, scene, obj, truth, prompt in sim_prompts(name, rebuild):
        decided: list[PedestalSplit] = []

        def recorded(*a, _decided=decided, **k):
            _decided.append(real(*a, **k))
            return _decided[-1]

        with mock.patch.object(first_frame, "split_pedestal", recorded):
            on = evaluate(scene, truth, prompt, "auto", root / f"sheet_{obj}_pedestal_on.png")
        with mock.patch.object(first_frame, "split_pedestal", lambda image, region, *a, **k: PedestalSplit(
                region, False, "the split off")):
            off = evaluate(scene, truth, prompt, "auto", root / f"sheet_{obj}_pedestal_off.png")
        rows.append({"scene": name, "object": obj, "split": bool(decided and decided[0].split),
                     "reason": decided[0].reason if decided else "no depth region (the split never ran)",
                     "on": on, "off": off})
        print(name, obj, rows[-1]["split"], rows[-1]["reason"], on.get("median_iou"), off.get("median_iou"),
              file=sys.stderr, flush=True)
    return rows


PEDESTAL_COLUMNS = ["scene", "role", "object", "split in the first frame", "why", "median IoU, split as it is",
                    "median IoU, split off", "worst IoU, split as it is", "worst IoU, split off"]


def publish_pedestal(rid: str, rows: list[dict], notes: list[str]) -> Path:
    out = [[r["scene"], "tuned on" if r["scene"] in PEDESTAL_TUNED else "reported", r["object"],
            "yes" if r["split"] else "no", r["reason"], rounded(r["on"].get("median_iou"), 3),
            rounded(r["off"].get("median_iou"), 3), rounded(r["on"].get("worst_iou"), 3),
            rounded(r["off"].get("worst_iou"), 3)] for r in rows]
    rec = make_record(
        rid, "The pedestal split on scenes that did not set its thresholds",
        "One click (the most interior pixel of the object's true mask in the first frame it covers 20 pixels "
        "or more) per object of each sim, masks with the simulator's exact depth, the pedestal split "
        "(nerase.masks.pedestal) as it is and off (the depth region kept whole); median and worst IoU over the "
        "frames against the simulator's true masks of the clicked object. The thresholds were set on the "
        f"SPIn-NeRF statue and on the measurements of {', '.join(PEDESTAL_TUNED[1:])} its docstring names.",
        [shlex.join(["benchmarks/masks_bench.py", *sys.argv[1:]])],
        [record_table("The split's decision and the masks with it and without it", PEDESTAL_COLUMNS, out,
                      group="scene")],
        inputs={"perfect": ["depth", "poses"], "estimated": ["masks"]}, notes=notes, order=45)
    return write_record(ROOT / "docs" / "results", rec)


def run_real(name: str) -> list[dict]:
    if not (SHARED / name).is_dir():
        logging.warning("shared data %s absent: skipped", SHARED / name)
        return []
    out = WORK / name / "scene"
    if not (out / "cameras.json").is_file():
        import_scene(SHARED / name, out, name, REAL[name])
    scene = Scene(out)
    truth = [scene.mask(i) for i in range(len(scene))]
    rows = []
    for kind, prompt in [
        ("click", {"frame": scene.names[0], "points": [interior_click(truth[0])]}),
        ("provided", {"frame": scene.names[0], "provided": True}),
    ]:
        for reanchor, run in ((True, "auto"), (False, "flow only")):
            r = evaluate(scene, truth, prompt, "auto", WORK / name / f"sheet_{kind}_{run.replace(' ', '_')}.png", reanchor)
            rows.append({"scene": name, "object": "given", "input": kind, "run": run, **r})
    return rows


def table(rows: list[dict]) -> str:
    head = f"{'scene':14s} {'object':7s} {'input':8s} {'run':8s} {'method':6s} {'first':>6s} {'median':>7s} {'worst':>6s} {'mean':>6s} {'fp':>3s} {'ms/frame':>8s}"
    lines = [head, "-" * len(head)]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['scene']:14s} {r['object']:7s} {r['input']:8s} {r['run']:8s} error: {r['error']}")
            continue
        lines.append(
            f"{r['scene']:14s} {r['object']:7s} {r['input']:8s} {r['run']:8s} {r['method']:6s} {r['first_iou']:6.3f} "
            f"{r['median_iou']:7.3f} {r['worst_iou']:6.3f} {r['mean_iou']:6.3f} {r['false_pos']:3d} {1000 * r['s_per_frame']:8.0f}"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="*", help=f"subset of {', '.join(SIM + list(REAL))}")
    ap.add_argument("--rebuild", action="store_true", help="re-simulate and re-import the sim scenes")
    ap.add_argument("--pedestal", action="store_true", help="the pedestal split's report (see the docstring)")
    ap.add_argument("--publish", metavar="ID", help="with --pedestal: write docs/results/ID.json")
    ap.add_argument("--note", action="append", default=[], help="a note on the run (repeatable, with --publish)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    cv2.setNumThreads(2)
    if args.pedestal:
        unknown = sorted(set(args.scenes) - set(SIM))
        if unknown:
            ap.error(f"unknown sim scene(s) {', '.join(unknown)}")
        rows = [r for name in args.scenes or PEDESTAL_SCENES for r in run_pedestal(name, args.rebuild)]
        write_json(OUT / "masks_pedestal.json", {"machine": machine(), "rows": rows})
        if args.publish:
            print(f"wrote {publish_pedestal(args.publish, rows, args.note)}")
        return
    if args.publish:
        ap.error("--publish needs --pedestal")
    wanted = args.scenes or SIM + list(REAL)
    unknown = sorted(set(wanted) - set(SIM) - set(REAL))
    if unknown:
        ap.error(f"unknown scene(s) {', '.join(unknown)}")
    rows: list[dict] = []
    for name in wanted:
        rows += run_sim(name, args.rebuild) if name in SIM else run_real(name)
        print(f"{name}: done", file=sys.stderr, flush=True)
    print(table(rows))
    path = OUT / "masks_bench.json"
    write_json(path, {"machine": machine(), "rows": rows})
    print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
