"""Step ``colmap_accuracy``: the COLMAP fallback's poses against a scene's reference poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nerase.align import pose_errors
from nerase.colmap.model import reconstruction_to_cameras
from nerase.importers import read_raw
from nerase.io import InputError, describe_machine


def evaluate_against_reference(source: Path, fmt: str, options: dict, model_dir: Path, sfm_report: dict) -> dict:
    """Align the COLMAP model's cameras to the scene's own poses (matched by image file name)."""
    ref = {f.image.name: f for f in read_raw(source, fmt, options).frames}
    est = {Path(c["name"]).name: c for c in reconstruction_to_cameras(model_dir)}
    common = sorted(set(ref) & set(est))
    if len(common) < 3:
        raise InputError(f"{model_dir}: only {len(common)} images shared with the reference poses of {source}")
    errors = pose_errors(np.array([est[n]["c2w"] for n in common]), np.array([ref[n].c2w for n in common]))
    return {
        "source": str(source),
        "num_reference": len(ref),
        "num_registered": len(common),
        "unregistered": sorted(set(ref) - set(est)),
        "errors": errors,
        "focal_px": {"colmap": float(np.median([est[n]["K"][0][0] for n in common])),
                     "reference": float(np.median([ref[n].K[0, 0] for n in common]))},
        "image_size": [int(est[common[0]]["width"]), int(est[common[0]]["height"])],
        "sfm": {k: sfm_report.get(k) for k in ("timings", "num_images", "num_registered", "mean_reprojection_error",
                                               "num_points3d", "options", "threads")},
        "machine": describe_machine(),
    }
