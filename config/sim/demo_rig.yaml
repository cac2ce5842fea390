# The demo's room (config/sim/demo.yaml) captured by an RGB-D rig: the written poses are the depth
# camera's, the photos and their registered depth the colour camera's, 2.6 cm and 1 degree away
# (a Kinect-like baseline; config/rig_field.yaml measures the field with and without the offset).
name: demo_rig
seed: 7
frames: 60
image: {width: 256, height: 192, fov_deg: 60}
path:
  type: orbit
  radius: 0.75
  height: 0.45
  height_jitter: 0.05
  jitter: 0.01
  arc_deg: 360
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
effects:
  colour_offset: {rotation_deg: [0.6, -0.7, 0.3], translation_m: [0.025, 0.004, -0.008]}
