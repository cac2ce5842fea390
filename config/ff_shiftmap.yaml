# The forward-facing sims of config/removal_sims_ff.yaml with OpenCV's shiftmap (a patch method,
# cv2.xphoto) painting what no photo saw in each frame, for the method and baseline (a), stage two
# of both scored at the held-out cameras, beside config/ff_fill.yaml's new fill and
# config/ff_telea.yaml's Telea:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml config/ff_shiftmap.yaml
results: results_ff_shiftmap
removal:
  inpaint: {method: shiftmap, rest: inpaint}
  baselines: [per_frame]
  stage2_baselines: [per_frame]
