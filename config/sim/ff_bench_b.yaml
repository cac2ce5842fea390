# A forward-facing capture as users bring them: a box on the end of a stone bench, brick paving
# below and beside it, a hedge behind; 60 photos on a 30 degree sweep in front of the box, at about
# two box sizes' distance, then (SPIn-NeRF's layout) a second sweep of 40 photos without the box,
# higher and offset, with masks of where the box stood a few rows taller than the photos.
# ff_bench_b: another layout (the box on the bench's other end, taller, a 40 degree sweep); reported, not tuned on.
name: ff_bench_b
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
objects:
  - name: box
    shape: box
    size: [0.2, 0.16, 0.24]
    position: [-0.48, -0.03]
    yaw_deg: -18
    color: [0.72, 0.55, 0.32]
    texture: noise
    texture_scale: 0.025
free_sweep:
  frames: 40
  path: {height: 0.26, start_deg: -102, arc_deg: 26}
  label_pad_px: 3
