#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the Slurm executor's tests and measurements
# (Debian bookworm packages slurmctld, slurmd, slurm-client and munge; run as root; no systemd).
#
#   scripts/slurm.sh start    start munged, slurmctld and slurmd; wait until the node is idle
#   scripts/slurm.sh stop     stop them (slurmd, slurmctld, munged), waiting for each to exit
#   scripts/slurm.sh status   print whether the controller answers
#
# Both start and stop are idempotent. State, logs and pid files go to $JC_SLURM_DIR
# (default /tmp/jc-slurm). The node offers $JC_SLURM_CPUS CPUs (default: nproc).
# /etc/slurm/slurm.conf is written only if it is missing or was written by this script, so a
# machine that is part of a real cluster is never reconfigured.
set -euo pipefail

T=${JC_SLURM_DIR:-/tmp/jc-slurm}
CONF=/etc/slurm/slurm.conf
MARK="# written by jetcodesign scripts/slurm.sh"
START_DEADLINE_S=${JC_SLURM_START_DEADLINE_S:-30}
STOP_DEADLINE_S=15

die() { echo "slurm.sh: $*" >&2; exit 1; }

# Waits until "$@" succeeds, at most $1 seconds (polling every 0.2 s); fails otherwise.
wait_for() {
  local deadline=$(( $(date +%s) + $1 )); shift
  until "$@" >/dev/null 2>&1; do
    [ "$(date +%s)" -lt "$deadline" ] || return 1
    sleep 0.2
  done
}

alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
munge_ok() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }
node_idle() { [ "$(sinfo -h -o %T 2>/dev/null)" = idle ]; }

write_conf() {
  if [ -e "$CONF" ] && ! grep -qxF "$MARK" "$CONF"; then
    die "$CONF exists and was not written by this script; refusing to overwrite a real cluster's configuration"
  fi
  local host cpus mem
  host=$(hostname -s)
  cpus=${JC_SLURM_CPUS:-$(nproc)}
  mem=$(free -m | awk '/^Mem:/ { printf "%d", $2 * 0.8 }')
  mkdir -p "$(dirname "$CONF")"
  cat >"$CONF.tmp" <<EOF
$MARK
ClusterName=jc
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$T/log/jobcomp.txt
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
MailProg=/bin/true
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$CONF.tmp" "$CONF"
}

start() {
  for tool in munged slurmctld slurmd sbatch; do
    command -v "$tool" >/dev/null || die "$tool not found: apt-get install --no-install-recommends slurmctld slurmd slurm-client munge"
  done
  if alive "$T/slurmctld.pid" && alive "$T/slurmd.pid" && scontrol ping >/dev/null 2>&1; then
    echo "slurm.sh: already running (state in $T)"
    return
  fi
  mkdir -p "$T/state" "$T/spool" "$T/log"
  local key=/etc/munge/munge.key
  [ -s "$key" ] || mungekey --create --keyfile="$key"
  chown munge:munge "$key"
  chmod 0400 "$key"
  install -d -o munge -g munge -m 0755 /run/munge
  munge_ok || runuser -u munge -- /usr/sbin/munged
  wait_for 10 munge_ok || die "munged does not answer (see /var/log/munge/munged.log)"
  write_conf
  alive "$T/slurmctld.pid" || slurmctld -c
  alive "$T/slurmd.pid" || slurmd
  if ! wait_for "$START_DEADLINE_S" node_idle; then
    die "the node is not idle after ${START_DEADLINE_S} s (sinfo: $(sinfo -h -o %T 2>&1)); logs in $T/log"
  fi
  echo "slurm.sh: one-node cluster up ($(sinfo -h -o '%P %c CPUs %T'); state in $T)"
}

# Stops the process of pid file $1 (SIGTERM, then SIGKILL after the deadline).
stop_pid() {
  alive "$1" || { rm -f "$1"; return 0; }
  local pid
  pid=$(cat "$1")
  kill "$pid"
  if ! wait_for "$STOP_DEADLINE_S" sh -c "! kill -0 $pid"; then
    echo "slurm.sh: process $pid ($1) did not exit in ${STOP_DEADLINE_S} s; killing it" >&2
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$1"
}

stop() {
  stop_pid "$T/slurmd.pid"
  stop_pid "$T/slurmctld.pid"
  stop_pid /run/munge/munged.pid
  echo "slurm.sh: stopped"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status)
    if scontrol ping >/dev/null 2>&1; then
      echo "up: $(sinfo -h -o '%P %c CPUs %T')"
    else
      echo "down"; exit 1
    fi ;;
  *) die "usage: scripts/slurm.sh start|stop|status" ;;
esac
