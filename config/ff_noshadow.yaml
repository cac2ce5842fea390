# config/ff_shadow.yaml's control: the same runs with the shadows step off (the photos unchanged):
#   .venv/bin/snakemake results_ff_noshadow/ff_bench_phone_own/removal/metrics.json --cores 2 --configfile config/removal_sims_ff.yaml config/ff_noshadow.yaml
results: results_ff_noshadow
removal:
  stage2: {max_steps: 500, max_time_s: 3600, eval_every_s: 600}
  inpaint: {method: patch, rest: carry}
  shadows: {remove: false}
  baselines: [per_frame, skip, unrectified, pca_box, rest_per_frame]
  stage2_baselines: [per_frame]  # the method and (a): what the shadows step changes, at half the compute
