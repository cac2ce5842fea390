# Forward-facing removal sims, as users' captures are: a box on the end of a stone bench, brick
# paving, a hedge behind; 60 photos on a 30-40 degree sweep plus (SPIn-NeRF's layout) 40 photos
# of a second sweep without the box, held out, with test masks 3 rows taller than the photos:
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/removal_sims_ff.yaml
#   .venv/bin/python benchmarks/removal_tables.py results_ff      # the removal table
# The simulator's truth scores the erased frames (its object-free render of every capture camera)
# and every stage-two field at the 60 capture cameras and the 40 object-free ones (the held-out
# split). ff_bench (sensor depth) and ff_bench_rgb (depth estimated from the photos) are the
# layout the forward-facing geometry is tuned on; ff_bench_b_rgb (another layout) and
# ff_bench_phone_rgb (phone effects) are reported, not tuned on. Those four take their masks from one
# click; ff_bench_b_own and ff_bench_phone_own are the reported layouts with the capture's own masks
# (the simulator's, exact; no prompt), as a benchmark capture brings them, so that their geometry is
# measured apart from the mask step. Budgets: config/removal_sims.yaml's.
results: results_ff
scenes:
  demo:
    enabled: false
  ff_bench:
    simulate: config/sim/ff_bench.yaml
    prompt: {frame: frame-000000, points: [[129, 102]], object: box}
    masks: {dilation_px: 2}
    holdout: {first: 40}
    test_mask_folder: test_label
  ff_bench_rgb:
    simulate: config/sim/ff_bench.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[129, 102]], object: box}
    masks: {dilation_px: 2}
    holdout: {first: 40}
    test_mask_folder: test_label
  ff_bench_b_rgb:
    simulate: config/sim/ff_bench_b.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[128, 98]], object: box}
    masks: {dilation_px: 2}
    holdout: {first: 40}
    test_mask_folder: test_label
  ff_bench_phone_rgb:
    simulate: config/sim/ff_bench_phone.yaml
    depth_source: estimated
    prompt: {frame: frame-000000, points: [[129, 100]], object: box}
    masks: {dilation_px: 2}
    holdout: {first: 40}
    test_mask_folder: test_label
  ff_bench_b_own:
    simulate: config/sim/ff_bench_b.yaml
    depth_source: estimated
    masks: {dilation_px: 2}
    holdout: {first: 40}
    test_mask_folder: test_label
  ff_bench_phone_own:
    simulate: config/sim/ff_bench_phone.yaml
    depth_source: estimated
    masks: {dilation_px: 2}
    holdout: {first: 40}
    test_mask_folder: test_label
field:
  preset: balanced
  max_time_s: 120
removal:
  # stage two by steps, not seconds: a time budget trains as many steps as the machine's load allows
  # (525 to 942 steps in 90 s within one run of the tables), so the methods compared would each get
  # another field; 900 steps take about 90 s on 2 idle cores
  stage2: {max_steps: 900, max_time_s: 3600}
  path: {frames: 24}
