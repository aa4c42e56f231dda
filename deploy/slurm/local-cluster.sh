#!/usr/bin/env bash
# A one-node Slurm cluster on this machine for CI and for trying the job arrays
# (docs/studies.md): Debian's slurm-wlm and munge packages, daemons started by hand
# (there is no init system), cgroup-free plugins, no accounting. Needs root.
#
#   deploy/slurm/local-cluster.sh up     # install if needed, start munged, slurmctld, slurmd
#   deploy/slurm/local-cluster.sh down   # stop the daemons that `up` started (PID files)
#
# `up` records in $STATE which daemons it started; `down` stops only those, so a cluster
# that was already running is left alone.
set -euo pipefail
STATE=/run/carvib-local-cluster
started() { grep -qxF "$1" "$STATE/started" 2>/dev/null || echo "$1" >>"$STATE/started"; }
case "${1:-}" in
up)
  export DEBIAN_FRONTEND=noninteractive
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -qq
    apt-get install -y -q slurm-wlm munge >/dev/null
  fi
  mkdir -p "$STATE"
  touch "$STATE/started"
  [ -s /etc/munge/munge.key ] || /usr/sbin/mungekey --create --force
  install -d -o munge -g munge -m 0755 /run/munge
  if ! { [ -f /run/munge/munged.pid ] && kill -0 "$(cat /run/munge/munged.pid)" 2>/dev/null; }; then
    # --force: start over a socket left by a daemon that was killed (CI ends what a
    # session left running).
    su -s /bin/sh munge -c '/usr/sbin/munged --force'
    started /run/munge/munged.pid
  fi
  for _ in $(seq 20); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.25; done
  munge -n | unmunge >/dev/null
  if [ "$(sinfo -h -o %T 2>/dev/null | head -1)" = idle ]; then
    echo "slurm: a cluster is already up"; exit 0
  fi
  H=$(hostname -s)
  getent hosts "$H" >/dev/null || echo "127.0.0.1 $H" >>/etc/hosts
  MEM=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
  mkdir -p /var/spool/slurm-local/ctld /var/spool/slurm-local/d /var/log/slurm /run/slurm
  cat >/etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=$H
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurm-local/ctld
SlurmdSpoolDir=/var/spool/slurm-local/d
SlurmctldPidFile=/run/slurm/slurmctld.pid
SlurmdPidFile=/run/slurm/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
MinJobAge=4
NodeName=$H CPUs=$(nproc) RealMemory=$MEM State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
  /usr/sbin/slurmctld || { tail -3 /var/log/slurm/slurmctld.log >&2; exit 1; }
  started /run/slurm/slurmctld.pid
  /usr/sbin/slurmd || { tail -3 /var/log/slurm/slurmd.log >&2; exit 1; }
  started /run/slurm/slurmd.pid
  for _ in $(seq 60); do
    if [ "$(sinfo -h -o %T 2>/dev/null | head -1)" = idle ]; then echo "slurm: one-node cluster up ($H)"; exit 0; fi
    sleep 0.5
  done
  echo "slurm: the node did not become idle; see /var/log/slurm/" >&2; exit 1
  ;;
down)
  [ -f "$STATE/started" ] || exit 0
  # Stop in reverse order of starting: slurmd, slurmctld, munged.
  # Only a PID that is still the daemon named by its PID file (not a reused PID).
  tac "$STATE/started" | while read -r pidfile; do
    [ -f "$pidfile" ] || continue
    pid=$(cat "$pidfile"); name=$(basename "$pidfile" .pid)
    [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$name" ] && kill "$pid" 2>/dev/null || true
  done
  rm -f "$STATE/started"
  ;;
*)
  echo "usage: $0 up|down" >&2; exit 2 ;;
esac
