# Removal on several built-in simulated scenes, each from ONE click, scored against the truth:
#   .venv/bin/snakemake --cores 2 --configfile config/removal_sims.yaml
# (shorter field budgets than the demo, so that the six scenes run in about an hour on 2 cores,
# 8-10 minutes each). Every scene holds out frames 5, 15, ..., 55 (the prompt frame stays a
# training frame: a held-out frame may not carry the prompt).
scenes:
  demo:
    enabled: false
  multi_box:                  # three objects; the box is removed, the can and the ball stay
    simulate: config/sim/multi.yaml
    prompt: {frame: frame-000000, points: [[144, 78]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  multi_all:                  # the same scene, all three objects removed TOGETHER (one click each)
    simulate: config/sim/multi.yaml
    prompt:
      - {frame: frame-000000, points: [[144, 78]], object: box}
      - {frame: frame-000000, points: [[151, 110]], object: can}
      - {frame: frame-000000, points: [[92, 97]], object: ball}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  grazing:                    # low camera path: the support seen at grazing angles
    simulate: config/sim/grazing.yaml
    prompt: {frame: frame-000000, points: [[122, 93]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  tilted_far:                 # a tilted support around 1e4 m world coordinates, a round object
    simulate: config/sim/tilted_far.yaml
    prompt: {frame: frame-000000, points: [[127, 84]], object: can}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  phone_box:                  # phone-like capture (noisy depth and poses, exposure drift, mild blur, shadows); the box goes, the glossy can stays
    simulate: config/sim/phone_box.yaml
    prompt: {frame: frame-000000, points: [[140, 80]], object: box}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
  phone_shadow:               # phone-like capture, harsher noise; a tall bottle with a long cast shadow on the table
    simulate: config/sim/phone_shadow.yaml
    prompt: {frame: frame-000000, points: [[99, 100]], object: bottle}
    masks: {dilation_px: 2}
    holdout: {every: 10, offset: 5}
field:
  preset: balanced
  max_time_s: 120
removal:
  stage2: {max_time_s: 90}
  path: {frames: 24}
