# Removal on several built-in simulated scenes, each from ONE click, scored against the truth:
#   .venv/bin/snakemake --cores 2 --configfile config/removal_sims.yaml
# (shorter field budgets than the demo, so that the four scenes run in about 40 minutes on 2 cores)
scenes:
  demo:
    enabled: false
  multi_box:                  # three objects; the box is removed, the can and the ball stay
    simulate: config/sim/multi.yaml
    prompt: {frame: frame-000000, points: [[144, 78]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10}
  multi_all:                  # the same scene, all three objects removed TOGETHER (one click each)
    simulate: config/sim/multi.yaml
    prompt:
      - {frame: frame-000000, points: [[144, 78]], object: box}
      - {frame: frame-000000, points: [[151, 110]], object: can}
      - {frame: frame-000000, points: [[92, 97]], object: ball}
    masks: {dilation_px: 2}
    holdout: {every: 10}
  grazing:                    # low camera path: the support seen at grazing angles
    simulate: config/sim/grazing.yaml
    prompt: {frame: frame-000000, points: [[122, 93]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10}
  tilted_far:                 # a tilted support around 1e4 m world coordinates, a round object
    simulate: config/sim/tilted_far.yaml
    prompt: {frame: frame-000000, points: [[127, 84]], object: can}
    masks: {dilation_px: 2}
    holdout: {every: 10}
field:
  preset: balanced
  max_time_s: 120
removal:
  stage2: {max_time_s: 90}
  path: {frames: 24}
