#!/usr/bin/env bash
# A single-node Slurm on this machine (Debian's slurm-wlm and munge), then a
# small study through it: deploy/slurm/submit.sh with 3 shards and the merge.
#   deploy/slurm/local.sh [STUDY.toml]      (as root; default assets/study.toml)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
study=${1:-$root/assets/study.toml}
cd "$root"
cargo build --release --quiet
export NEEDLE_TWIN=$root/target/release/needle-twin
if ! command -v slurmctld >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
host=$(hostname -s)
cpus=$(nproc)
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=needle-twin
SlurmctldHost=$host
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ReturnToService=2
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
[ -f /etc/munge/munge.key ] || { dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null; chown munge:munge /etc/munge/munge.key 2>/dev/null || true; chmod 400 /etc/munge/munge.key; }
chown munge:munge /run/munge 2>/dev/null || true
pgrep -x munged >/dev/null || munged --force 2>/dev/null || su -s /bin/sh munge -c munged
pgrep -x slurmctld >/dev/null || slurmctld
pgrep -x slurmd >/dev/null || slurmd
for _ in $(seq 30); do sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break; sleep 1; done
sinfo
out=$(mktemp -d)
cd "$out"
"$root/deploy/slurm/submit.sh" "$study" 3 "$out"
stem=$(basename "$study" .toml)
for _ in $(seq 600); do
  [ -f "$out/merged/$stem.points.parquet" ] && break
  squeue -h | grep -q . || break
  sleep 1
done
sacct 2>/dev/null | tail -n +1 || true
cat needle-twin-merge-*.log
ls -l "$out/merged"
