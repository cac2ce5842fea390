# The run-to-run spread of stage two on the forward-facing sims: given after config/ff_fill.yaml on a
# hard-linked copy of a finished run of it, stage two of the method trained again with
# another seed on the same erased frames (nothing else reruns):
#   cp -al results_ff_fill results_ff_seed1   (then fresh copies of its benchmarks/ and logs/)
#   .venv/bin/snakemake results_ff_seed1/SCENE/removal/metrics.json --cores 2 --keep-going \
#       --forcerun train_stage2 --rerun-triggers mtime \
#       --configfile config/removal_sims_ff.yaml config/ff_fill.yaml config/ff_spread.yaml \
#       --config results=results_ff_seed1 seed=1
# Table: benchmarks/fill_tables.py ... --spread results_ff_fill results_ff_seed1.
results: results_ff_seed1
removal:
  stage2_baselines: false
