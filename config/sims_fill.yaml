# The 360-degree sims of config/removal_sims.yaml with the new fill (the patch painter; what no photo
# saw painted once and carried by depth) for the method and every baseline, stage two trained by steps (500)
# on the method's and (a) to (d)'s erased frames and scored at the held-out cameras:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims.yaml config/sims_fill.yaml
# (given after it, this file's keys override that one's). Telea's rows: config/sims_telea.yaml.
# Tables: benchmarks/fill_tables.py --sims 360 (docs/results.md#sims_fill).
results: results_sims_fill
removal:
  stage2: {max_steps: 500, max_time_s: 3600, eval_every_s: 600}  # by steps: a time budget trains as many as the load allows
  inpaint: {method: patch, rest: carry}
  baselines: [per_frame, skip, unrectified, pca_box, rest_per_frame]
  stage2_baselines: [per_frame, skip, unrectified, pca_box]
