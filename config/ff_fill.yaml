# The forward-facing sims of config/removal_sims_ff.yaml with the new fill (the patch painter; what
# no photo saw painted once and carried by depth) for the method and every baseline, and stage two
# trained on the method's and (a) to (d)'s erased frames, scored at the held-out cameras:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml config/ff_fill.yaml
# (given after it, this file's keys override that one's). Telea's rows for the method and (a):
# config/ff_telea.yaml. Tables: benchmarks/fill_tables.py (docs/results.md#ff_fill).
results: results_ff_fill
removal:
  inpaint: {method: patch, rest: carry}
  baselines: [per_frame, skip, unrectified, pca_box, rest_per_frame]
  stage2_baselines: [per_frame, skip, unrectified, pca_box]
