# The forward-facing sims of config/removal_sims_ff.yaml with Telea painting what no photo saw in
# each frame (the default before the patch painter), for the method and baseline (a), stage two of
# both scored at the held-out cameras, beside config/ff_fill.yaml's new fill:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml config/ff_telea.yaml
results: results_ff_telea
removal:
  inpaint: {method: telea, rest: inpaint}
  baselines: [per_frame]
  stage2_baselines: [per_frame]
