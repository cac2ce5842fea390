# The run-to-run spread of stage two on the 360-degree sims: given after config/sims_fill.yaml on a
# hard-linked copy of a finished run of config/sims_foot.yaml, stage two of the method trained again
# with another seed on the same erased frames (nothing else reruns):
#   cp -al results_sims_foot/SCENE results_sims_seed1/SCENE   (and its sim/; copies of benchmarks/, logs/)
#   rm -r results_sims_seed1/SCENE/stage2/method results_sims_seed1/SCENE/removal
#   .venv/bin/snakemake results_sims_seed1/SCENE/removal/metrics.json --cores 2 --keep-going \
#       --rerun-triggers mtime \
#       --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_spread.yaml \
#       --config results=results_sims_seed1 seed=1
# Table: benchmarks/fill_tables.py ... --sims 360 --spread results_sims_foot results_sims_seed1.
results: results_sims_seed1
removal:
  stage2_baselines: false
