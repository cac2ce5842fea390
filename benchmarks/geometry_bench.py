"""Geometry benchmark: plane, object box and never-seen area on simulated scenes, against exact truth.

For each built-in spec (``config/sim/<name>.yaml``) the scene is simulated and imported once (cached
under ``benchmarks/out/geometry/<name>/``); then, for every object, with its TRUE masks from
``gt/masks/<obj>/`` and the SENSOR depth of the capture:

1. support points (:func:`sample_support_points`) and a robust plane (:func:`fit_plane`);
2. occupancy (:func:`vote_occupancy`, depth carving on) and its largest component;
3. the box (:func:`fit_box`, no margin);
4. the NSA (:func:`never_seen_area`), with the union of all objects' true masks (reported) and with
   the box alone (for comparison), and a picture over one frame.

Everything is compared in WORLD units with ``gt/scene.json``:

* plane: normal angle (deg); offset error ``|d - d_true|`` (normal signs aligned) of the planes in the
  normalized frame (origin at the scene centre), in metres, and the distance from the true plane's
  origin (under the object) to the fitted plane, both relative to the scene extent (the size of the
  normalized cube in world units, ``2 / scale``); targets 0.5 deg and 0.5 %. The raw difference of
  world offsets is reported too: far from the world origin (1e4 m) it mostly measures the normal
  error times that distance;
* box: exact 3D IoU with the true box; for round objects (cylinder, sphere), whose true box can be
  turned about the normal without changing the object, also the best IoU over that turn
  (``iou_sym``, the one checked); target 0.8;
* NSA: area relative error (target 15 %) and the fraction of true NSA cells whose centre lies inside
  the fitted polygons (target 0.95).

Prints a table and writes ``benchmarks/out/geometry_bench.json``. Run:
``.venv/bin/python benchmarks/geometry_bench.py [spec names...]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from nerase.geometry import (
    box_iou,
    draw_geometry,
    fit_box,
    fit_plane,
    never_seen_area,
    points_in_polygon,
    sample_support_points,
    vote_occupancy,
    write_ply,
)
from nerase.importers import import_scene
from nerase.io import write_json
from nerase.rays import Box
from nerase.scene import Scene, load_masks
from nerase.sim.render import simulate
from nerase.sim.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"
SPECS = ["demo", "multi", "tilted_far", "grazing", "small_object", "tall_object"]
TARGETS = {"normal_deg": 0.5, "offset_rel": 0.005, "iou": 0.8, "nsa_area_rel": 0.15, "nsa_inside": 0.95}
ROUND = {"cylinder", "sphere"}


def prepare(name: str) -> tuple[Scene, dict, Path]:
    """Simulate and import ``name`` unless already cached; return the scene, the truth and the folder."""
    folder = OUT / "geometry" / name
    if not (folder / "scene" / "cameras.json").exists():
        spec = load_spec(ROOT / "config" / "sim" / f"{name}.yaml")
        simulate(spec, folder / "capture", folder / "gt", progress=False)
        import_scene(folder / "capture", folder / "scene", name, {})
    with open(folder / "gt" / "scene.json") as fh:
        truth = json.load(fh)
    return Scene(folder / "scene"), truth, folder


def world_box(scene: Scene, box: Box) -> Box:
    return Box(scene.to_world(np.asarray(box.center)[None])[0], np.asarray(box.axes), np.asarray(box.half_extents) / scene.scale)


def true_box(obj: dict) -> Box:
    b = obj["box"]
    return Box(np.array(b["center"]), np.array(b["axes"]), np.array(b["half_extents"]))


def iou_about_normal(pred: Box, truth: Box, steps: int = 180) -> float:
    """The best IoU over turns of ``truth`` about its third axis (a quarter turn, as its footprint is square)."""
    best = 0.0
    a = np.asarray(truth.axes)
    for ang in np.linspace(0.0, np.pi / 2, steps, endpoint=False):
        c, s = np.cos(ang), np.sin(ang)
        rot = np.stack([c * a[0] + s * a[1], -s * a[0] + c * a[1], a[2]])
        best = max(best, box_iou(pred, Box(truth.center, rot, truth.half_extents)))
    return best


def nsa_metrics(scene: Scene, nsa, truth_nsa: dict, plane_true: dict, folder: Path) -> dict:
    raster = cv2.imread(str(folder / "gt" / truth_nsa["raster"]), cv2.IMREAD_GRAYSCALE) > 0
    g = truth_nsa["grid"]
    rr, cc = np.nonzero(raster)
    o, u, v = (np.asarray(g[k], dtype=np.float64) for k in ("origin", "u_axis", "v_axis"))
    centres = o + (cc[:, None] * u + rr[:, None] * v) * g["cell_size"]
    po, pu, pv = (np.asarray(plane_true[k], dtype=np.float64) for k in ("origin", "u_axis", "v_axis"))

    def plane_xy(p):
        return np.stack([(p - po) @ pu, (p - po) @ pv], axis=1)

    inside = np.zeros(len(centres), bool)
    for poly in nsa.polygons_3d:
        inside |= points_in_polygon(plane_xy(centres), plane_xy(scene.to_world(poly)))
    area = nsa.area / scene.scale**2
    true_area = float(truth_nsa["area_m2"])
    return {
        "area_m2": area,
        "true_area_m2": true_area,
        "area_rel_err": abs(area - true_area) / true_area if true_area > 0 else float("nan"),
        "true_inside": float(inside.mean()) if len(inside) else float("nan"),
        "truncated": nsa.truncated,
        "frames_with_polygon": len(nsa.frame_polygons),
    }


def run_object(scene: Scene, truth: dict, folder: Path, obj: dict, k: int, union: list) -> dict:
    name = obj["name"]
    masks = load_masks(scene, folder / "gt" / "masks" / name)
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    support = sample_support_points(scene, masks, "sensor")
    plane = fit_plane(support.points)
    cams = np.mean([f.c2w[:3, 3] for f in scene.frames], axis=0)
    plane = plane.oriented_toward(cams)
    t["plane_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = vote_occupancy(scene, masks, depth="sensor")
    t["occupancy_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = grid.largest_component()
    box = fit_box(grid.occupied_points, plane)
    t["box_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nsa = never_seen_area(scene, box, plane, masks=union)
    t["nsa_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    nsa_box = never_seen_area(scene, box, plane)
    t["nsa_box_only_s"] = time.perf_counter() - t0

    # plane, in world units. The offset is compared in the NORMALIZED frame (origin at the scene
    # centre), where the pipeline works: a raw world offset d is ill-conditioned far from the world
    # origin (at 1e4 m a normal error of 1e-6 rad moves d by 1 cm), so it is only reported.
    pt = truth["plane"]
    n_true = np.asarray(pt["normal"], dtype=np.float64)
    sign = 1.0 if plane.normal @ n_true >= 0 else -1.0
    n, d_norm = sign * plane.normal, sign * plane.offset
    d_norm_true = scene.scale * (float(pt["offset"]) + n_true @ scene.center)
    extent = 2.0 / scene.scale
    offset_err = abs(d_norm - d_norm_true) / scene.scale
    world_offset_diff = abs(d_norm / scene.scale - n @ scene.center - float(pt["offset"]))
    dist_origin = abs(float(plane.signed_distance(scene.to_normalized(np.asarray(pt["origin"])[None]))[0])) / scene.scale
    normal_deg = float(np.degrees(np.arccos(np.clip(n @ n_true, -1.0, 1.0))))

    wb, tb = world_box(scene, box), true_box(obj)
    iou = box_iou(wb, tb)
    iou_sym = iou_about_normal(wb, tb) if obj["shape"] in ROUND else iou

    res = {
        "object": name,
        "shape": obj["shape"],
        "support_points": len(support.points),
        "plane": {
            "normal_err_deg": normal_deg,
            "offset_err_m": offset_err,
            "offset_err_rel_extent": offset_err / extent,
            "origin_dist_m": dist_origin,
            "origin_dist_rel_extent": dist_origin / extent,
            "world_offset_diff_m": world_offset_diff,
            "inlier_fraction": plane.inlier_fraction,
            "inlier_rms_m": plane.inlier_residual / scene.scale,
        },
        "occupancy": {"resolution": list(grid.resolution), "voxel_m": grid.voxel / scene.scale,
                      "occupied": int(grid.occupied.sum()), "dropped_frames": len(grid.dropped_frames)},
        "box": {"iou": iou, "iou_sym": iou_sym, "half_extents_m": wb.half_extents.tolist(),
                "true_half_extents_m": tb.half_extents.tolist(),
                "center_err_m": float(np.linalg.norm(wb.center - tb.center))},
        "nsa": nsa_metrics(scene, nsa, truth["nsa"][k], pt, folder),
        "nsa_box_only": nsa_metrics(scene, nsa_box, truth["nsa"][k], pt, folder),
        "timing_s": t,
        "scene_extent_m": extent,
    }
    checks = {
        "normal": normal_deg <= TARGETS["normal_deg"],
        "offset": offset_err / extent <= TARGETS["offset_rel"],
        "iou": iou_sym >= TARGETS["iou"],
        "nsa_area": res["nsa"]["area_rel_err"] <= TARGETS["nsa_area_rel"],
        "nsa_inside": res["nsa"]["true_inside"] >= TARGETS["nsa_inside"],
    }
    res["pass"] = checks

    # picture over the frame that sees the object best (largest mask), and the occupied points
    sizes = [m.sum() if m is not None else -1 for m in masks]
    i = int(np.argmax(sizes))
    fr = scene.frames[i]
    draw_geometry(scene.image(i), fr.K, fr.c2w, plane, box, nsa, points=support.points[support.frame == i],
                  path=OUT / "geometry" / f"{scene.meta['scene']}_{name}.png", scale=3)
    write_ply(OUT / "geometry" / f"{scene.meta['scene']}_{name}_occupied.ply", scene.to_world(grid.occupied_points))
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="*", default=SPECS)
    args = ap.parse_args(argv)
    rows = []
    for name in args.specs:
        t0 = time.perf_counter()
        scene, truth, folder = prepare(name)
        prep = time.perf_counter() - t0
        per_object = [load_masks(scene, folder / "gt" / "masks" / o["name"]) for o in truth["objects"]]
        union = [np.any([m[i] for m in per_object], axis=0) for i in range(len(scene))]
        for k, obj in enumerate(truth["objects"]):
            r = run_object(scene, truth, folder, obj, k, union)
            r["scene"] = name
            r["prepare_s"] = prep
            rows.append(r)
            p, b, s = r["plane"], r["box"], r["nsa"]
            print(f"{name:13s} {r['object']:5s} normal {p['normal_err_deg']:.4f} deg  offset {100 * p['offset_err_rel_extent']:.4f} %"
                  f"  IoU {b['iou']:.3f} (sym {b['iou_sym']:.3f})  NSA area {100 * s['area_rel_err']:5.1f} % "
                  f"inside {s['true_inside']:.3f} (box only: {100 * r['nsa_box_only']['area_rel_err']:.0f} %, "
                  f"{r['nsa_box_only']['true_inside']:.3f})  time {sum(r['timing_s'].values()):.1f} s"
                  f"  {'ok' if all(r['pass'].values()) else 'MISS ' + ','.join(k for k, v in r['pass'].items() if not v)}",
                  flush=True)
    write_json(OUT / "geometry_bench.json", {"targets": TARGETS, "results": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
