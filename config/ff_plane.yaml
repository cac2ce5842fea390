# The forward-facing sims of config/ff_fill.yaml (the patch fill, what no photo saw carried by
# depth) with each never-seen area painted in the support plane's rectified picture
# (removal.inpaint.nsa_paint: plane; past the support's end the picture stops):
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml config/ff_plane.yaml
# In a frame, the same sims and code: config/ff_frame.yaml. Tables: benchmarks/fill_tables.py.
results: results_ff_plane
removal:
  inpaint: {method: patch, rest: carry, nsa_paint: plane}
  baselines: [per_frame, skip, unrectified, pca_box, rest_per_frame]
  stage2_baselines: [per_frame, skip, unrectified, pca_box]
