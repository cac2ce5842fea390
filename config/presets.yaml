# The accuracy-versus-time curve of each field preset (fast / balanced / quality at their own
# budgets) on fox /8, lego /4 and the demo; with config/shared_data.yaml:
#   .venv/bin/python benchmarks/presets.py
scenes:
  demo:
    enabled: true
    presets: [fast, balanced, quality]
  fox:
    presets: [fast, balanced, quality]
  lego:
    presets: [fast, balanced, quality]
  statue:
    enabled: false
  labelfusion:
    enabled: false
