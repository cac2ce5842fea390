# Behaviour check of a refactor (benchmarks/behaviour_check.py): the demo, multi_all and grazing with
# step-limited training, so that two runs of the same code give the same bytes. Run, before and after:
#   snakemake --cores 2 --configfile benchmarks/behaviour_check.yaml --config results=/tmp/check/before
scenes:
  multi_all:
    simulate: config/sim/multi.yaml
    prompt:
      - {frame: frame-000000, points: [[144, 78]], object: box}
      - {frame: frame-000000, points: [[151, 110]], object: can}
      - {frame: frame-000000, points: [[92, 97]], object: ball}
    masks: {dilation_px: 2}
    holdout: {every: 10}
  grazing:
    simulate: config/sim/grazing.yaml
    prompt: {frame: frame-000000, points: [[122, 93]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10}
field:
  preset: fast
  max_steps: 300
  max_time_s: 100000
removal:
  stage2: {max_steps: 200, max_time_s: 100000}
  path: {frames: 6}
