# nerase configuration. Validated against config/schemas/config.schema.yaml at start-up.
# Point the pipeline at your own captures with `datasets:` (every sub-folder is a scene) and/or
# list scenes under `scenes:` with per-scene options (see config/schemas/scene.schema.yaml).
results: results
seed: 0
device: auto

# Folders whose every sub-folder (or Polycam .zip) is one scene, its format detected from its files.
datasets: []

# Options applied to every scene unless the scene sets its own.
defaults:
  downscale: 1

scenes:
  # The built-in demo: a simulated capture (60 frames, 256x192) with exact ground truth.
  demo:
    simulate: config/sim/demo.yaml
    # one click on the box in the first frame; the mask step propagates it to every frame
    prompt: {frame: frame-000000, points: [[128, 95]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}   # 6 views held out of every step: the accuracy curve and scoring
    mesh: true                        # the stage-one field's coloured mesh (results/demo/mesh)
    isolate: true                     # the box isolated in 3D from 3 views' masks (results/demo/isolate)
    edits:                            # the box moved in the field, scored against the simulator (results/demo/edit)
      - {name: move, kind: move, offset: [0.25, 0.12, 0.0]}

# Radiance field training (stage one and two): a preset plus any knob of
# config/schemas/field.schema.yaml. balanced is a 5-minute budget; the demo trains 4 minutes
# so that the whole chain (both stages) stays within 15 minutes on 2 cores.
field:
  preset: balanced
  max_time_s: 240

# Erasing the object: NSA inpainting, stage two, and the baselines scored next to it
# (see the removal section of config/schemas/config.schema.yaml).
removal:
  inpaint: {method: telea, radius: 5, box_margin: auto}
  shadows: {remove: true}  # the removed objects' cast shadows lifted from the photos (every variant)
  stage2: {max_time_s: 180}
  baselines: [per_frame, skip, unrectified, pca_box]  # (a) to (d) of the removal table; (e) rest_per_frame with rest: carry

# The accumulation maps of every render set (stage one, stage two, the novel paths): the share of
# pixels with opacity >= threshold per view, and the mean opacity (results/{scene}/accumulation/).
accumulation: {threshold: 0.5}

colmap:
  matcher: exhaustive
  camera_model: OPENCV
  max_image_size: 1600
  single_camera: true
  refine_principal_point: false
