"""One click on the SPIn-NeRF statue (../shared/data/statue; skipped when absent), photos alone:
depth estimated from the photos, the click lifted and propagated with it, scored against the
capture's own masks. The statue stands on a white plinth continuous with it in depth: the
pedestal split (nerase.masks.pedestal) must leave the plinth out, in the prompt frame and after."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_scene
from PIL import Image

from nerase.importers import import_scene
from nerase.scene import open_scene
from nerase.steps.depth import estimate_scene_depth
from nerase.steps.masks import scene_masks

pytestmark = pytest.mark.shared


def test_one_click_on_the_statue_leaves_its_plinth_out(tmp_path: Path, caplog) -> None:
    scene_dir, depth_dir = tmp_path / "scene", tmp_path / "depth"
    import_scene(shared_scene("statue"), scene_dir, "statue", {"downscale": 4, "holdout": {"every": 8}})
    estimate_scene_depth(scene_dir, depth_dir, tmp_path / "depth.png")
    # the click of config/photo_captures.yaml ([305, 275] at downscale 2), at downscale 4
    prompt = {"frame": "IMG_2708", "points": [[152, 137]]}
    with caplog.at_level(logging.INFO, logger="nerase.masks"):
        scene_masks(scene_dir, tmp_path / "masks", tmp_path / "masks.png", prompt, depth="estimated",
                    depth_dir=depth_dir)
    assert "depth region split (a pedestal" in caplog.text and "pedestal: of another colour" in caplog.text
    scene = open_scene(scene_dir, "estimated", depth_dir).training()
    ious = []
    for i, f in enumerate(scene.frames):
        ours = np.array(Image.open(tmp_path / "masks" / f"{f.name}.png")) > 0
        truth = scene.mask(i)
        ious.append((ours & truth).sum() / (ours | truth).sum())
    # measured: median 0.92 at downscale 2 (config/photo_captures.yaml); 0.59 with the plinth in
    assert np.median(ious) >= 0.85 and min(ious) >= 0.75, np.round(ious, 3)
