$schema: "https://json-schema.org/draft/2020-12/schema"
title: nerase scene simulator spec
description: >
  A procedural scene (objects resting on a support plane, a background) and a hand-held-like camera
  path, rendered by `python -m nerase.sim` into an RGB-D frame folder plus exact ground truth.
  Every length is in metres and every position, direction and the light are given in the SUPPORT
  FRAME: x, y span the support plane, z is its normal, the origin is the centre of the support's
  top surface. `support.origin` / `support.normal` / `support.tilt_deg` place that frame in the
  world; all outputs (poses, plane, boxes, polygons) are in world coordinates.
  Missing fields get the defaults written here.
type: object
additionalProperties: false
required: [name, objects]

definitions:
  rgb:
    description: linear RGB colour, each channel in [0, 1]
    type: array
    items: {type: number, minimum: 0, maximum: 1}
    minItems: 3
    maxItems: 3
  vec3:
    type: array
    items: {type: number}
    minItems: 3
    maxItems: 3
  texture:
    description: >
      checker = two-tone checkerboard of period 2*texture_scale; noise = smooth multi-octave value
      noise of feature size texture_scale; foliage = leaves about texture_scale across with dark
      gaps (a hedge); paving = bricks 2*texture_scale by texture_scale in a running bond with
      mortar joints, on the surface's first two coordinates (a pavement; on a wall, x and y);
      plain = flat colour
    type: string
    enum: [checker, noise, foliage, paving, plain]
  object:
    type: object
    additionalProperties: false
    required: [name, shape]
    properties:
      name:
        description: unique name; used for the gt/ sub-folders
        type: string
        pattern: "^[A-Za-z0-9_-]+$"
      shape: {type: string, enum: [box, cylinder, sphere, mesh]}
      size:
        description: "box: full extents [x, y, z] (z is the height)"
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 3
        maxItems: 3
      radius: {description: "cylinder / sphere radius", type: number, exclusiveMinimum: 0}
      height: {description: "cylinder height", type: number, exclusiveMinimum: 0}
      mesh_path:
        description: >
          mesh file read by open3d (ply, obj, stl, ...); relative paths are taken from the spec
          file's folder. It is scaled by mesh_scale, centred on its bounding box in x, y and lifted
          so that its lowest vertex touches the plane.
        type: string
      mesh_scale: {type: number, exclusiveMinimum: 0, default: 1.0}
      position:
        description: "[x, y] of the object's centre on the support plane"
        type: array
        items: {type: number}
        minItems: 2
        maxItems: 2
        default: [0.0, 0.0]
      yaw_deg: {description: rotation about the plane normal, type: number, default: 0.0}
      elevation:
        description: >
          the object's base above the support plane, in metres (0: standing on it); an object
          standing on another (a statue on its plinth) has the other's height. Its never-seen-area
          truth stays that of the support under its footprint.
        type: number
        minimum: 0
        default: 0.0
      mirror:
        description: >
          the object's mirror image: its local x axis reversed before the yaw (geometry and texture;
          an edit's flip, nerase.sim.edit)
        type: boolean
        default: false
      texture_seed:
        description: >
          the noise texture's index (null: the object's place in the list); a duplicate keeps its
          original's texture by naming the original's index
        type: [integer, "null"]
        default: null
      color: {$ref: "#/definitions/rgb", default: [0.75, 0.2, 0.15]}
      texture: {$ref: "#/definitions/texture", default: noise}
      texture_scale: {type: number, exclusiveMinimum: 0, default: 0.02}
      specular:
        description: weight of the Blinn-Phong highlight; only used with effects.specular
        type: number
        minimum: 0
        maximum: 1
        default: 0.0
    allOf:
      - if: {properties: {shape: {const: box}}}
        then: {required: [size]}
      - if: {properties: {shape: {const: cylinder}}}
        then: {required: [radius, height]}
      - if: {properties: {shape: {const: sphere}}}
        then: {required: [radius]}
      - if: {properties: {shape: {const: mesh}}}
        then: {required: [mesh_path]}

properties:
  name:
    type: string
    pattern: "^[A-Za-z0-9_.-]+$"
  seed: {description: seeds every random choice; same seed = same files, type: integer, minimum: 0, default: 0}
  frames: {type: integer, minimum: 1, default: 60}

  image:
    type: object
    additionalProperties: false
    default: {}
    properties:
      width: {type: integer, minimum: 8, default: 256}
      height: {type: integer, minimum: 8, default: 192}
      fov_deg: {description: horizontal field of view, type: number, exclusiveMinimum: 1, exclusiveMaximum: 170, default: 60.0}

  path:
    description: >
      Orbit around look_at at `radius` (horizontal) and `height` above the plane, sweeping arc_deg
      from start_deg (360 = full closed orbit), with smooth hand-held jitter.
    type: object
    additionalProperties: false
    default: {}
    properties:
      type: {type: string, enum: [orbit], default: orbit}
      radius: {type: number, exclusiveMinimum: 0, default: 0.8}
      height: {description: camera height above the plane, type: number, default: 0.5}
      height_jitter: {description: amplitude of slow height changes (m), type: number, minimum: 0, default: 0.05}
      jitter: {description: amplitude of smooth position shake (m), type: number, minimum: 0, default: 0.01}
      look_jitter_deg: {description: amplitude of smooth aiming shake, type: number, minimum: 0, default: 0.5}
      roll_deg: {description: amplitude of smooth camera roll, type: number, minimum: 0, default: 1.0}
      arc_deg: {type: number, exclusiveMinimum: 0, maximum: 360, default: 360.0}
      start_deg: {type: number, default: 0.0}
      look_at:
        description: point looked at (support frame); null = centre of the objects' boxes
        oneOf:
          - {type: "null"}
          - {$ref: "#/definitions/vec3"}
        default: null

  free_sweep:
    description: >
      a second sweep of views WITHOUT the objects, as a removal benchmark laid out like SPIn-NeRF's
      has: frames a-free-NNNNNN (sorted before the capture's frame-NNNNNN, so holdout {first:
      frames} holds them out), no capture masks, their masks of where the objects stood in
      capture/test_label/ (label_pad_px rows taller than the image); the capture's path with the
      changes in path, its own jitter; null = none
    oneOf:
      - {type: "null"}
      - type: object
        additionalProperties: false
        required: [frames]
        properties:
          frames: {type: integer, minimum: 1}
          path:
            description: the capture path's fields this sweep changes (e.g. start_deg, height, radius, arc_deg)
            type: object
            default: {}
          label_pad_px: {type: integer, minimum: 0, default: 0}
    default: null

  support:
    type: object
    additionalProperties: false
    default: {}
    properties:
      kind:
        description: >
          table = a slab of `size` x `thickness` whose top is the plane, standing `table_height`
          above the room floor; floor = the plane itself spans `size` (the room floor)
        type: string
        enum: [table, floor]
        default: table
      size:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [1.2, 0.8]
      thickness: {type: number, exclusiveMinimum: 0, default: 0.04}
      table_height: {type: number, exclusiveMinimum: 0, default: 0.75}
      texture: {$ref: "#/definitions/texture", default: noise}
      texture_scale: {type: number, exclusiveMinimum: 0, default: 0.04}
      color: {$ref: "#/definitions/rgb", default: [0.62, 0.46, 0.3]}
      origin:
        description: world position of the support frame's origin
        $ref: "#/definitions/vec3"
        default: [0.0, 0.0, 0.0]
      normal:
        description: world direction of the plane normal (before tilt_deg)
        $ref: "#/definitions/vec3"
        default: [0.0, 0.0, 1.0]
      tilt_deg:
        description: tilts the normal by this angle about the world x axis
        type: number
        minimum: -89
        maximum: 89
        default: 0.0

  background:
    type: object
    additionalProperties: false
    default: {}
    properties:
      kind: {description: "walls = a room box; dome = a textured sphere", type: string, enum: [walls, dome], default: walls}
      size: {description: room width / dome diameter, type: number, exclusiveMinimum: 0, default: 6.0}
      height: {description: room height above its floor (walls only), type: number, exclusiveMinimum: 0, default: 2.6}
      texture: {$ref: "#/definitions/texture", default: noise}
      texture_scale: {type: number, exclusiveMinimum: 0, default: 0.25}
      color: {$ref: "#/definitions/rgb", default: [0.7, 0.72, 0.75]}
      floor_color: {description: room floor under a table, $ref: "#/definitions/rgb", default: [0.35, 0.33, 0.3]}
      floor_texture: {description: the room floor's texture, $ref: "#/definitions/texture", default: noise}
      floor_texture_scale: {type: number, exclusiveMinimum: 0, default: 0.2}

  light:
    type: object
    additionalProperties: false
    default: {}
    properties:
      direction: {description: direction TOWARDS the (directional) light, $ref: "#/definitions/vec3", default: [0.4, -0.3, 1.0]}
      ambient: {type: number, minimum: 0, default: 0.35}
      intensity: {type: number, minimum: 0, default: 0.75}

  nsa:
    description: grid on which the never-seen area is measured, around each object's footprint
    type: object
    additionalProperties: false
    default: {}
    properties:
      cell_size: {description: "cell edge (m); null = footprint radius / 60 (coarser if the grid would exceed 1500 cells across)", oneOf: [{type: "null"}, {type: number, exclusiveMinimum: 0}], default: null}
      margin: {description: "grid margin around the footprint (m); null = from the footprint radius, grown while the NSA reaches the grid edge, up to 1.5 x max(footprint radius, height)", oneOf: [{type: "null"}, {type: number, minimum: 0}], default: null}

  objects:
    description: the objects, in label order (segm.png value k = k-th object); none (a field benchmark's object-free capture) needs path.look_at
    type: array
    minItems: 0
    maxItems: 255
    items: {$ref: "#/definitions/object"}

  effects:
    description: >
      Only the effects named here are simulated (each with its parameters); a scene without
      effects is rendered clean, with one sample per pixel and no shadow rays.
    type: object
    additionalProperties: false
    default: {}
    properties:
      depth_noise:
        description: "capture depth only: sigma = sigma_at_1m * z**growth, holes at depth edges, random dropouts"
        type: object
        additionalProperties: false
        properties:
          sigma_at_1m: {type: number, minimum: 0, default: 0.002}
          growth: {description: exponent of the distance growth, type: number, minimum: 0, default: 2.0}
          edge_holes: {description: width (px) of holes at depth discontinuities, type: integer, minimum: 0, default: 2}
          edge_threshold: {description: relative depth jump counted as a discontinuity, type: number, exclusiveMinimum: 0, default: 0.05}
          hole_rate: {description: fraction of pixels dropped at random, type: number, minimum: 0, maximum: 1, default: 0.01}
          max_range: {description: "no depth beyond this (m); null = unlimited", oneOf: [{type: "null"}, {type: number, exclusiveMinimum: 0}], default: null}
      pose_noise:
        description: perturbs only the WRITTEN capture poses; rendering uses the true ones
        type: object
        additionalProperties: false
        properties:
          rot_deg: {type: number, minimum: 0, default: 0.2}
          trans_m: {type: number, minimum: 0, default: 0.005}
      colour_offset:
        description: "an RGB-D rig: the written poses are the depth camera's, c2w_colour @ inv(T), while the photos and their registered depth are the colour camera's; T: rotation vector rotation_deg (degrees), then translation_m, in the depth camera's axes (OpenCV)"
        type: object
        additionalProperties: false
        properties:
          rotation_deg: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [0.6, -0.7, 0.3]}
          translation_m: {type: array, items: {type: number}, minItems: 3, maxItems: 3, default: [0.025, 0.004, -0.008]}
      exposure:
        description: smooth per-frame gain and white-balance drift (log-normal, these are the sigmas)
        type: object
        additionalProperties: false
        properties:
          gain_sigma: {type: number, minimum: 0, default: 0.1}
          wb_sigma: {type: number, minimum: 0, default: 0.03}
      motion_blur:
        description: colour averaged over `samples` poses spread over `shutter` of the inter-frame motion
        type: object
        additionalProperties: false
        properties:
          samples: {type: integer, minimum: 2, default: 5}
          shutter: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.5}
      lens_distortion:
        description: OpenCV radial-tangential model; the images are rendered through it
        type: object
        additionalProperties: false
        properties:
          k1: {type: number, default: -0.05}
          k2: {type: number, default: 0.01}
          p1: {type: number, default: 0.0}
          p2: {type: number, default: 0.0}
          k3: {type: number, default: 0.0}
      specular:
        description: Blinn-Phong highlights on objects with specular > 0
        type: object
        additionalProperties: false
        properties:
          shininess: {type: number, exclusiveMinimum: 0, default: 40.0}
          strength: {type: number, minimum: 0, default: 0.5}
      shadows:
        description: "the objects and the support (e.g. a table over the room floor) cast shadows, by shadow rays towards the light; softness_deg > 0 = an area light"
        type: object
        additionalProperties: false
        properties:
          softness_deg: {description: angular radius of the light, type: number, minimum: 0, maximum: 30, default: 0.0}
          samples: {description: shadow rays per pixel (used when softness_deg > 0), type: integer, minimum: 1, default: 8}
