# A wall-mounted object (the fox capture's case: a mounted head on a plaque hung on a papered
# wall): a textured panel standing vertically in a room (its plane normal horizontal), a plaque-like
# box on it, photographed from a hand-held arc in front of the wall. The support plane the geometry
# must find is the wall, not the floor.
name: wall_plaque
seed: 11
frames: 40
image: {width: 192, height: 144, fov_deg: 60}
path: {type: orbit, radius: 0.5, height: 0.7, height_jitter: 0.04, jitter: 0.01, arc_deg: 140, start_deg: 200}
support: {kind: floor, size: [1.6, 1.2], texture: noise, color: [0.75, 0.7, 0.6], origin: [0.0, 0.0, 1.2], normal: [0.0, -1.0, 0.0]}
background: {kind: walls, size: 6.0, texture: noise}
objects:
  - {name: plaque, shape: box, size: [0.22, 0.16, 0.1], position: [0.0, 0.0], yaw_deg: 0, color: [0.45, 0.3, 0.2], texture: checker, texture_scale: 0.03}
