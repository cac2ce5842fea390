# config/ff_field.yaml with the estimated depth supervising the field (confidence weighted):
#   .venv/bin/snakemake results_ff_field_depth/{ff_free_b,ff_free_phone,statue}/stage1/render_metrics.json \
#       --cores 2 --configfile config/ff_field.yaml config/ff_field_depth.yaml
results: results_ff_field_depth
field:
  depth_supervision: "on"
