# A phone-like capture for the removal tables: the effects scene's layout (a textured box and a
# glossy can on a table in a room) with LiDAR-like depth noise (distance-growing noise, holes at
# depth edges, random dropouts), noisy tracked poses, exposure and white-balance drift, mild motion
# blur, Blinn-Phong highlights on the can and a soft cast shadow of each object on the table. The
# box is removed, the can stays. No lens distortion: the importer undistorts the photos while the
# simulator's true object-free views stay distorted, which would misalign the removal scoring.
name: phone_box
seed: 23
frames: 60
image: {width: 256, height: 192, fov_deg: 62}
path: {radius: 0.7, height: 0.42, height_jitter: 0.06, jitter: 0.015, look_jitter_deg: 1.0, roll_deg: 2.0, arc_deg: 360}
support: {kind: table, size: [1.4, 0.9], texture: noise}
background: {kind: walls, size: 6.0}
light: {direction: [0.5, -0.4, 1.0], ambient: 0.3, intensity: 0.8}
objects:
  - {name: box, shape: box, size: [0.16, 0.12, 0.12], position: [-0.08, 0.02], yaw_deg: 15, color: [0.2, 0.45, 0.8], texture: checker, texture_scale: 0.03}
  - {name: can, shape: cylinder, radius: 0.04, height: 0.13, position: [0.1, -0.03], color: [0.85, 0.2, 0.15], texture: noise, specular: 0.9}
effects:
  depth_noise: {sigma_at_1m: 0.003, growth: 2.0, edge_holes: 2, edge_threshold: 0.05, hole_rate: 0.02, max_range: 5.0}
  pose_noise: {rot_deg: 0.3, trans_m: 0.005}
  exposure: {gain_sigma: 0.12, wb_sigma: 0.03}
  motion_blur: {samples: 3, shutter: 0.3}   # mild: about a pixel of smear near the orbit's centre
  specular: {shininess: 30, strength: 0.6}
  shadows: {softness_deg: 1.5, samples: 4}
