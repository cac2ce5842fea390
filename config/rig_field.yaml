# The field on RGB-D captures whose colour camera is offset from the camera the poses describe:
# the demo's room as captured (config/sim/demo.yaml, exact poses) and by an RGB-D rig
# (config/sim/demo_rig.yaml: poses of the depth camera, photos 2.6 cm and 1 degree away), and the
# shared labelfusion capture (real RGB-D, 2 x 15 frames, every 4th held out). Stage one only, the
# same number of steps for every run (2000 of balanced, so that a loaded machine gives the same
# numbers), the training and held-out views scored by the render step:
#   .venv/bin/snakemake results_rig_field/{room,room_rig,labelfusion}/stage1/render_metrics.json \
#       --cores 2 --configfile config/rig_field.yaml
# config/rig_field_on.yaml learns the colour camera's offset (results_rig_field_on).
results: results_rig_field
datasets:
  - ../shared/data
scenes:
  demo:
    enabled: false
  room:
    simulate: config/sim/demo.yaml
    holdout: {every: 10, offset: 5}
    remove: false
  room_rig:
    simulate: config/sim/demo_rig.yaml
    holdout: {every: 10, offset: 5}
    remove: false
  labelfusion:
    sequence: masks
    depth: {scale: 1.0e-4, shift: 3}
    holdout: {every: 4}
    remove: false
field:
  preset: balanced
  max_steps: 2000
  max_time_s: 100000
  eval_every_s: 100000
  eval_max_views: 40
