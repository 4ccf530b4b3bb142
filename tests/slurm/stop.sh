#!/usr/bin/env bash
# Stop what start.sh DIR started: its jobs, slurmd, slurmctld, and munged if start.sh started it.
dir=$(realpath "$1")
export SLURM_CONF="$dir/slurm.conf"
scancel --full --quiet --user="$(id -un)" 2>/dev/null || true
for daemon in slurmd slurmctld; do
  if [ -s "$dir/$daemon.pid" ]; then kill "$(cat "$dir/$daemon.pid")" 2>/dev/null || true; fi
done
if [ -e "$dir/munged.started" ] && [ -s "$dir/munged.pid" ]; then kill "$(cat "$dir/munged.pid")" 2>/dev/null || true; fi
sleep 1
exit 0
