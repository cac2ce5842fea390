# The 360-degree sims of config/removal_sims.yaml with OpenCV's shiftmap (a patch method,
# cv2.xphoto) painting what no photo saw in each frame, for the method and baseline (a), stage two of
# both trained by steps and scored at the held-out cameras, beside config/sims_fill.yaml's new fill
# and config/sims_telea.yaml's Telea (the same stage one, hard-linked):
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims.yaml config/sims_shiftmap.yaml
results: results_sims_shiftmap
removal:
  stage2: {max_steps: 500, max_time_s: 3600, eval_every_s: 600}  # by steps: a time budget trains as many as the load allows
  inpaint: {method: shiftmap, rest: inpaint}
  baselines: [per_frame]
  stage2_baselines: [per_frame]
