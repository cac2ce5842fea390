# config/ff_field.yaml with per-photo appearance codes (an affine colour transform per training
# photo); render_metrics.json scores the held-out views plainly and with the colour transform
# fitted on each image's left half, scored on its right (psnr_fitted: fair to the codes):
#   .venv/bin/snakemake results_ff_field_appearance/{ff_free_b,ff_free_phone,statue}/stage1/render_metrics.json \
#       --cores 2 --configfile config/ff_field.yaml config/ff_field_appearance.yaml
results: results_ff_field_appearance
field:
  appearance: true
