"""Meshes from stage-one fields against the simulator's true surfaces (issue 17), and lego meshed.

    .venv/bin/python benchmarks/mesh_bench.py demo multi      # simulated: Chamfer against the truth
    .venv/bin/python benchmarks/mesh_bench.py lego            # ../shared/data/lego /4: picture, time

Each scene: a stage-one field trained with the balanced preset for ``--time`` seconds (the
simulated scenes with their sensor depth, as the pipeline trains them), then
:func:`nerase.steps.mesh.mesh_scene` with the config's mesh defaults. The truth of a simulated
scene is its exact depth maps (gt/depth) lifted to world points through the true cameras: the
surfaces the capture saw. Both sides are compared inside the meshed box only (the walls of the
room beyond it are not meshed): accuracy (mesh samples to the truth) and completeness (truth to
the mesh samples), mean and 95th percentile, in metres. Results: benchmarks/out/mesh_NAME/ and
benchmarks/out/mesh_bench.json.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from field_bench import prepare  # noqa: E402

from nerase.edit.mesh import chamfer, surface_samples  # noqa: E402
from nerase.field.train import make_config, train  # noqa: E402
from nerase.importers import import_scene  # noqa: E402
from nerase.io import describe_machine  # noqa: E402
from nerase.scene import Scene  # noqa: E402
from nerase.sim.render import simulate  # noqa: E402
from nerase.sim.spec import load_spec  # noqa: E402
from nerase.steps.mesh import mesh_scene  # noqa: E402

SAMPLES = 200_000


def sim_scene(name: str, work: Path) -> tuple[Scene, Path]:
    out = work / f"sim_{name}"
    if not (out / "scene" / "cameras.json").is_file():
        simulate(load_spec(ROOT / "config" / "sim" / f"{name}.yaml"), out / "capture", out / "gt", progress=False)
        import_scene(out / "capture", out / "scene", name, {})
    return Scene(out / "scene"), out / "gt"


def truth_points(gt: Path, stride: int = 2) -> np.ndarray:
    """World points of every true depth map (every ``stride``-th pixel), through the true cameras."""
    cams = json.loads((gt / "cameras.json").read_text())["frames"]
    pts = []
    for c in cams:
        z = np.load(gt / "depth" / f"{c['name']}.npy")[::stride, ::stride]
        v, u = np.mgrid[0 : c["height"] : stride, 0 : c["width"] : stride].astype(np.float64)
        ok = z > 0
        cam = np.stack([(u - c["cx"]) / c["fx"] * z, (v - c["cy"]) / c["fy"] * z, z], -1)[ok]
        c2w = np.asarray(c["c2w"], np.float64)
        pts.append(cam @ c2w[:3, :3].T + c2w[:3, 3])
    return np.concatenate(pts)


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(str(path))
    return np.asarray(m.vertices), np.asarray(m.triangles)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="+", choices=["demo", "multi", "lego"])
    ap.add_argument("--time", type=float, default=240.0, help="stage-one training seconds")
    ap.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "out" / "scenes")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    out_root = ROOT / "benchmarks" / "out"
    result_path = out_root / "mesh_bench.json"
    results = json.loads(result_path.read_text()) if result_path.is_file() else {}
    results["machine"] = describe_machine()
    for name in args.scenes:
        gt = None
        if name == "lego":
            scene = prepare("lego", args.work)
        else:
            scene, gt = sim_scene(name, args.work)
        ckpt = out_root / f"mesh_{name}_stage1.pt"
        cfg = make_config("balanced", max_time_s=args.time, threads=2)
        _, rep = train(scene, cfg, checkpoint=ckpt, progress=False)
        out = out_root / f"mesh_{name}"
        if out.exists():
            shutil.rmtree(out)
        t0 = time.perf_counter()
        report = mesh_scene(scene.root, ckpt, out, {}, threads=2)
        row = {"stage1_steps": rep["steps"], "stage1_heldout": rep["curve"][-1] if rep["curve"] else None,
               "mesh_seconds": time.perf_counter() - t0, "faces": report["faces"], "vertices": report["vertices"],
               "touches_border": report["touches_border"], "spacing_world": report["spacing_world"]}
        if gt is not None:
            verts, faces = read_mesh(out / "mesh.ply")
            truth = truth_points(gt)
            # only inside the meshed box (its corners in the normalized scene, mapped to the world)
            nfw = np.asarray(scene.meta["normalization"]["normalized_from_world"], np.float64)
            lo, hi = (np.asarray(b) for b in report["box"])
            tn = truth @ nfw[:3, :3].T + nfw[:3, 3]
            truth = truth[np.all((tn >= lo) & (tn <= hi), axis=1)]
            rng = np.random.default_rng(0)
            truth = truth[rng.choice(len(truth), size=min(SAMPLES, len(truth)), replace=False)]
            samples = surface_samples(verts, faces, SAMPLES, rng)
            row["chamfer_m"] = chamfer(samples, truth)
            row["truth_points"] = int(len(truth))
        results[name] = row
        print(name, json.dumps(row, indent=1))
    result_path.write_text(json.dumps(results, indent=2))
    print(f"wrote {result_path}")


if __name__ == "__main__":
    main()
