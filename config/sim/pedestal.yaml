# A bronze figure on a stone plinth on a paved floor, seen over a 120-degree arc from the front (the
# SPIn-NeRF statue's layout; the pedestal split's thresholds were set on the statue, not on this
# scene): benchmarks/masks_bench.py --pedestal reports the split here.
name: pedestal
seed: 23
frames: 30
image: {width: 256, height: 192, fov_deg: 60}
path: {radius: 0.7, height: 0.5, height_jitter: 0.04, jitter: 0.01, arc_deg: 120}
support: {kind: floor, size: [6.0, 6.0], texture: paving, texture_scale: 0.12, color: [0.5, 0.48, 0.44]}
background: {kind: walls, size: 6.0, height: 2.6, texture: noise}
objects:
  - {name: figure, shape: cylinder, radius: 0.05, height: 0.2, position: [0.0, 0.0], elevation: 0.22, color: [0.42, 0.28, 0.14], texture: noise, texture_scale: 0.02}
  - {name: plinth, shape: box, size: [0.16, 0.16, 0.22], position: [0.0, 0.0], yaw_deg: 10, color: [0.85, 0.83, 0.78], texture: noise, texture_scale: 0.05}
