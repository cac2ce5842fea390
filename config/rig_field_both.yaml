# config/rig_field.yaml with the colour camera's offset and each frame's own correction on top
# (nerase.field.rig, nerase.field.poses):
#   .venv/bin/snakemake results_rig_field_both/{room_rig,labelfusion}/stage1/render_metrics.json \
#       --cores 2 --configfile config/rig_field.yaml config/rig_field_both.yaml
results: results_rig_field_both
field:
  rig_offset: "on"
  pose_refinement: "on"
