# A capture from one side only: the demo's box on its table, 20 frames on a 90 degree
# arc, so the far side of the box and of the room is never photographed. Walked cameras (NeRF
# This!'s boosting) are scored against the simulator's truth at their own poses.
name: one_side
seed: 11
frames: 20
image: {width: 256, height: 192, fov_deg: 60}
path:
  type: orbit
  radius: 0.75
  height: 0.45
  height_jitter: 0.05
  jitter: 0.01
  arc_deg: 90
support:
  kind: table
  size: [1.4, 0.9]
  texture: noise
  color: [0.62, 0.46, 0.3]
background:
  kind: walls
  size: 6.0
  texture: noise
objects:
  - name: box
    shape: box
    size: [0.18, 0.12, 0.15]
    position: [0.0, 0.0]
    yaw_deg: 20
    color: [0.2, 0.45, 0.8]
    texture: checker
    texture_scale: 0.03
