# Issue 17's measurements: meshes and isolation on the demo (an isolated object) and the
# multi-object scene (a box among a can and a ball), lego meshed; no removal chain.
#   snakemake --cores 2 --configfile config/config.yaml config/edit_sims.yaml
#   .venv/bin/python benchmarks/edit_tables.py     # Chamfer, isolation IoU, from results/
removal: {enabled: false}
scenes:
  multi_box:
    simulate: config/sim/multi.yaml
    prompt: {frame: frame-000000, points: [[144, 78]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
    mesh: true
    isolate: true
  lego:
    path: ../shared/data/lego
    depth_source: none          # no depth estimated: the field alone (as field_bench's lego)
    downscale: 4
    holdout: {every: 8}
    mesh: true
