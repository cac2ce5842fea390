#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine (Debian's slurmctld, slurmd and munge; no
# accounting: job states come from squeue), for the cluster check (benchmarks/slurm_demo.py):
#
#   benchmarks/slurm_local.sh start     # install (root, apt) if missing, configure, start; sinfo
#   benchmarks/slurm_local.sh stop
#
# Then .venv/bin/python benchmarks/slurm_demo.py runs a short demo through it with
# profiles/slurm and compares its outputs with a local run.
set -euo pipefail

HOST="$(hostname -s)"
CPUS="$(nproc)"
MEM_MB="$(awk '/MemTotal/ {print int($2 / 1024 * 0.85)}' /proc/meminfo)"
STATE=/var/spool/slurmctld
SPOOL=/var/spool/slurmd

start() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    [ "$(id -u)" = 0 ] || { echo "slurm_local: slurm-wlm and munge are missing and this is not root" >&2; exit 1; }
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
  fi
  if [ -s /etc/slurm/slurm.conf ] && ! grep -q "^ClusterName=nerase$" /etc/slurm/slurm.conf; then
    echo "slurm_local: /etc/slurm/slurm.conf is not this script's (a real cluster node?): not touching it" >&2
    exit 1
  fi
  mkdir -p /etc/slurm /etc/munge /var/log/slurm "$STATE" "$SPOOL" /run/munge /var/lib/munge /var/log/munge
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  fi
  chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
  chmod 400 /etc/munge/munge.key
  pgrep -x munged >/dev/null || runuser -u munge -- /usr/sbin/munged
  cat > /etc/slurm/slurm.conf <<EOF
ClusterName=nerase
SlurmctldHost=${HOST}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=${STATE}
SlurmdSpoolDir=${SPOOL}
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MinJobAge=600
NodeName=${HOST} CPUs=${CPUS} RealMemory=${MEM_MB} State=UNKNOWN
PartitionName=debug Nodes=${HOST} Default=YES MaxTime=INFINITE State=UP
EOF
  pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld
  pgrep -x slurmd >/dev/null || /usr/sbin/slurmd
  for _ in $(seq 30); do
    if sinfo -h -o "%t" 2>/dev/null | grep -qE "idle|mix|alloc"; then
      sinfo
      return 0
    fi
    sleep 1
  done
  echo "slurm_local: the node did not come up; see /var/log/slurm/" >&2
  sinfo || true
  exit 1
}

stop() {
  grep -q "^ClusterName=nerase$" /etc/slurm/slurm.conf 2>/dev/null || { echo "slurm_local: not this script's cluster" >&2; exit 1; }
  for pid in /run/slurmd.pid /run/slurmctld.pid; do
    [ -s "$pid" ] && kill "$(cat "$pid")" 2>/dev/null || true
  done
}

case "${1:-start}" in
  start) start ;;
  stop) stop ;;
  *) echo "usage: $0 start|stop" >&2; exit 2 ;;
esac
