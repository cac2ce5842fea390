# The demo with Telea (the default painter) and the never-seen area painted on the support plane
# (removal.inpaint.nsa_paint: plane); stage two by steps as in config/demo_telea.yaml, whose
# simulator, import, masks, stage one, geometry, shadows step and the variants that paint no
# never-seen area ((a), (b), (c)) it reuses (hard-linked):
#   .venv/bin/snakemake --cores 2 --rerun-triggers mtime --configfile config/demo_plane.yaml
results: results_demo_plane
removal:
  inpaint: {nsa_paint: plane}
  stage2: {max_steps: 900, max_time_s: 3600}
