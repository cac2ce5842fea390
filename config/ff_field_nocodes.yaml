# config/ff_field.yaml with ff_free_phone trained WITHOUT appearance codes (a simulated scene whose
# spec drifts in exposure gets them from discovery by default): what the codes give on a drifting
# capture, against results_ff_field's ff_free_phone (codes on):
#   .venv/bin/snakemake results_ff_field_nocodes/ff_free_phone/stage1/render_metrics.json \
#       --cores 2 --configfile config/ff_field.yaml config/ff_field_nocodes.yaml
results: results_ff_field_nocodes
scenes:
  ff_free_phone:
    field: {appearance: false}
