# The demo with the patch painter, what no photo saw painted once and carried by depth, the
# never-seen area painted on the support plane (the fill measured on the sims); stage two by steps
# as in config/demo_telea.yaml, whose simulator, import, masks, stage one, geometry and shadows
# step it reuses (hard-linked), and the variants the fill cannot reach ((b)):
#   .venv/bin/snakemake --cores 2 --rerun-triggers mtime --configfile config/demo_fill.yaml
results: results_demo_fill
removal:
  inpaint: {method: patch, rest: carry, nsa_paint: plane}
  stage2: {max_steps: 900, max_time_s: 3600}
