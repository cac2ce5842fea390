# The editing measurements: meshes, isolation and edits on the demo (an isolated object) and the
# multi-object scene (a box among a can and a ball), lego meshed. The removal chain runs its full
# method only (the edits start from its stage-two field).
#   snakemake --cores 2 --configfile config/config.yaml config/edit_sims.yaml
#   .venv/bin/python benchmarks/edit_tables.py     # Chamfer, isolation IoU, from results/
#   .venv/bin/python benchmarks/edit_sheet.py --scene demo   # the edits' table and pictures
removal: {baselines: []}
scenes:
  demo:
    edits:
      - {name: move, kind: move, offset: [0.25, 0.12, 0.0]}
      - {name: rotate, kind: rotate, angle_deg: 45}
      - {name: flip, kind: flip, normal: [0.9396926, 0.3420201, 0.0]}  # the box's own x axis (yaw 20)
      - {name: duplicate, kind: duplicate, offset: [-0.3, 0.15, 0.0]}
      - {name: remove, kind: remove}
  multi_box:
    simulate: config/sim/multi.yaml
    prompt: {frame: frame-000000, points: [[144, 78]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
    mesh: true
    isolate: true
    edits:
      - {name: move, kind: move, offset: [-0.1, -0.3, 0.0]}
      - {name: rotate, kind: rotate, angle_deg: 45}
      - {name: flip, kind: flip, normal: [0.9063078, 0.4226183, 0.0]}  # the box's own x axis (yaw 25)
      - {name: duplicate, kind: duplicate, offset: [0.0, 0.35, 0.0]}
      - {name: remove, kind: remove}
  lego:
    path: ../shared/data/lego
    depth_source: none          # no depth estimated: the field alone (as field_bench's lego)
    downscale: 4
    holdout: {every: 8}
    mesh: true
    remove: false
