# A field benchmark: the forward-facing capture of ff_bench_phone.yaml (a stone bench, brick paving, a
# hedge behind; 60 photos on a sweep, then a second, higher sweep of 40) with no object on the
# bench, so that the second sweep scores the field trained on the first (config/ff_field.yaml).
# The cameras aim where ff_bench_phone's box stood (path.look_at: its centre on the support).
name: ff_bench_phone_free
seed: 41
frames: 60
image: {width: 256, height: 192, fov_deg: 60}
path:
  radius: 0.5
  height: 0.2
  height_jitter: 0.03
  jitter: 0.01
  arc_deg: 30
  start_deg: -105
  look_at: [0.47, 0.02, 0.1]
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
effects:
  depth_noise: {sigma_at_1m: 0.003, growth: 2.0, edge_holes: 2, edge_threshold: 0.05, hole_rate: 0.02, max_range: 5.0}
  pose_noise: {rot_deg: 0.3, trans_m: 0.005}
  exposure: {gain_sigma: 0.1, wb_sigma: 0.03}
  motion_blur: {samples: 3, shutter: 0.3}
  shadows: {softness_deg: 1.5, samples: 4}
objects: []                   # none: the field alone is measured
