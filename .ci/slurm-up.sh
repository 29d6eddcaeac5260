#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, for the cluster tests (tests/pipelines/test_slurm_cluster.py):
# Debian's slurm-wlm and munge, configured for this host, munged, slurmctld and slurmd started
# without systemd. Needs root. Idempotent: run it again and it only starts what is not running.
# Exit 0 once `sinfo` shows the node idle; otherwise exit 1 with the reason on the last line (the
# test then skips with it). No accounting (slurmdbd): `sacct` does not work on this cluster.
set -uo pipefail

fail() { echo "slurm-up: $*" >&2; exit 1; }
running() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }  # a daemon's pid file names a live process

[ "$(id -u)" = 0 ] || fail "needs root (apt-get, /etc/slurm, the daemons)"

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null 2>&1 || fail "apt-get update failed"
  apt-get install -y -qq slurm-wlm munge >/dev/null 2>&1 || fail "apt-get install slurm-wlm munge failed"
fi

host=$(hostname)
cpus=$(nproc)
mem_mb=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)  # leave a fifth to the system
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
conf=$(cat <<EOF
# written by .ci/slurm-up.sh: a one-node test cluster
ClusterName=local
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
ReturnToService=2
MpiDefault=none
KillWait=30
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
)
if [ "$(cat /etc/slurm/slurm.conf 2>/dev/null)" != "$conf" ]; then
  echo "$conf" > /etc/slurm/slurm.conf
  changed=1  # daemons started with another config must read this one
else
  changed=0
fi

[ -s /etc/munge/munge.key ] || mungekey -c >/dev/null 2>&1 || fail "no munge key and mungekey -c failed"
chown munge:munge /run/munge /etc/munge/munge.key 2>/dev/null
running /run/munge/munged.pid || su -s /bin/sh munge -c /usr/sbin/munged || fail "munged did not start"
munge -n </dev/null | unmunge >/dev/null 2>&1 || fail "munge cannot encode and decode a credential"

if [ "$changed" = 1 ]; then  # restart what runs with an older config (by pid file)
  for pidfile in /run/slurmd.pid /run/slurmctld.pid; do
    running "$pidfile" && kill "$(cat "$pidfile")" && sleep 2
  done
fi
running /run/slurmctld.pid || /usr/sbin/slurmctld || fail "slurmctld did not start (see /var/log/slurm/slurmctld.log)"
running /run/slurmd.pid || /usr/sbin/slurmd || fail "slurmd did not start (see /var/log/slurm/slurmd.log)"

for _ in $(seq 60); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null | head -1)
  case "$state" in
    idle|mixed|allocated) echo "slurm-up: node $host $state ($cpus CPUs, ${mem_mb} MB)"; exit 0 ;;
    down*|drain*) scontrol update nodename="$host" state=resume >/dev/null 2>&1 ;;
  esac
  sleep 1
done
fail "node $host is not idle after 60 s (state: ${state:-none}; see /var/log/slurm/)"
