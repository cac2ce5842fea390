"""NeRF This! boosting against its control: checkpoint tables, held-out accuracy, time.

    .venv/bin/python benchmarks/boost_bench.py fox        # fox /8 (field_bench's protocol), stage one 300 s
    .venv/bin/python benchmarks/boost_bench.py one_side   # config/sim/one_side.yaml: a 90 degree arc
    .venv/bin/python benchmarks/boost_bench.py statue     # the shared statue or labelfusion, as field_bench imports them
    .venv/bin/python benchmarks/boost_bench.py border     # any config/sim/NAME.yaml (border: a partial arc)

Each: a stage-one field trained with the balanced preset for ``--stage1`` seconds, then
:func:`nerase.steps.boost.boost_scene` with the config's boost defaults (``--set key=value`` for
others, ``walk.step=0.3`` for nested keys): the boosted run and the control (the same field trained
as many steps on the photos alone). A shared capture scores its held-out photos (fox's 7); a
simulated scene also scores every walked evaluation view against the simulator's truth rendered at its pose
(:func:`nerase.sim.render.render_views`). Everything lands in benchmarks/out/boost_NAME/ (the boost
folder) and benchmarks/out/boost_NAME.json.

``--equal-time`` also trains the control from the same start for as many seconds as the boosted run
spent training and making its targets (its checkpoints and held-out scoring are off the clock in
both), and scores its held-out photos: the comparison at equal time, not only at equal steps. Run
it on an otherwise idle machine: it is a time budget.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from field_bench import SCENES, prepare  # noqa: E402

from nerase.boost.loop import continuation_config  # noqa: E402
from nerase.field.config import make_config  # noqa: E402
from nerase.field.evaluate import evaluate  # noqa: E402
from nerase.field.train import train  # noqa: E402
from nerase.importers import import_scene  # noqa: E402
from nerase.io import describe_machine  # noqa: E402
from nerase.metrics import psnr, ssim  # noqa: E402
from nerase.scene import Scene  # noqa: E402
from nerase.sim.render import render_views, simulate  # noqa: E402
from nerase.sim.spec import load_spec  # noqa: E402
from nerase.steps.boost import boost_config, boost_scene, start_field  # noqa: E402

PAPER = "NeRF This! Table 1, frame 4: accumulation ratio 0.819 before boosting, 0.971 after"


SIMS = sorted(p.stem for p in (ROOT / "config" / "sim").glob("*.yaml"))


def sim_scene(work: Path, name: str = "one_side") -> tuple[Scene, dict]:
    spec = load_spec(ROOT / "config" / "sim" / f"{name}.yaml")
    out = work / name
    if not (out / "scene" / "cameras.json").is_file():
        simulate(spec, out / "capture", out / "gt", progress=False)
        import_scene(out / "capture", out / "scene", name, {"holdout": {"every": 5, "offset": 2}})
    return Scene(out / "scene"), spec


def parse_sets(pairs: list[str]) -> dict:
    opts: dict = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        head, _, tail = key.partition(".")
        target = opts.setdefault(head, {}) if tail else opts
        target[tail or head] = yaml.safe_load(value)
    return opts


def table(rows: list[dict]) -> dict:
    """{run: {view: {step: ratio}}} from the checkpoint rows."""
    out: dict = {}
    for r in rows:
        out.setdefault(r["run"], {}).setdefault(r["view"], {})[int(r["step"])] = float(r["ratio"])
    return out


def walked_truth(out_dir: Path, scene: Scene, spec: dict) -> dict:
    """PSNR / SSIM of the walked evaluation views (boosted and control renders) against the truth."""
    cams = json.loads((out_dir / "cameras.json").read_text())["walks"]
    evals = [c for c in cams if c["role"] == "eval" and c["c2w_world"] is not None]
    truth = render_views(spec, [np.asarray(c["c2w_world"]) for c in evals])
    # check the pose chain on a capture frame: the truth at its own pose is its photo
    f0 = scene.frames[0]
    own = render_views(spec, [np.asarray(f0.c2w_world)])[0]["rgb"]
    res = {"pose_check_psnr": psnr(own.astype(np.float32) / 255, scene.image(0).astype(np.float32) / 255), "views": {}}
    for run in ("boosted", "control"):
        ps, ss = [], []
        for c, t in zip(evals, truth, strict=True):
            img = np.asarray(Image.open(out_dir / "renders" / run / "rgb" / f"{c['name']}.png"), np.float32) / 255
            gt = t["rgb"].astype(np.float32) / 255
            ps.append(psnr(img, gt))
            ss.append(ssim(img, gt))
            res["views"].setdefault(c["name"], {})[run] = ps[-1]
        res[run] = {"psnr": float(np.mean(ps)), "ssim": float(np.mean(ss))}
    return res


def equal_time_control(scene: Scene, ckpt: Path, opts: dict, boosted: dict) -> dict:
    """The control trained from ``ckpt`` for the boosted run's training plus target-making seconds;
    its held-out PSNR / SSIM then."""
    seconds = boosted["train_time_s"] + boosted["seconds_per_update"] * boosted["updates"]
    start, train_cfg, _ = start_field(ckpt, "cpu", 2)
    cont = continuation_config(train_cfg, boost_config(opts)[0], start.n)
    cont.max_steps, cont.max_time_s = 10**7, seconds
    fld, rep = train(scene, cont, progress=False, init=start)
    return {"seconds": seconds, "steps": rep["steps"], "train_time_s": rep["train_time_s"],
            **evaluate(fld, scene, scene.indices("eval"), cont)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    real = [n for n in SCENES if n != "lego"]  # lego's background is empty: no walked view to boost
    ap.add_argument("scene", choices=[*real, *SIMS],
                    help=f"{', '.join(real)} (the shared captures), or a simulated scene (config/sim/NAME.yaml)")
    ap.add_argument("--stage1", type=float, default=300.0, help="stage-one training seconds (balanced preset)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="boost options")
    ap.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "out" / "scenes")
    ap.add_argument("--name", default=None, help="output name (default: the scene's)")
    ap.add_argument("--start", type=Path, default=None, help="a stage-one checkpoint to start from (no training)")
    ap.add_argument("--equal-time", action="store_true", help="also the control at the boosted run's seconds")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    name = args.name or args.scene
    out_root = ROOT / "benchmarks" / "out"
    spec = None
    if args.scene in SCENES:
        scene = prepare(args.scene, args.work)
    else:
        scene, spec = sim_scene(args.work, args.scene)
    ckpt = args.start or out_root / f"boost_{name}_stage1.pt"
    t0 = time.perf_counter()
    stage1 = {"train_time_s": None, "steps": None, "curve": [], "checkpoint": str(ckpt)}
    if args.start is None:
        cfg = make_config("balanced", max_time_s=args.stage1, eval_max_views=1000, threads=2)
        _, stage1 = train(scene, cfg, checkpoint=ckpt, progress=False)
    stage1_s = time.perf_counter() - t0
    opts = parse_sets(args.set)
    out_dir = out_root / f"boost_{name}"
    if out_dir.exists():
        shutil.rmtree(out_dir)
    t0 = time.perf_counter()
    report = boost_scene(scene.root, ckpt, out_dir, opts, seed=0, device="cpu", threads=2, progress=False)
    boost_s = time.perf_counter() - t0
    rows = [dict(r) for r in csv.DictReader(open(out_dir / "checkpoints.csv"))]
    result = {
        "scene": args.scene,
        "machine": describe_machine(),
        "stage1": {"seconds": stage1_s, "train_time_s": stage1["train_time_s"], "steps": stage1["steps"],
                   "heldout": stage1["curve"][-1] if stage1["curve"] else None},
        "boost_seconds": boost_s,
        "boost": report,
        "table": table(rows),
        "paper": PAPER,
    }
    if spec is not None:
        result["walked_truth"] = walked_truth(out_dir, scene, spec)
    if args.equal_time:
        result["control_equal_time"] = equal_time_control(scene, ckpt, opts, report["runs"]["boosted"])
    path = out_root / f"boost_{name}.json"
    path.write_text(json.dumps(result, indent=2, default=float))
    for run, r in report["runs"].items():
        print(f"{run}: ratio {r['ratio_start_mean']:.4f} -> {r['ratio_end_mean']:.4f} (min {r['ratio_end_min']:.4f}); "
              f"held out {r['heldout_start']} -> {r['heldout_end']}; {r['seconds_per_step']:.3f} s/step, "
              f"{r['hook_time_s']:.0f} s hook")
    if "walked_truth" in result:
        wt = result["walked_truth"]
        print(f"walked views against the truth: boosted {wt['boosted']}, control {wt['control']} "
              f"(pose check {wt['pose_check_psnr']:.1f} dB)")
    if "control_equal_time" in result:
        et = result["control_equal_time"]
        print(f"control at the boosted run's {et['seconds']:.0f} s: {et['steps']} steps, held out {et['psnr']:.2f} dB / "
              f"{et['ssim']:.3f}")
    print(f"stage one {stage1_s:.0f} s, boost {boost_s:.0f} s; wrote {path}")


if __name__ == "__main__":
    main()
