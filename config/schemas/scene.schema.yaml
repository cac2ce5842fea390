$schema: "https://json-schema.org/draft/2020-12/schema"
description: options of one scene (config scenes.NAME, or config defaults)
type: object
additionalProperties: false
properties:
  path:
    type: string
    description: capture folder (or Polycam .zip) of an explicitly listed scene
  simulate:
    type: string
    description: simulator spec (YAML) rendering this scene's capture and ground truth
  enabled:
    type: boolean
    default: true
    description: false drops the scene from the run
  format:
    type: string
    enum: [auto, transforms, llff, colmap, polycam, rgbd, images]
    default: auto
  downscale:
    type: number
    minimum: 1
    default: 1
    description: divide image width and height by this (PIL bicubic); intrinsics follow
  frames:
    type: object
    additionalProperties: false
    description: frame subset, applied to the frames sorted by name
    properties:
      start: {type: integer, minimum: 0}
      stop: {type: integer, minimum: 0}
      step: {type: integer, minimum: 1}
      names: {type: array, items: {type: string}}
      pattern: {type: string, description: "shell pattern on frame or file name"}
  holdout:
    type: object
    additionalProperties: false
    description: frames imported for evaluation only (e.g. photographed after the object was removed)
    properties:
      every: {type: integer, minimum: 2, description: "every N-th frame (index offset, offset+N, ...)"}
      first: {type: integer, minimum: 1, description: "the first N frames (SPIn-NeRF: 40 views without the object)"}
      offset: {type: integer, minimum: 0, default: 0}
      names: {type: array, items: {type: string}}
      pattern: {type: string}
  skip_missing_images:
    type: boolean
    default: false
    description: skip frames whose referenced image is missing instead of failing
  sequence:
    type: string
    description: RGB-D folders with several sequence sub-folders, the one to import
  image_folder:
    type: string
    description: image folder relative to the scene (LLFF, COLMAP)
  mask_folder:
    type: string
    description: mask folder relative to the scene
  test_mask_folder:
    type: string
    description: >
      folder relative to the scene holding the object masks of the held-out (eval) frames of a
      removal benchmark laid out as SPIn-NeRF's (its test_label/): photos taken without the object,
      the masks saying where it stood, which removal scoring scores inside; a mask is NAME.ext or
      NAME_mask.ext (NAME the frame or its image's stem), or, when no file is named after a held-out
      frame and the folder holds one per held-out frame (out_00001.png, ...), matched by position in
      natural sorted order (logged); resized to its image (nearest), also when up to 2 % taller or
      shorter than it (SPIn-NeRF's 1008x576 masks for 1008x567 photos); needs a holdout
  background:
    type: string
    enum: [white, black]
    default: white
    description: colour RGBA images are composited on
  depth:
    type: object
    additionalProperties: false
    properties:
      scale: {type: number, exclusiveMinimum: 0, description: "metres per depth unit"}
      shift: {type: integer, minimum: 0, maximum: 15, description: "right bit-shift before scaling"}
      min_confidence: {type: integer, minimum: 0, maximum: 2, default: 1}
  depth_source:
    type: string
    enum: [auto, sensor, estimated, none]
    default: auto
    description: >
      the depth every step uses (field supervision, mask lift, plane, occupancy, reprojection):
      auto: the capture's sensor depth when it has some, else estimated; sensor: the capture's
      (an error when it has none); estimated: multi-view depth from the photos and poses (rule
      estimate_depth), the capture's own depth withheld at import, never read; none: no depth
      (the field trains without, the geometry uses the stage-one field's rendered depth)
  depth_estimation:
    type: object
    additionalProperties: false
    description: options of the multi-view depth step (nerase.steps.depth)
    properties:
      method:
        type: string
        enum: [dense, sparse, colmap]
        description: >
          dense (default): plane-sweep stereo, semi-dense; sparse: SIFT matches triangulated with
          the poses held fixed (a few dozen pixels per frame at 256x192: field supervision only);
          colmap: the 3D points of the COLMAP model the capture ships, at the pixels of the photos
          that saw them (a full model aligned by its cameras, or LLFF's bare points3D.txt)
      model:
        type: string
        description: >
          method colmap: the model folder or points3D.txt (relative to the capture folder); default
          sparse/0, sparse or the folder itself with cameras, images and points3D, else points3D.txt
      n_depths: {type: integer, minimum: 8, maximum: 512, description: "depth planes of the sweep"}
      window: {type: integer, minimum: 3, maximum: 31, description: "NCC window edge in pixels (odd)"}
      neighbours: {type: integer, minimum: 1, maximum: 16, description: "source views per frame"}
      refine_poses:
        oneOf:
          - {type: string, enum: [auto]}
          - {type: boolean}
        description: >
          the poses the sweep uses: refined by bundle adjustment held near the capture's (true, false, or
          auto: when
          the capture's poses reproject feature tracks worse than 0.75 px, e.g. a phone's tracking);
          the refined poses serve the depth step only
  polycam_corrected:
    type: boolean
    default: true
    description: use Polycam's corrected_cameras / corrected_images when present
  colmap:
    type: string
    enum: [auto, always, evaluate]
    default: auto
    description: >
      auto: run the COLMAP fallback only for scenes without poses; always: pose the scene with
      COLMAP even if it has poses; evaluate: run COLMAP on the images alone and measure it
      against the scene's own poses (which are still the ones imported)
  field:
    $ref: "field.schema.yaml"
    description: this scene's radiance field options (override the config's field section)
  masks:
    type: object
    additionalProperties: false
    description: the mask step
    properties:
      method: {type: string, enum: [auto, depth, flow], default: auto, description: "propagation: depth and poses, or optical flow"}
      dilation_px: {type: integer, minimum: 0, default: 0, description: "grow every mask by this many pixels"}
      segmenter: {type: string, description: "optional ONNX segmentation model (see nerase.masks.onnx_segmenter)"}
  geometry:
    type: object
    additionalProperties: false
    description: the removal geometry step
    properties:
      plane:
        default: fit
        oneOf:
          - type: string
            enum: [fit, none]
          - type: object
            additionalProperties: false
            required: [frame, points]
            properties:
              frame: {type: string, description: "a training frame's name"}
              points:
                type: array
                minItems: 3
                maxItems: 3
                items: {type: array, minItems: 2, maxItems: 2, items: {type: number}}
        description: >
          fit: the support plane under (or behind) the object, fitted to the depth beside it (fails
          with what to do when the depth shows none); {frame, points}: the plane through three
          clicked pixels [u, v] on the support in one training frame, lifted by the depth (the last
          resort); none: no plane (principal-axes box, no never-seen area; what no photo saw is
          inpainted per frame)
      tau:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.9
        description: >
          occupancy vote (NeRaser 3.3): the least fraction of the frames observing a grid vertex
          that must vote it into the object; 1 is the classic visual hull, below 1 tolerates a few
          bad masks
  removal_truth:
    type: string
    enum: [auto, simulator, held_out, none]
    default: auto
    description: >
      what the removal is scored against. simulator: the simulator's object-free renders of the
      same cameras (auto for simulated scenes); held_out: the held-out frames are photos taken
      WITHOUT the object (a real benchmark laid out as SPIn-NeRF's: e.g. holdout {first: 40}); they
      are kept out of the mask, erase and training steps, and the stage-two fields are rendered
      at their cameras and scored against them; none: no removal metrics (auto otherwise)
  mesh:
    type: boolean
    default: false
    description: extract the stage-one field's coloured mesh (config mesh; results/{scene}/mesh)
  isolate:
    type: boolean
    default: false
    description: >
      isolate the masked object in 3D from a few views (config isolate; results/{scene}/isolate);
      scenes with masks and a support plane
  presets:
    type: array
    default: []
    description: >
      the stage-one field also trained with each of these presets at the preset's own budget
      (results/{scene}/presets/PRESET; the scene's own field options other than the budget apply):
      the accuracy-versus-time curve of every preset, gathered by the summary rule
    items:
      type: string
      enum: [fast, balanced, quality]
    uniqueItems: true
  edits:
    type: array
    default: []
    description: >
      edits of the masked object applied to the field (results/{scene}/edit/NAME; config edit;
      nerase.placement.Edit): each needs isolate and the removal chain; simulated scenes are
      scored against the simulator's truth of the edit beside a 2D cut-and-paste baseline
    items:
      type: object
      additionalProperties: false
      required: [name, kind]
      properties:
        name: {type: string, pattern: "^[A-Za-z0-9_-]+$", description: "the edit's folder name"}
        kind: {type: string, enum: [remove, move, rotate, flip, duplicate]}
        offset:
          type: array
          items: {type: number}
          minItems: 3
          maxItems: 3
          description: "move, duplicate: the shift in world units (its part along the support normal is dropped)"
        angle_deg: {type: number, description: "rotate, duplicate: the turn about the support normal through the object's centre"}
        normal:
          type: array
          items: {type: number}
          minItems: 3
          maxItems: 3
          description: "flip: the mirror plane's normal (world), the plane standing on the support through the object's centre"
  boost:
    type: boolean
    default: false
    description: >
      run NeRF This! boosting on the stage-one field (config boost; results/{scene}/boost) and
      measure the accumulation of its walked views
  remove:
    type: boolean
    description: >
      run the removal chain (masks, geometry, inpainting, stage two, path); default on for
      scenes with a prompt and simulated scenes; set true for a capture that brings its own masks
  prompt:
    description: >
      object prompt for the mask step (clicks, box, mask file or provided masks); a list of
      prompts, one per object, removes those objects together (their masks are united)
    oneOf:
      - {type: object}
      - {type: array, minItems: 1, items: {type: object}}
