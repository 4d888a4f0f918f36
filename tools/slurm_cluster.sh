#!/usr/bin/env bash
# A single-node SLURM on this machine, for trying the SLURM profile and for tests/test_cluster.py:
#
#   tools/slurm_cluster.sh start DIR   # installs SLURM and munge if missing (apt-get, as root),
#                                      # writes DIR/slurm.conf, starts munged, slurmctld, slurmd
#   export SLURM_CONF=DIR/slurm.conf   # what sbatch, squeue and the SLURM plugin then read
#   tools/slurm_cluster.sh stop DIR    # stops the daemons that start started, by their PIDs
#
# No systemd: the daemons are started directly, their state, spool, logs and PID files under
# DIR. One partition, `local`, the default, with this machine's cores and memory. No
# accounting database: the profile asks squeue, not sacct, for job states (profiles/slurm).
# Runs as root (SlurmUser=root, jobs run as their submitter). Exits non-zero with one line on
# stderr if SLURM cannot be started.
set -euo pipefail

die() {
  echo "slurm_cluster: $*" >&2
  exit 1
}

[ $# -eq 2 ] || die "usage: $0 start|stop DIR"
action=$1
dir=$(mkdir -p "$2" && cd "$2" && pwd)

# Reads a PID file; prints the PID if that process still runs.
live_pid() {
  local pid
  [ -s "$1" ] || return 1
  pid=$(cat "$1")
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null && echo "$pid"
}

stop_pid_file() {
  local pid name=$1 file=$2
  pid=$(live_pid "$file") || return 0
  kill -TERM "$pid" 2>/dev/null || true
  for _ in $(seq 50); do
    kill -0 "$pid" 2>/dev/null || {
      echo "slurm_cluster: stopped $name (pid $pid)"
      return 0
    }
    sleep 0.1
  done
  kill -KILL "$pid" 2>/dev/null || true
  echo "slurm_cluster: killed $name (pid $pid)"
}

stop() {
  # In reverse order of start; munged only if start started it (its PID file is in DIR).
  stop_pid_file slurmd "$dir/slurmd.pid"
  stop_pid_file slurmctld "$dir/slurmctld.pid"
  stop_pid_file munged "$dir/munged.pid"
  # slurmd's link to the configuration it fetched, if it points here.
  if [ -L /run/slurm/conf ] && [[ "$(readlink /run/slurm/conf)" == "$dir"/* ]]; then
    rm -f /run/slurm/conf
  fi
}

install() {
  local missing=()
  for tool in munged slurmctld slurmd sbatch; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || die "${missing[*]}: not installed, and installing needs root"
  command -v apt-get >/dev/null 2>&1 || die "${missing[*]}: not installed, and no apt-get"
  echo "slurm_cluster: installing munge and SLURM (apt-get)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >"$dir/apt.log" 2>&1 || die "apt-get update failed (log: $dir/apt.log)"
  apt-get install -y -qq --no-install-recommends munge slurmctld slurmd slurm-client \
    >>"$dir/apt.log" 2>&1 || die "apt-get install failed (log: $dir/apt.log)"
}

start_munge() {
  if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    echo "slurm_cluster: munged already runs; using it"
    return 0
  fi
  [ -s /etc/munge/munge.key ] || die "/etc/munge/munge.key: missing (the munge package makes it)"
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge
  chmod 0755 /run/munge
  # The PID file goes where munge may write it; a copy in DIR marks it as started here.
  runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid ||
    die "munged did not start (log: /var/log/munge/munged.log)"
  for _ in $(seq 50); do
    [ -s /run/munge/munged.pid ] && break
    sleep 0.1
  done
  cp /run/munge/munged.pid "$dir/munged.pid"
  munge -n | unmunge >/dev/null || die "munge -n | unmunge: munged does not answer"
}

write_conf() {
  local host cpus mem
  host=$(hostname -s)
  cpus=$(nproc)
  mem=$(free -m | awk '/^Mem:/ {print $2}')
  mkdir -p "$dir/state" "$dir/spool"
  cat >"$dir/slurm.conf" <<EOF
# Written by tools/slurm_cluster.sh: one node, this machine, no accounting.
ClusterName=paperrepro
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MailProg=/bin/true
# slurmd fetches this file from slurmctld and links it as /run/slurm/conf/slurm.conf, where
# every SLURM command looks when SLURM_CONF is unset: the SLURM plugin's srun inside a job
# drops SLURM_CONF, and /etc/slurm stays untouched.
SlurmctldParameters=enable_configless
# Finished jobs stay visible to squeue for 5 min: the profile reads their states from it.
MinJobAge=300
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
  install
  if [ -n "$(live_pid "$dir/slurmctld.pid" || true)" ]; then
    die "$dir: a cluster started here still runs (stop it first)"
  fi
  if command -v ss >/dev/null 2>&1 && ss -ltn | grep -qE ':681[78]\b'; then
    die "ports 6817/6818: another SLURM listens already"
  fi
  write_conf
  start_munge
  export SLURM_CONF=$dir/slurm.conf
  # Both daemonize and write their PID files.
  slurmctld -f "$SLURM_CONF" || {
    stop
    die "slurmctld did not start (log: $dir/slurmctld.log)"
  }
  slurmd --conf-server 127.0.0.1 || {
    stop
    die "slurmd did not start (log: $dir/slurmd.log)"
  }
  for _ in $(seq 150); do
    if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
      echo "slurm_cluster: up; export SLURM_CONF=$SLURM_CONF"
      return 0
    fi
    sleep 0.2
  done
  stop
  die "the node did not become idle in 30 s (logs: $dir/slurmctld.log, $dir/slurmd.log)"
}

case $action in
start) start ;;
stop) stop ;;
*) die "usage: $0 start|stop DIR" ;;
esac
