# A field benchmark: the forward-facing capture of ff_bench_b.yaml (a stone bench, brick paving, a
# hedge behind; 60 photos on a sweep, then a second, higher sweep of 40) with no object on the
# bench, so that the second sweep scores the field trained on the first (config/ff_field.yaml).
# The cameras aim where ff_bench_b's box stood (path.look_at: its centre on the support).
name: ff_bench_b_free
seed: 37
frames: 60
image: {width: 256, height: 192, fov_deg: 60}
path:
  radius: 0.45
  height: 0.2
  height_jitter: 0.03
  jitter: 0.01
  arc_deg: 40
  start_deg: -110
  look_at: [-0.48, -0.03, 0.12]
support:                      # the bench: a stone block 0.45 m high, its top the support plane
  kind: table
  size: [1.2, 0.4]
  thickness: 0.45
  table_height: 0.45
  texture: noise
  texture_scale: 0.03
  color: [0.58, 0.57, 0.53]
background:
  kind: walls
  size: 4.0
  height: 2.2
  texture: foliage
  texture_scale: 0.06
  color: [0.2, 0.4, 0.14]
  floor_texture: paving
  floor_texture_scale: 0.09
  floor_color: [0.6, 0.27, 0.18]
light: {direction: [0.3, -0.6, 1.0], ambient: 0.35, intensity: 0.75}
free_sweep:
  frames: 40
  path: {height: 0.26, start_deg: -102, arc_deg: 26}
  label_pad_px: 3
objects: []                   # none: the field alone is measured
