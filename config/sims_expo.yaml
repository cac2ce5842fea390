# The 360-degree sims whose objects cast shadows, with the code after results_sims_shadow's runs: the
# shadows step lifting the support at the object's foot too, and the reprojection's exposure match
# (each source's colours scaled to the frame's exposure, nerase.inpaint.reproject.exposure_gain);
# the fill of config/sims_fill.yaml, every variant's stage two at 500 steps:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_expo.yaml
# (the simulator, import, masks, geometry and stage one hard-linked from results_sims_fill's runs).
results: results_sims_expo
