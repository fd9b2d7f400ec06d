#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the tests (tests/slurm.rs) and for trying the Slurm
# executor by hand:
#
#   tests/slurm/cluster.sh start DIR   installs slurm-wlm and munge if missing (Debian), writes
#                                      DIR/slurm.conf, starts munged, slurmctld and slurmd, waits until
#                                      the node is idle; prints `export SLURM_CONF=DIR/slurm.conf`
#   tests/slurm/cluster.sh stop DIR    stops the daemons started from DIR
#
# The daemons run as root (as the tests do) with no cgroups and no accounting: one node named after
# this host, with its cores, in the partition `debug`. The ports (default 16817/16818, or
# AGGLO_SLURM_PORT and AGGLO_SLURM_PORT+1) are not Slurm's usual ones, so a real installation is left alone.
set -euo pipefail

cmd="${1:?usage: cluster.sh start|stop DIR}"
dir="$(mkdir -p "${2:?usage: cluster.sh start|stop DIR}" && cd "$2" && pwd)"
port="${AGGLO_SLURM_PORT:-16817}"

stop() {
    for d in slurmd slurmctld munged; do
        if [[ -f "$dir/$d.pid" ]]; then
            kill "$(cat "$dir/$d.pid")" 2>/dev/null || true
            rm -f "$dir/$d.pid"
        fi
    done
}

if [[ "$cmd" == stop ]]; then
    stop
    exit 0
fi
[[ "$cmd" == start ]] || { echo "cluster.sh: unknown command $cmd (start or stop)" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    if [[ $(id -u) -ne 0 ]]; then
        echo "cluster.sh: slurm-wlm and munge are not installed and this is not root: run" >&2
        echo "  sudo apt-get install slurm-wlm munge" >&2
        exit 1
    fi
    echo "cluster.sh: installing slurm-wlm and munge (Debian packages)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q slurm-wlm munge >"$dir/apt.log" 2>&1 || {
        apt-get update -q >>"$dir/apt.log" 2>&1
        apt-get install -y -q slurm-wlm munge >>"$dir/apt.log" 2>&1
    } || { echo "cluster.sh: apt-get install slurm-wlm munge failed; see $dir/apt.log" >&2; exit 1; }
fi

stop
host="$(hostname -s)"
cpus="$(nproc)"
mem_mb=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
chown munge:munge "$dir/munge" 2>/dev/null || true

# munge: its own socket in DIR, the key Debian's package made (or a new one).
key=/etc/munge/munge.key
if [[ ! -s "$key" ]]; then
    mungekey --create --keyfile="$key" --force
    chown munge:munge "$key" 2>/dev/null || true
    chmod 0400 "$key"
fi
socket="$dir/munge/munge.socket"
runuser -u munge -- /usr/sbin/munged --socket="$socket" --pid-file="$dir/munge/munged.pid" \
    --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" --key-file="$key"
cp "$dir/munge/munged.pid" "$dir/munged.pid"

cat >"$dir/slurm.conf" <<CONF
# Written by tests/slurm/cluster.sh: a one-node cluster for agglo's tests.
ClusterName=agglo-test
SlurmctldHost=$host
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool/%n
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=3600
KillWait=5
SchedulerParameters=defer_batch=0
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
/usr/sbin/slurmctld -f "$SLURM_CONF" -i
/usr/sbin/slurmd -f "$SLURM_CONF"

for _ in $(seq 1 100); do
    state="$(sinfo -h -n "$host" -o %T 2>/dev/null || true)"
    if [[ "$state" == idle* ]]; then
        echo "export SLURM_CONF=$SLURM_CONF"
        exit 0
    fi
    sleep 0.2
done
echo "cluster.sh: the node did not become idle (state: ${state:-none}); see $dir/slurmctld.log and $dir/slurmd.log" >&2
tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
exit 1
