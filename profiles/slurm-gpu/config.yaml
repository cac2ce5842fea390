# profiles/slurm with one GPU (gres gpu:1) for the rules that train or render a field on it, and
# the field on CUDA: snakemake --profile profiles/slurm-gpu
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
keep-going: true
slurm-status-command: squeue
config:
  - device=cuda
default-resources:
  mem_mb: 2000
  runtime: 30
set-resources:
  train_stage1:
    gres: "gpu:1"
  train_stage2:
    gres: "gpu:1"
  train_preset:
    gres: "gpu:1"
  boost:
    gres: "gpu:1"
  edit:
    gres: "gpu:1"
  render_stage1:
    gres: "gpu:1"
  render_stage2:
    gres: "gpu:1"
  render_path:
    gres: "gpu:1"
