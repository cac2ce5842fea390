# The 360-degree sims with each never-seen area painted in the support plane's rectified picture
# from every photo (removal.inpaint.nsa_paint: plane, nerase.inpaint.mosaic) instead of in its
# reference frame; the fill of config/sims_fill.yaml otherwise:
#   .venv/bin/snakemake --cores 2 --keep-going --rerun-triggers mtime --configfile config/removal_sims.yaml config/sims_fill.yaml config/sims_plane.yaml
# (the simulator, import, masks, geometry, stage one, the shadows step and the variants that carry
# no never-seen area, (a), (b) and (c), hard-linked from results_sims_foot's runs).
results: results_sims_plane
removal:
  inpaint: {nsa_paint: plane}
