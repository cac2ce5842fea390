"""The editing tables from a pipeline run of config/edit_sims.yaml: meshes against the simulator's
true surfaces, and object isolation from 2, 3 and 4 views against the true boxes.

    snakemake --cores 2 --configfile config/config.yaml config/edit_sims.yaml
    .venv/bin/python benchmarks/edit_tables.py [--results results]

* **Mesh**: the pipeline's mesh rule (its time, from the rule's benchmark TSV), and meshes of the
  same stage-one field at several surface levels (``--opacities``: the opacity one march step
  reaches), each sampled by area against the points of the simulator's exact depth maps (every
  frame, through the true cameras: the surfaces the capture saw), both inside the meshed box
  only; accuracy (mesh to truth), completeness (truth to mesh), mean and 95th percentile, metres.
* **Isolation** (:func:`nerase.edit.isolate.isolate` on the pipeline's stage-one field, support
  plane and masks): 3D box IoU against the simulator's box of the object, from 2, 3 and 4 views,
  with the masks the mask step made from ONE click (shrunk back by its dilation, as the pipeline
  does) and with the simulator's true masks (perfect inputs), the seed's optimisation on and off;
  next to the NeRaser route (the removal geometry's box: the vote over every masked frame).

Writes benchmarks/out/edit_tables.json.

``--mesh RESULTS/SCENE ...`` measures the mesh levels on the given runs instead (any results folder
whose scene is simulated and has run the mesh rule), and ``--publish ID`` writes them as a record of
``docs/results/`` with each scene marked as one the level was tuned on (``--tuned``) or not:

    .venv/bin/python benchmarks/edit_tables.py --mesh results_sims_fill/phone_box --publish mesh_level
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from nerase.camera import lift_depth  # noqa: E402
from nerase.edit.isolate import IsolateConfig, box_in_normalized, isolate, pick_views  # noqa: E402
from nerase.edit.mesh import MeshConfig, chamfer, extract_mesh, mesh_box, surface_samples  # noqa: E402
from nerase.field.grid import load_checkpoint  # noqa: E402
from nerase.geometry.box import box_iou  # noqa: E402
from nerase.geometry.records import load_boxes, load_plane  # noqa: E402
from nerase.io import describe_machine, read_json  # noqa: E402
from nerase.publish import make_record, rounded, run_provenance, table, write_record  # noqa: E402
from nerase.scene import Scene, load_masks  # noqa: E402
from nerase.steps.geometry import field_depth, object_silhouettes  # noqa: E402

SAMPLES = 200_000
SIMULATED = {"demo": "box", "multi_box": "box"}


def truth_points(gt: Path, stride: int = 2) -> np.ndarray:
    """World points of every true depth map (every ``stride``-th pixel), through the true cameras."""
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    pts = []
    for c in cams:
        z = np.load(gt / "depth" / f"{c['name']}.npy")[::stride, ::stride]
        v, u = np.mgrid[0 : c["height"] : stride, 0 : c["width"] : stride].astype(np.float64)
        ok = z > 0
        K = np.array([[c["fx"], 0.0, c["cx"]], [0.0, c["fy"], c["cy"]], [0.0, 0.0, 1.0]])
        pts.append(lift_depth(z[ok], K, np.asarray(c["c2w"], np.float64), u[ok], v[ok]))
    return np.concatenate(pts)


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(str(path))
    return np.asarray(m.vertices), np.asarray(m.triangles)


def bench_seconds(tsv: Path) -> float:
    rows = list(csv.DictReader(open(tsv), delimiter="\t"))
    return float(rows[0]["s"])


def mesh_rows(res: Path, name: str, opacities: list[float]) -> dict:
    """The pipeline's mesh (its rule's time) and meshes of the same field at other surface levels,
    each against the truth where the scene is simulated."""
    rep = read_json(res / name / "mesh" / "mesh_report.json")
    out = {"rule": {"faces": rep["faces"], "opacity": rep["opacity"], "touches_border": rep["touches_border"],
                    "mesh_seconds": rep["seconds_total"],
                    "rule_seconds": bench_seconds(res / "benchmarks" / "mesh" / f"{name}.tsv")}, "levels": []}
    scene = Scene(res / name / "scene")
    fld, _ = load_checkpoint(res / name / "stage1" / "field.pt", threads=2)
    gt = res / "sim" / name / "gt"
    truth = None
    if gt.is_dir():
        truth = truth_points(gt)
        lo, hi = mesh_box(fld, "content")
        tn = (truth - scene.center) * scene.scale
        truth = truth[np.all((tn >= lo) & (tn <= hi), axis=1)]
        rng = np.random.default_rng(0)
        truth = truth[rng.choice(len(truth), size=min(SAMPLES, len(truth)), replace=False)]
    for opacity in opacities:
        t0 = time.perf_counter()
        try:
            m = extract_mesh(fld, MeshConfig(opacity=opacity))
        except ValueError as exc:
            out["levels"].append({"opacity": opacity, "error": str(exc)})
            continue
        row = {"opacity": opacity, "faces": m.info["faces"], "seconds": time.perf_counter() - t0}
        if truth is not None:
            verts = scene.to_world(m.vertices)
            row["chamfer_m"] = chamfer(surface_samples(verts, m.faces, SAMPLES, np.random.default_rng(0)), truth)
        out["levels"].append(row)
        print(name, row)
    return out


def isolation_rows(res: Path, name: str, obj: str, opacity: float) -> dict:
    scene = Scene(res / name / "scene").training()
    nfw = np.asarray(scene.meta["normalization"]["normalized_from_world"], np.float64)
    truth_rec = next(o for o in read_json(res / "sim" / name / "gt" / "scene.json")["objects"] if o["name"] == obj)
    truth = box_in_normalized(truth_rec["box"], nfw)
    plane = load_plane(res / name / "geometry" / "plane.json")
    ckpt = res / name / "stage1" / "field.pt"
    fld, _ = load_checkpoint(ckpt, threads=2)
    depth = field_depth(scene, ckpt)
    dil = read_json(res / name / "masks_report.json")["dilation_px"]
    click = object_silhouettes(load_masks(scene, res / name / "masks"), dil)
    true = load_masks(scene, res / "sim" / name / "gt" / "masks" / obj)
    sources = {"one click": {i: m for i, m in enumerate(click) if m is not None},
               "true masks": {i: m > 0 for i, m in enumerate(true) if m is not None}}
    out = {"neraser_route_all_frames": box_iou(load_boxes(res / name / "geometry" / "box.json")[0], truth), "rows": []}
    for label, masks in sources.items():
        for views, steps in ((2, 200), (3, 200), (4, 200), (3, 0)):
            chosen = pick_views(scene, masks, views)
            iso = isolate(fld, scene, masks, chosen, plane, depth, IsolateConfig(views=views, steps=steps, opacity=opacity))
            out["rows"].append({"masks": label, "views": views, "optimisation": steps > 0,
                                "iou": box_iou(iso.box, truth), "isolated": iso.info["isolated"],
                                "added": iso.info["added"], "removed": iso.info["removed"],
                                "seconds": iso.info["seconds"]})
            print(name, out["rows"][-1])
    return out


#: the scenes the mesh level (``mesh.opacity``) was chosen on (docs/results.md#older_mesh)
TUNED = ("demo", "multi_box")
MESH_COLUMNS = ["scene", "role", "the run's depth (not always the field's: see the notes)", "level", "faces", "accuracy mean (cm)", "accuracy p95 (cm)",
                "completeness mean (cm)", "completeness p95 (cm)", "Chamfer mean (cm)", "Chamfer p95 (cm)"]


def stage1_depth(run: Path) -> str:
    """The run's depth, as its removal scores record it (an estimate from photos is the geometry's and
    the masks', not the field's unless ``depth_supervision: on``)."""
    rec = run / "removal" / "metrics.json"
    return read_json(rec).get("inputs", {}).get("depth", "?") if rec.is_file() else "?"


def mesh_table_rows(runs: list[Path], opacities: list[float], tuned: set[str]) -> list[list]:
    rows = []
    for run in runs:
        head = [run.name, "tuned on" if run.name in tuned else "reported", stage1_depth(run)]
        for lv in mesh_rows(run.parent, run.name, opacities)["levels"]:
            if "error" in lv:  # no surface at this level: a row without numbers, the reason in the record's notes
                rows.append([*head, lv["opacity"], 0] + [None] * 6)
                continue
            if "chamfer_m" not in lv:
                raise SystemExit(f"{run}: no simulator truth (RESULTS/sim/SCENE/gt): nothing to score")
            cm = {k: rounded(100 * v, 1) for k, v in lv["chamfer_m"].items()}
            rows.append([*head, lv["opacity"], lv["faces"], cm["accuracy_mean"], cm["accuracy_p95"],
                         cm["completeness_mean"], cm["completeness_p95"], cm["chamfer_mean"], cm["chamfer_p95"]])
    return rows


def publish_mesh(args: argparse.Namespace) -> None:
    rows = mesh_table_rows(args.mesh, args.opacities, set(args.tuned))
    code, date, host = run_provenance(args.mesh[0].parent, checkout=True)
    here = shlex.join(["benchmarks/edit_tables.py", *sys.argv[1:]])
    scene, role, level, chamfer = (MESH_COLUMNS.index(c) for c in ("scene", "role", "level", "Chamfer mean (cm)"))
    default = MeshConfig().opacity
    best = []
    for run in args.mesh:
        mine = [r for r in rows if r[scene] == run.name]
        top = min((r for r in mine if r[chamfer] is not None), key=lambda r: r[chamfer])
        best.append(f"{run.name}: the lowest mean Chamfer at level {top[level]} ({top[chamfer]} cm); the default "
                    f"{default} gives {next((r[chamfer] for r in mine if r[level] == default), None)} cm")
    reported = [r for r in rows if r[role] == "reported"]
    for lv in args.opacities:
        ratios = []
        for run in {r[scene] for r in reported}:
            mine = [r[chamfer] for r in reported if r[scene] == run and r[chamfer] is not None]
            at_lv = next((r[chamfer] for r in reported if r[scene] == run and r[level] == lv), None)
            ratios.append(float("inf") if at_lv is None else at_lv / min(mine))
        best.append(f"Level {lv} on the reported scenes: mean Chamfer at most {max(ratios):.2f} times each "
                    f"scene's lowest (the worst case over {len(ratios)} scenes), "
                    f"{sum(r <= 1.0 for r in ratios)} of them at their lowest.")
    rec = make_record(
        args.publish, "The mesh level on scenes that did not choose it",
        "Meshes of each run's stage-one field at several surface levels (the opacity one march step reaches; "
        f"the default mesh.opacity is {default}, chosen on {', '.join(TUNED)}: older_mesh), sampled "
        "by area against the points of the simulator's exact depth maps through the true cameras, inside the "
        "meshed box; accuracy mesh to truth, completeness truth to mesh, Chamfer their mean.",
        [here], [table("Mesh levels against the simulator's surfaces", MESH_COLUMNS, rows, group="scene",
                       best={"Chamfer mean (cm)": "min"})],
        inputs={"perfect": [], "estimated": []}, notes=best + list(args.note), order=args.order,
        code=code, date=date, host=host)
    print(f"wrote {write_record(ROOT / 'docs' / 'results', rec)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=ROOT / "results")
    ap.add_argument("--opacities", type=float, nargs="+", default=[0.5, 0.2, 0.1, 0.05], help="mesh levels to measure")
    ap.add_argument("--isolate-opacity", type=float, default=IsolateConfig().opacity)
    ap.add_argument("--mesh", type=Path, nargs="+", metavar="RESULTS/SCENE", help="mesh levels on these runs only")
    ap.add_argument("--tuned", nargs="*", default=list(TUNED), help="the scenes the level was chosen on")
    ap.add_argument("--publish", metavar="ID", help="with --mesh: write the record docs/results/ID.json")
    ap.add_argument("--note", action="append", default=[], help="a note on the runs (repeatable)")
    ap.add_argument("--order", type=int, default=40, help="the record's place on the results page")
    args = ap.parse_args()
    if args.mesh:
        if args.publish:
            publish_mesh(args)
        else:
            for r in mesh_table_rows(args.mesh, args.opacities, set(args.tuned)):
                print(r)
        return
    if args.publish:
        raise SystemExit("--publish needs --mesh")
    res = args.results
    result = {"machine": describe_machine(), "mesh": {}, "isolation": {}, "isolate_opacity": args.isolate_opacity}
    for name in ("demo", "multi_box", "lego"):
        if (res / name / "mesh" / "mesh_report.json").is_file():
            result["mesh"][name] = mesh_rows(res, name, args.opacities)
    for name, obj in SIMULATED.items():
        if (res / name / "stage1" / "field.pt").is_file():
            result["isolation"][name] = isolation_rows(res, name, obj, args.isolate_opacity)
    out = ROOT / "benchmarks" / "out" / "edit_tables.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
