#!/usr/bin/env bash
# A real one-node Slurm cluster for the farm tests, in a folder of its own (Debian's slurm-wlm and
# munge, as root; see shared notes/slurm.md for what was learnt setting one up).
#   source tests/farm/slurm_cluster.sh; cluster_start DIR; ...; cluster_stop
# cluster_start exports SLURM_CONF (so sbatch, squeue, ... talk to this cluster) and returns 77
# with a reason on stderr where the machine cannot run one (not root, packages missing). The
# daemons run in the foreground as children of this shell and are stopped by their process ids.
GH_CLUSTER_PIDS=()

cluster_skip() {
  echo "SKIPPED: $*" >&2
  return 77
}

cluster_start() {
  local dir="$1"
  [ "$(id -u)" = 0 ] || { cluster_skip "a Slurm cluster needs root (slurmd runs jobs as users)"; return; }
  local b
  for b in munged slurmctld slurmd sbatch squeue scontrol sinfo; do
    command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] ||
      { cluster_skip "'$b' not installed (scripts/install-deps.sh installs slurm-wlm and munge)"; return; }
  done
  id munge >/dev/null 2>&1 || { cluster_skip "no munge user (package munge)"; return; }
  [ -r /etc/munge/munge.key ] || { cluster_skip "no /etc/munge/munge.key"; return; }
  mkdir -p "$dir"/{munge,state,spool,logs}
  chmod 0755 "$dir"
  chown munge:munge "$dir/munge"
  chmod 0755 "$dir/munge"
  # Ports from the folder's name, so two clusters on one machine (two test runs) do not clash.
  local base=$((20000 + $(cksum <<<"$dir" | cut -d' ' -f1) % 20000))
  local cpus mem_mb
  cpus="$(nproc)"
  mem_mb=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 8 / 10 ))
  cat >"$dir/slurm.conf" <<CONF
ClusterName=ghtest
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
MpiDefault=none
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SrunPortRange=$((base + 2))-$((base + 40))
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldLogFile=$dir/logs/slurmctld.log
SlurmdLogFile=$dir/logs/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/logs/jobcomp.txt
MinJobAge=600
KillWait=30
DefMemPerCPU=1000
NodeName=localhost CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  runuser -u munge -- /usr/sbin/munged -F --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
    --seed-file="$dir/munge/munged.seed" >"$dir/logs/munged.out" 2>&1 &
  GH_CLUSTER_PIDS+=($!)
  local i
  for i in $(seq 50); do [ -S "$dir/munge/munge.socket" ] && break; sleep 0.1; done
  [ -S "$dir/munge/munge.socket" ] || { echo "munged did not start:" >&2; cat "$dir/logs/munged.out" "$dir/munge/munged.log" >&2; return 1; }
  /usr/sbin/slurmctld -D -i -f "$SLURM_CONF" >"$dir/logs/slurmctld.out" 2>&1 &
  GH_CLUSTER_PIDS+=($!)
  /usr/sbin/slurmd -D -N localhost -f "$SLURM_CONF" >"$dir/logs/slurmd.out" 2>&1 &
  GH_CLUSTER_PIDS+=($!)
  for i in $(seq 60); do
    if sinfo -h -N -o '%T' 2>/dev/null | grep -qx idle; then
      echo "slurm cluster up: $(sinfo -h -N -o '%N %c CPUs %m MB %T'), daemons ${GH_CLUSTER_PIDS[*]}" >&2
      return 0
    fi
    sleep 1
  done
  echo "the Slurm node did not become idle:" >&2
  sinfo -N -l >&2 || true
  tail -n 20 "$dir/logs/slurmctld.log" "$dir/logs/slurmd.log" >&2 || true
  return 1
}

# Stops what cluster_start started, by process id: jobs first (their processes), then the daemons.
cluster_stop() {
  [ -n "${SLURM_CONF:-}" ] && scancel --full --signal=KILL -u root >/dev/null 2>&1 || true
  local pid
  for pid in "${GH_CLUSTER_PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${GH_CLUSTER_PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  GH_CLUSTER_PIDS=()
}
