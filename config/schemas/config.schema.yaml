$schema: "https://json-schema.org/draft/2020-12/schema"
description: nerase workflow configuration (config/config.yaml)
type: object
additionalProperties: false
properties:
  results:
    type: string
    default: results
    description: folder all outputs go to
  seed:
    type: integer
    default: 0
    description: global random seed (simulator, SfM, training)
  device:
    type: string
    enum: [auto, cpu, cuda]
    default: auto
    description: auto picks CUDA when torch sees a GPU
  datasets:
    type: array
    default: []
    description: folders whose every sub-folder (or Polycam .zip) is a scene
    items:
      type: string
  defaults:
    $ref: "scene.schema.yaml"
    default: {}
    description: scene options applied to every scene (each scene's own options win)
  scenes:
    type: object
    default: {}
    description: >
      scenes by name: explicit (with path), simulated (with simulate), or options for a
      scene found in a dataset folder (neither path nor simulate)
    additionalProperties:
      $ref: "scene.schema.yaml"
  field:
    $ref: "field.schema.yaml"
    default: {preset: balanced}
    description: radiance field training for every scene (a scene's own field options win)
  removal:
    type: object
    default: {}
    additionalProperties: false
    description: erasing the object (NeRaser 3.7) and stage two
    properties:
      enabled:
        type: boolean
        default: true
        description: run the removal chain for scenes with masks and geometry
      inpaint:
        type: object
        default: {}
        additionalProperties: false
        properties:
          method:
            type: string
            enum: [telea, ns, fsr_fast, fsr_best, shiftmap, patch]
            default: telea
          radius: {type: integer, minimum: 1, default: 5}
          model: {type: [string, "null"], default: null, description: "user-supplied ONNX inpainting model (e.g. a LaMa export)"}
          box_margin:
            description: growth of the skipped box on its sides and top (normalized units), or auto (two stage-one voxels)
            default: auto
            oneOf:
              - {type: number, minimum: 0}
              - {type: string, enum: [auto]}
          depth_weight:
            type: number
            minimum: 0
            default: 0.0
            description: >
              the patch painter's depth term where what no photo saw is painted once and carried
              by depth (rest: carry): the weight of the squared log-depth difference against the
              squared colour difference (0: colour alone; nerase.inpaint.patch)
          nsa_paint:
            type: string
            enum: [frame, plane]
            default: frame
            description: >
              where each never-seen area is painted before it is carried: in its reference frame
              (frame), or in the support plane's rectified picture from every photo (plane:
              nerase.inpaint.mosaic; the texture the same size everywhere, every photo's view of
              the support as context), then carried to every frame
          rest:
            type: string
            enum: [carry, inpaint, field]
            default: inpaint
            description: >
              masked pixels no photo confirms (neither reprojected nor in a never-seen area):
              painted in each frame (inpaint), painted once in a few reference frames and carried
              to the others by depth (carry; baseline rest_per_frame then isolates it), or left to
              the stage-one field's skip-rendered colours (field, an ablation)
      shadows:
        type: object
        default: {}
        additionalProperties: false
        description: >
          the removed objects' cast shadows on the support plane, found from every photo and lifted
          by relighting before any variant erases (nerase.inpaint.shadow)
        properties:
          remove: {type: boolean, default: true, description: "off: the photos are not changed"}
          reach:
            type: number
            exclusiveMinimum: 0
            default: 3.0
            description: how far from the object a shadow is looked for, in the object's heights
          dark:
            type: number
            exclusiveMinimum: 0
            exclusiveMaximum: 1
            default: 0.7
            description: a cell of the plane is dark below this share of the support's lit level
          other_dark:
            type: number
            minimum: 0
            maximum: 1
            default: 0.03
            description: >
              above this share of the support dark away from the object, its texture cannot be
              told from a shadow and nothing is changed
      stage2:
        $ref: "field.schema.yaml"
        default: {}
        description: stage-two field options (over the field section)
      baselines:
        type: array
        default: [per_frame, skip, unrectified, pca_box]
        items: {type: string, enum: [per_frame, skip, unrectified, pca_box, rest_per_frame]}
        description: baselines whose erased frames are scored next to the full method
      path:
        type: object
        default: {}
        additionalProperties: false
        description: the novel camera path rendered with and without the object
        properties:
          frames: {type: integer, minimum: 2, default: 48}
          smooth: {type: number, minimum: 0, default: 3.0, description: "Gaussian smoothing of the capture path (frames)"}
          fps: {type: integer, minimum: 1, default: 24}
      stage2_baselines:
        default: false
        description: >
          also train stage two on the baselines' frames and score its renders: true (every baseline
          of removal.baselines), false, or a list of baselines
        oneOf:
          - {type: boolean}
          - type: array
            items: {type: string, enum: [per_frame, skip, unrectified, pca_box, rest_per_frame]}
  summary:
    type: object
    default: {}
    additionalProperties: false
    description: the report's figures and the results folder gathered (rules render_sheet, summary; results/summary)
    properties:
      sheet_views: {type: integer, minimum: 1, default: 4, description: "views per scene's render sheet (held-out ones first)"}
  accumulation:
    type: object
    default: {}
    additionalProperties: false
    description: the accumulation (opacity) maps of every render set, measured (nerase.steps.accumulation)
    properties:
      threshold:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.5
        description: opacity at which a pixel counts as accumulated (the accumulation ratio's threshold)
  mesh:
    type: object
    default: {}
    additionalProperties: false
    description: the stage-one field's coloured mesh (nerase.edit.mesh), for scenes with the scene option mesh (default on)
    properties:
      resolution: {type: integer, minimum: 8, default: 192, description: "marching-cubes samples along the box's longest edge"}
      opacity: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.1, description: "the surface: where one march step of the field reaches this opacity (measured best of 0.5, 0.2, 0.1, 0.05 by Chamfer on two simulated scenes)"}
      min_component: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.01, description: "connected components with fewer than this share of the faces are dropped"}
      target_faces: {type: integer, minimum: 0, default: 0, description: "decimate to about this many faces (0: no decimation)"}
      box:
        type: string
        enum: [content, scene]
        default: content
        description: "content: the field's content cube within [-1, 1]^3 of the normalized scene; scene: all of [-1, 1]^3"
  edit:
    type: object
    default: {}
    additionalProperties: false
    description: how an edit pastes the isolated object into the stage-two field (nerase.edit.place.EditConfig), for scenes with edits
    properties:
      opacity: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.02, description: "a vertex is the object's where one voxel of its density reaches this opacity"}
      dilate: {type: integer, minimum: 0, default: 1, description: "vertices the object's set is grown by (its soft edge)"}
      pad: {type: number, minimum: 0, default: 1.0, description: "the isolated box grown on every side by this many stage-one voxels"}
      floor: {type: number, minimum: 0, default: 0.5, description: "stage-one voxels above the support plane left out of the object (the support stays; measured on the demo's move: 1.0 loses the box's bottom, 20.5 dB inside the object's pixels at 0.5 against 17.7 at 1.0, 0.25 and 0.0 equal to 0.5)"}
  isolate:
    type: object
    default: {}
    additionalProperties: false
    description: the masked object isolated in 3D from a few views (nerase.edit.isolate), for scenes with masks
    properties:
      views: {type: integer, minimum: 1, default: 3, description: "masked training views the object is isolated from, spread over the masked frames"}
      beta: {type: number, minimum: 0, default: 0.5, description: "weight of the seed's prior towards the carve"}
      steps: {type: integer, minimum: 0, default: 200, description: "the seed's optimisation steps (0: the carve alone)"}
      lr: {type: number, exclusiveMinimum: 0, default: 0.1, description: "Adam's rate on the occupancy logits"}
      opacity: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: "the field's surface level: where one march step reaches this opacity (measured at 0.5: box IoU 0.94-0.98 on two simulated scenes)"}
  boost:
    type: object
    default: {}
    additionalProperties: false
    description: >
      NeRF This! boosting of the stage-one field (nerase.boost.loop), for scenes with the scene
      option boost: true; results/{scene}/boost
    properties:
      views: {type: integer, minimum: 1, default: 10, description: walked training views (synthetic training images)}
      eval_views: {type: integer, minimum: 1, default: 10, description: "walked views scored at every checkpoint, never trained on"}
      steps: {type: integer, minimum: 1, default: 1000, description: "training steps after the stage-one field, boosted and control alike"}
      every: {type: integer, minimum: 1, default: 100, description: "steps between two target replacements (the paper's 100)"}
      checkpoint_every: {type: integer, minimum: 1, default: 200, description: steps between two checkpoint-table rows}
      lr_ratio: {type: number, exclusiveMinimum: 0, default: 0.1, description: "the continuation's constant learning rates against stage one's starting ones"}
      inpaint:
        type: string
        enum: [telea, ns, fsr_fast, fsr_best, shiftmap, onnx]
        default: telea
        description: inpainting backend of the walked views' low-accumulation masks
      model: {type: string, description: "inpaint onnx: the user's inpainting model (.onnx)"}
      radius: {type: integer, minimum: 1, default: 5, description: inpainting radius (telea / ns)}
      fills: {type: integer, minimum: 1, default: 2, description: "fills averaged where the backend can vary (onnx); the paper averages two"}
      pixels:
        type: string
        enum: [all, masked]
        default: all
        description: "which pixels of a walked view train: all (the paper: the whole inpainted image) or masked (the inpainted pixels alone)"
      weight: {type: number, exclusiveMinimum: 0, default: 0.3, description: "the colour loss weight of a walked view's rays against a photo's 1 (the paper: 1); below 1 the photos win where both see the same space"}
      revive: {enum: ["off", keep, open, reopen, false], default: reopen, description: "the cells a walked view's rays (revive_rays) cross: off (false); keep (never pruned during boosting); open (reopened where stage one pruned or emptied them, and kept); reopen (reopened, then pruned again where the view has not made them dense)"}
      revive_rays: {enum: [low, mask], default: low, description: "which rays of a walked view revive the space they cross: low (its masked pixels the field renders below mask.threshold) or mask (every masked pixel, the free space in front of opaque ones included)"}
      seed: {type: integer, minimum: 0, default: 0, description: "added to the config's seed: the walks' random components"}
      walk:
        type: object
        default: {}
        additionalProperties: false
        description: camera walking (Algorithm 1; normalized scene units)
        properties:
          step: {type: number, exclusiveMinimum: 0, default: 0.15, description: how far a walked camera moves per walk step}
          jitter: {type: number, minimum: 0, default: 0.5, description: "the random component's size against the normal's"}
          steps: {type: integer, minimum: 1, default: 1, description: walk steps per walked view}
          window: {type: integer, minimum: 1, default: 4, description: pixels around the centre searched for a valid depth}
          min_acc: {type: number, minimum: 0, maximum: 1, default: 0.5, description: the opacity a centre pixel needs to count as a surface}
          max_jump: {type: number, exclusiveMinimum: 0, default: 0.1, description: "a neighbour's depth off the centre's by more than this share: a depth edge"}
          min_distance: {type: number, exclusiveMinimum: 0, default: 0.1, description: a walked camera stays at least this far from the surface point}
          bounds: {type: number, exclusiveMinimum: 0, default: 1.25, description: "a walked camera's centre stays inside [-bounds, bounds]^3"}
          tries: {type: integer, minimum: 1, default: 8, description: random components drawn before a move is given up}
      mask:
        type: object
        default: {}
        additionalProperties: false
        description: low-accumulation masks (Algorithm 2)
        properties:
          threshold: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: opacity at which a pixel counts as accumulated}
          min_ratio: {type: number, minimum: 0, maximum: 1, default: 0.5, description: below this accumulation ratio the Laplacian path is taken}
          feather: {type: number, exclusiveMinimum: 0, default: 2.0, description: sigma (pixels) of one feathering blur}
          passes: {type: integer, minimum: 1, default: 3, description: feathering + k-means rounds}
          grow: {type: integer, minimum: 0, default: 2, description: pixels the final mask is grown by}
          edge_threshold: {type: number, exclusiveMinimum: 0, default: 0.05, description: "|Laplacian| of the luminance marking an edge (Laplacian path)"}
          max_cover: {type: number, minimum: 0, maximum: 1, default: 0.95, description: "a mask covering more of the image than this: a skip"}
          min_cover: {type: number, minimum: 0, maximum: 1, default: 0.005, description: "a mask covering less than this: a skip"}
  colmap:
    type: object
    default: {}
    additionalProperties: false
    description: settings of the COLMAP (pycolmap) fallback
    properties:
      matcher:
        type: string
        enum: [exhaustive, sequential]
        default: exhaustive
      camera_model:
        type: string
        enum: [SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV]
        default: OPENCV
      max_image_size:
        type: integer
        minimum: 64
        default: 1600
      single_camera:
        type: boolean
        default: true
      refine_principal_point:
        type: boolean
        default: false
        description: let bundle adjustment refine the principal point (COLMAP keeps it centred)
