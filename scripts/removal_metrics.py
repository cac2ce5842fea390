"""Snakemake entry point: removal metrics of every method against the true object-free views."""

import csv

from nerase.geometry.occupancy import load_masks
from nerase.geometry.pipeline import load_plane
from nerase.io import InputError, logged_step, write_json
from nerase.removal import load_images, removal_table
from nerase.scene import Scene

sm = snakemake  # noqa: F821 - provided by Snakemake
with logged_step(sm.log[0]) as log:
    scene = Scene(sm.input.scene)
    # the object's own masks (undilated truth of where it was) decide the scored region
    masks = load_masks(scene, sm.input.masks, strict=True)
    if sm.params.held_out:  # a real benchmark: the held-out frames are photos without the object
        idx = scene.indices("eval")
        if not idx:
            raise InputError(f"{sm.input.scene}: removal_truth held_out but the scene holds no frame out")
        scene, masks = scene.subset(idx), [masks[i] for i in idx]
    names = scene.names
    truth = load_images(f"{sm.input.truth}/{sm.params.truth}", names)
    methods = {}
    for label, folder in zip(sm.params.labels, sm.params.folders, strict=True):
        methods[label] = load_images(folder, names)
    plane = load_plane(f"{sm.input.geometry}/plane.json")
    pl = (plane["normal"], plane["offset"]) if plane else None
    rows, summary = removal_table(scene, truth, masks, methods, plane=pl)
    with open(sm.output.csv, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_json(sm.output.summary, {"methods": summary, "truth": f"{sm.input.truth}/{sm.params.truth}",
                                   "protocol": "held-out object-free photos" if sm.params.held_out else "simulator",
                                   "frames": names})
    for k, v in summary.items():
        log.info("%-22s PSNR %.2f  SSIM %.3f  masked PSNR %.2f  flicker %.4f", k, v["psnr"], v["ssim"],
                 v["masked_psnr"], v.get("flicker", float("nan")))
