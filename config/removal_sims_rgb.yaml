# Captures without depth: the removal sims with their depth WITHHELD (RGB and the same
# poses only; the import never reads the depth maps), depth estimated from the photos:
#   .venv/bin/snakemake --cores 2 --configfile config/removal_sims_rgb.yaml
#   .venv/bin/python benchmarks/depth_tables.py results_rgb     # depth, geometry, mask and removal tables
# demo_sensor is the demo with its sensor depth at the same field budgets, for the side-by-side;
# demo_rgb_supervised is demo_rgb with the estimated depth supervising the stage-one field too;
# the other scenes' sensor-depth twins are config/removal_sims.yaml's (same budgets).
results: results_rgb
scenes:
  demo:
    enabled: false
  demo_sensor:
    simulate: config/sim/demo.yaml
    prompt: {frame: frame-000000, points: [[128, 95]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  demo_rgb:
    simulate: config/sim/demo.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[128, 95]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  demo_rgb_supervised:        # demo_rgb with the estimate supervising stage one too (off by default)
    simulate: config/sim/demo.yaml
    depth_source: estimated
    field: {depth_supervision: "on"}
    prompt: {frame: frame-000000, points: [[128, 95]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  multi_box_rgb:
    simulate: config/sim/multi.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[144, 78]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  grazing_rgb:
    simulate: config/sim/grazing.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[122, 93]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  tilted_far_rgb:
    simulate: config/sim/tilted_far.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[127, 84]], object: can}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  phone_box_rgb:
    simulate: config/sim/phone_box.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[140, 80]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
field:
  preset: balanced
  max_time_s: 120
removal:
  stage2: {max_time_s: 90}
  path: {frames: 24}
