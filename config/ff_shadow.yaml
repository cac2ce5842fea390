# The forward-facing phone sim (ff_bench_phone_own: phone effects, soft cast shadows; the capture's
# own masks) with the removed object's cast shadow lifted (removal.shadows, the default) and without
# (config/ff_noshadow.yaml), the patch fill carried (the reprojection with its exposure match), the stage two of the method and (a) at 500 steps:
#   .venv/bin/snakemake results_ff_shadow/ff_bench_phone_own/removal/metrics.json --cores 2 --configfile config/removal_sims_ff.yaml config/ff_shadow.yaml
# Not tuned on: the shadow step's constants were chosen on phone_shadow and phone_box (method.md#cast-shadows).
results: results_ff_shadow
removal:
  stage2: {max_steps: 500, max_time_s: 3600, eval_every_s: 600}
  inpaint: {method: patch, rest: carry}
  baselines: [per_frame, skip, unrectified, pca_box, rest_per_frame]
  stage2_baselines: [per_frame]  # the method and (a): what the shadows step changes, at half the compute
