# The forward-facing sims of config/removal_sims_ff.yaml with what no photo saw outside the
# never-seen areas painted once and carried by depth (removal.inpaint.rest: carry), and baseline
# (e), the method with it painted per frame instead, scored next to it:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml config/ff_carry.yaml
# (given after it, this file's keys override that one's).
results: results_ff_carry
removal:
  inpaint: {rest: carry}
  baselines: [per_frame, skip, unrectified, pca_box, rest_per_frame]
