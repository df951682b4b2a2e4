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
submitted=$("$root/deploy/slurm/submit.sh" "$study" 3 "$out")
echo "$submitted"
array=$(printf '%s\n' "$submitted" | sed -n 's/^shards: job \([0-9]*\).*/\1/p')
stem=$(basename "$study" .toml)
# Preemption, as a cluster does it: task 2 killed while it runs, once its
# first point is in its journal, and put back in the queue; it runs again,
# resuming from the journal, and the merge still waits for it.
journal="$out/$stem.shard-2-of-3.journal"
requeued=no
for _ in $(seq 3000); do
  if [ "$requeued" = no ] && squeue -h -j "${array}_2" -o %T 2>/dev/null | grep -q RUNNING \
    && compgen -G "$journal/point-*.points.parquet" > /dev/null; then
    done_then=$(ls "$journal" 2> /dev/null | grep -c '\.points\.parquet$' || true)
    scontrol requeue "${array}_2" && requeued=yes \
      && echo "requeued: task 2 of job $array, killed while running, $done_then point(s) in its journal"
  fi
  # A requeued job waits out a begin time (about two minutes); here it may
  # start at once (once it is pending again: asked until it is).
  if [ "$requeued" = yes ] && squeue -h -j "${array}_2" -o %r 2>/dev/null | grep -q BeginTime; then
    scontrol update JobId="${array}_2" StartTime=now 2>/dev/null || true
  fi
  [ -f "$out/merged/$stem.points.parquet" ] && break
  squeue -h | grep -q . || break
  sleep 0.2
done
[ "$requeued" = yes ] || { echo "error: task 2 was never seen running, so never requeued"; exit 1; }
sacct 2>/dev/null | tail -n +1 || true
# The task's log holds both runs (--open-mode=append): the second resumed.
grep -h "^resumed:" needle-twin-shard-"${array}"_2.log \
  || { cat needle-twin-shard-"${array}"_2.log; echo "error: the requeued task did not resume from its journal"; exit 1; }
cat needle-twin-merge-*.log
ls -l "$out/merged"
# The merged tables, after the kill and requeue, equal the unsharded study's.
"$NEEDLE_TWIN" sweep "$study" --out "$out/unsharded" > /dev/null
for t in targets points; do
  cmp "$out/merged/$stem.$t.parquet" "$out/unsharded/$stem.$t.parquet" \
    || { echo "error: the merged $t table differs from the unsharded study's"; exit 1; }
done
echo "merged after a requeue equals unsharded, byte for byte"
