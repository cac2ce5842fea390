"""Step ``colmap_sfm``: the COLMAP fallback, poses for a capture that brings none (or to measure its own).

Runs :func:`nerase.colmap.sfm.run_sfm` in a work folder beside the output, moves the model into
place whole (a killed run leaves no half model) and writes the timings report.
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

from nerase.colmap.sfm import run_sfm
from nerase.importers import sfm_image_dir
from nerase.io import write_json


def colmap_fallback(source: str | Path, fmt: str, out_model: str | Path, timings_json: str | Path, options: dict,
                    threads: int, seed: int, logger: logging.Logger, scene_options: dict | None = None) -> dict:
    """Structure from motion on the images of ``source`` (a capture of format ``fmt``) with the
    config's ``colmap`` ``options``, on the photos the import reads (``scene_options``: the
    scene's import options, e.g. ``image_folder``); the model (text) goes to ``out_model``, the
    report to ``timings_json``, which it also returns."""
    out_model = Path(out_model)
    work = out_model.parent / "work"
    image_dir = sfm_image_dir(Path(source), fmt, scene_options)
    logger.info("COLMAP fallback on %s with %s", image_dir, options)
    result = run_sfm(
        image_dir,
        work,
        camera_model=options["camera_model"],
        single_camera=options["single_camera"],
        matcher=options["matcher"],
        max_image_size=options["max_image_size"],
        refine_principal_point=options["refine_principal_point"],
        num_threads=threads,
        seed=seed,
        logger=logger,
    )
    if out_model.exists():
        shutil.rmtree(out_model)
    os.replace(result.model_dir, out_model)
    shutil.rmtree(work, ignore_errors=True)
    report = result.to_dict()
    report.update(model_dir=str(out_model), image_dir=str(image_dir), options=options, threads=threads)
    write_json(timings_json, report)
    logger.info(
        "registered %d of %d images in %.1f s", result.num_registered, result.num_images, result.timings["total_s"]
    )
    return report
