# config/sims_shadow.yaml's runs with the reprojection's exposure match (each source's colours scaled
# to the frame's exposure, nerase.inpaint.reproject.exposure_gain), made after it was added:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_expo.yaml
# The variants that do not reproject ((a) per_frame, (b) skip) and the shadows step are the same as
# results_sims_shadow's (hard-linked there, not run again).
results: results_sims_expo
