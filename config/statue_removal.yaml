# The removal chain on the shared statue capture (LLFF photos with given masks, no depth):
#   .venv/bin/snakemake --cores 2 --configfile config/statue_removal.yaml
# Depth is estimated from the photos (depth_source auto: rule estimate_depth) for every step.
# With geometry.plane: none the box follows the occupancy and what no photo saw is inpainted per frame.
scenes:
  demo:
    enabled: false
  statue:
    path: ../shared/data/statue
    downscale: 2                # images_2 (504x378) and its masks
    holdout: {every: 8}
    remove: true                # the capture brings its own masks
    masks: {dilation_px: 3}
    # the statue stands on a plinth seen from the front: no support plane under it that the photos
    # show (the plinth's front face), so no plane is used
    geometry: {plane: none}
field:
  preset: balanced
  max_time_s: 240
removal:
  stage2: {max_time_s: 180}
