# The demo (config/config.yaml's scene and fill: Telea painted per frame, the never-seen area in
# its reference frame) with stage two by steps, so that it can be set against config/demo_fill.yaml
# on a busy machine (a time budget trains as many steps as the load allows):
#   .venv/bin/snakemake --cores 2 --configfile config/demo_telea.yaml
#   .venv/bin/python benchmarks/removal_tables.py results_demo_telea --scenes demo
results: results_demo_telea
removal:
  stage2: {max_steps: 900, max_time_s: 3600}
