$schema: "https://json-schema.org/draft/2020-12/schema"
description: stage-one / stage-two radiance field training (nerase.field.train.TrainConfig)
type: object
additionalProperties: false
properties:
  preset:
    type: string
    enum: [fast, balanced, quality]
    description: "fast (1.5 min), balanced (5 min), quality (15 min, up to 192^3) on 2 CPU cores"
  max_time_s: {type: number, exclusiveMinimum: 0, description: "training time budget"}
  max_steps: {type: integer, minimum: 1}
  lr_decay_steps: {type: integer, minimum: 1, description: "the learning rates decay to lr_final_ratio over min(this, max_steps) steps, then hold"}
  batch_rays: {type: integer, minimum: 64}
  resolution_schedule:
    type: array
    description: "[[step, grid vertices per axis], ...] coarse to fine"
    items:
      type: array
      prefixItems: [{type: integer, minimum: 0}, {type: integer, minimum: 2}]
      minItems: 2
      maxItems: 2
  content:
    enum: [auto, depth, field, "off", false]
    description: "the grid's frame: fitted to the depth's points, to the coarse field, auto (depth if any), off"
  prune_weight: {type: number, minimum: 0, description: "empty cells no training sample weighted above this (0: off)"}
  prune_every: {type: integer, minimum: 1}
  prune_start: {type: integer, minimum: 0}
  pose_refinement:
    enum: [auto, "on", "off", true, false]
    description: "per-image camera corrections learned with the field: auto (where COLMAP made the poses), on, off"
  pose_lr: {type: number, exclusiveMinimum: 0, description: "Adam's rate on the pose corrections"}
  pose_start: {type: integer, minimum: 0, description: "steps before the pose corrections learn"}
  rig_offset:
    enum: [auto, "on", "off", true, false]
    description: "the colour camera's rigid offset and focal scale, one for every frame, learned with the field: auto (sensor depth), on, off"
  rig_lr: {type: number, exclusiveMinimum: 0, description: "Adam's rate on the colour camera's offset"}
  sh_degree: {type: integer, enum: [0, 1, 2]}
  lr_density: {type: number, exclusiveMinimum: 0}
  lr_color: {type: number, exclusiveMinimum: 0}
  lr_final_ratio: {type: number, exclusiveMinimum: 0, maximum: 1}
  tv_density: {type: number, minimum: 0}
  tv_color: {type: number, minimum: 0}
  distortion_weight: {type: number, minimum: 0, description: "mip-NeRF 360 distortion loss weight (0: off)"}
  density_shift: {type: number}
  step_ratio: {type: number, exclusiveMinimum: 0}
  occupancy_tau: {type: number, minimum: 0}
  occupancy_every: {type: integer, minimum: 1, description: "steps between two updates of the occupancy grid that skips empty space"}
  occupancy_warmup: {type: integer, minimum: 0, description: "steps before the occupancy grid first skips space"}
  near: {type: number, minimum: 0}
  far: {type: number, exclusiveMinimum: 0, description: "where each ray's march ends (normalized units)"}
  jitter: {type: boolean, description: "random start per training ray within one march step"}
  depth_weight: {type: number, minimum: 0, description: "0 turns depth supervision off"}
  depth_supervision:
    enum: [auto, "on", "off", true, false]
    description: "auto: the capture's own depth supervises, estimated depth does not; on (true): any depth; off (false): none"
  depth_sigma: {type: number, exclusiveMinimum: 0, description: "depth loss scale, normalized units"}
  exclude_mask: {type: boolean, description: "leave the object's pixels out of the loss"}
  appearance: {type: boolean, description: "per-image colour (exposure / white balance) codes"}
  appearance_lr: {type: number, exclusiveMinimum: 0, description: "Adam's rate on the appearance codes"}
  backend:
    enum: [auto, numba, torch]
    description: "auto: numba kernels on the CPU, torch on CUDA; numba (CPU only); torch (any device)"
  background: {type: string, enum: [auto, white, black]}
  eval_every_s: {type: number, exclusiveMinimum: 0}
  eval_at_s:
    type: [array, "null"]
    items: {type: number, minimum: 0}
    description: "explicit evaluation times (training seconds), else one every eval_every_s"
  eval_max_views: {type: integer, minimum: 0}
