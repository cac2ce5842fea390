# The 360-degree sims after the reprojection stopped carrying what lies beyond the support under an
# object (the floor below a table, seen past the table's edge, had filled the never-seen footprint:
# the dark patch at the bottle's foot on phone_shadow); the fill of config/sims_fill.yaml:
#   .venv/bin/snakemake --cores 2 --keep-going --rerun-triggers mtime --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_foot.yaml
# (the simulator, import, masks, geometry, stage one and the shadows step reused from
# results_sims_expo (phone_shadow, phone_box) and results_sims_fill (the others); the variants the
# change cannot reach, (a) and (b), and on the phone sims (c) (no plane), reused with them).
results: results_sims_foot
