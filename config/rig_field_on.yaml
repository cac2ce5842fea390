# config/rig_field.yaml with the colour camera's offset learned (nerase.field.rig):
#   .venv/bin/snakemake results_rig_field_on/{room,room_rig,labelfusion}/stage1/render_metrics.json \
#       --cores 2 --configfile config/rig_field.yaml config/rig_field_on.yaml
results: results_rig_field_on
field:
  rig_offset: "on"
