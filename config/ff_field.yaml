# The field alone on forward-facing captures, held out as users' second sweeps are: the object-free
# forward-facing sims (60 photos on a sweep, depth estimated from them; the 40 photos of a second,
# higher sweep held out) and the shared statue (LLFF photos, depth estimated; every 8th held out).
# Stage one only, 5 minutes of balanced, every held-out view scored at 1, 2.5 and 5 minutes:
#   .venv/bin/snakemake results_ff_field/{ff_free_b,ff_free_phone,statue}/stage1/render_metrics.json \
#       --cores 2 --configfile config/ff_field.yaml
# config/ff_field_depth.yaml adds the estimated depth as the field's supervision (results_ff_field_depth).
results: results_ff_field
scenes:
  demo:
    enabled: false
  ff_free_b:
    simulate: config/sim/ff_bench_b_free.yaml
    depth_source: estimated
    holdout: {first: 40}
    remove: false
  ff_free_phone:
    simulate: config/sim/ff_bench_phone_free.yaml
    depth_source: estimated
    holdout: {first: 40}
    remove: false
  statue:
    path: ../shared/data/statue
    downscale: 2
    holdout: {every: 8}
    remove: false
field:
  preset: balanced
  max_time_s: 300
  eval_at_s: [60, 150, 300]
  eval_max_views: 40
