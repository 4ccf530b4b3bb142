#!/usr/bin/env bash
# Start a one-node SLURM (munged, slurmctld, slurmd) whose configuration and state live in DIR.
# Usage: start.sh DIR. Needs root and Debian's slurm-wlm and munge; touches nothing under /etc but
# munge's key, which it creates if missing. Prints the slurm.conf path; stop.sh DIR stops it all.
set -euo pipefail
dir=$(realpath "$1")
if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
  echo "start.sh: a slurmctld or slurmd is already running here; the tests start their own" >&2
  exit 1
fi
mkdir -p "$dir/state" "$dir/spool" "$dir/log"
host=$(hostname -s)
cores=$(nproc)
memory=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
cat > "$dir/slurm.conf" <<CONF
ClusterName=momentmatch-test
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
# A job submitted while its predecessor still completes starts within seconds, not at the next minute.
SchedulerParameters=sched_interval=2,bf_interval=2
KillWait=5
MinJobAge=30
InactiveLimit=0
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
NodeName=$host CPUs=$cores RealMemory=$memory State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
if ! pgrep -x munged >/dev/null; then
  if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    (command -v mungekey >/dev/null && mungekey --create --keyfile=/etc/munge/munge.key) \
      || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    chown munge:munge /etc/munge/munge.key 2>/dev/null || true
    chmod 0400 /etc/munge/munge.key
  fi
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
  if id munge >/dev/null 2>&1; then
    su -s /bin/sh munge -c "munged --pid-file=$dir/munged.pid" 2>/dev/null || munged --force --pid-file="$dir/munged.pid"
  else
    munged --force --pid-file="$dir/munged.pid"
  fi
  touch "$dir/munged.started"
fi
slurmctld -f "$dir/slurm.conf"
slurmd -f "$dir/slurm.conf"
for _ in $(seq 60); do
  if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
    echo "$dir/slurm.conf"
    exit 0
  fi
  sleep 0.5
done
echo "start.sh: the node did not become idle within 30 s; see $dir/log" >&2
exit 1
