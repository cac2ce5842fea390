# Every job submitted to SLURM by snakemake-executor-plugin-slurm (pip install -e '.[slurm]'):
#   snakemake --profile profiles/slurm [--configfile ...]
# Each rule's threads become --cpus-per-task, resources.mem_mb --mem and resources.runtime
# (minutes) --time. The GPU rules (train_stage1, train_stage2, train_preset, boost, edit) ask for one
# GPU with --set-resources RULE:gres=gpu:1 and the config's device: cuda; profiles/slurm-gpu does both.
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
keep-going: true
# squeue tells a job's state: clusters without accounting (no slurmdbd, sacct refused) work too
slurm-status-command: squeue
default-resources:
  mem_mb: 2000
  runtime: 30
