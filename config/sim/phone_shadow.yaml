# A phone-like capture for the removal tables whose object casts a large, clearly visible shadow:
# one tall bottle-like cylinder on a table under a strong, low light (little ambient), so that its
# cast shadow on the table is about 40 cm long and the removal must take the shadow away too. The
# camera orbits wider and higher than in phone_box. Harsher phone effects: stronger depth noise
# with more dropouts and no depth beyond 3 m (the far walls), larger pose noise, exposure and
# white-balance drift. No lens distortion (the importer undistorts the photos while the true
# object-free views would stay distorted) and no motion blur.
name: phone_shadow
seed: 31
frames: 60
image: {width: 256, height: 192, fov_deg: 60}
path: {radius: 0.85, height: 0.55, height_jitter: 0.06, jitter: 0.015, look_jitter_deg: 1.0, roll_deg: 2.0, arc_deg: 360, look_at: [0.02, 0.0, 0.08]}
support: {kind: table, size: [1.4, 0.9], texture: noise, color: [0.7, 0.6, 0.45]}
background: {kind: walls, size: 6.0}
light: {direction: [0.7, -0.5, 0.55], ambient: 0.15, intensity: 1.1}
objects:
  - {name: bottle, shape: cylinder, radius: 0.045, height: 0.26, position: [0.14, -0.1], color: [0.25, 0.6, 0.3], texture: noise, texture_scale: 0.02}
effects:
  depth_noise: {sigma_at_1m: 0.004, growth: 2.0, edge_holes: 3, edge_threshold: 0.05, hole_rate: 0.05, max_range: 3.0}
  pose_noise: {rot_deg: 0.5, trans_m: 0.008}
  exposure: {gain_sigma: 0.15, wb_sigma: 0.04}
  shadows: {softness_deg: 1.0, samples: 4}
