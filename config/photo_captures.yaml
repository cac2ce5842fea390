# Captures without depth on the shared real data: photos and poses only.
#   .venv/bin/snakemake --cores 2 --keep-going --configfile config/photo_captures.yaml
#   .venv/bin/python benchmarks/photo_captures.py results_photos    # mask IoU, plane, field tables
# *_est: depth estimated from the photos (depth_source auto), here supervising stage one too
# (field: {depth_supervision: "on"}; off by default); *_none: no depth at all (the stage-one field
# unsupervised, the geometry from its rendered depth), for the side-by-side of stage one.
results: results_photos
scenes:
  demo:
    enabled: false
  statue_est:                   # the SPIn-NeRF statue: one click, masks against the capture's own
    path: ../shared/data/statue
    downscale: 2
    holdout: {every: 8}
    prompt: {frame: IMG_2708, points: [[305, 275]]}   # the most interior pixel of the given mask
    geometry: {plane: none}     # a statue on a plinth seen from the front: no support plane
    field: {depth_supervision: "on"}
  statue_none:
    path: ../shared/data/statue
    downscale: 2
    holdout: {every: 8}
    depth_source: none
    remove: false
  fox_est:                      # a mounted head on a plaque hung on a papered wall: the wall is the support
    path: ../shared/data/fox
    skip_missing_images: true
    downscale: 8
    holdout: {every: 8}
    prompt: {frame: "0002", points: [[80, 90]]}
    masks: {dilation_px: 2}
    field: {depth_supervision: "on"}
  fox_none:
    path: ../shared/data/fox
    skip_missing_images: true
    downscale: 8
    holdout: {every: 8}
    depth_source: none
    remove: false
field:
  preset: balanced
  max_time_s: 150
removal:
  stage2: {max_time_s: 120}
  path: {frames: 24}
