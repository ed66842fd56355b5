#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, for trying launcher=slurm and for the slow tests of
# tests/test_slurm_cluster.py (docs/cluster.md, "A SLURM cluster on one machine").
#
#   tests/slurm-localhost.sh start [--install]   # configure, start, wait until the node is idle
#   tests/slurm-localhost.sh stop                # stop the daemons (the state folder is kept)
#   tests/slurm-localhost.sh status              # sinfo and squeue, or exit 1 if it is down
#   eval "$(tests/slurm-localhost.sh env)"       # SLURM_CONF for sinfo, sbatch and catalyst
#
# --install runs `apt-get install -y slurm-wlm munge` (Debian/Ubuntu, as root). Everything else
# lives in one folder, $SLURM_LOCALHOST_DIR (default /tmp/catalyst-slurm): the munge key and
# socket, slurm.conf, the daemons' state, spool, pid and log files. Nothing under /etc is read or
# written, so a machine's own SLURM or munge setup is left alone; the client commands find this
# cluster through SLURM_CONF, which `env` prints (the slow tests look in the default folder when
# SLURM_CONF is not set).
#
# The settings are the ones that work in a container without systemd or a writable cgroup tree:
# proctrack/linuxproc (jobs are tracked by their process tree), task/none, no accounting, and
# the daemons run as the user who starts them (root in a container; jobs then run as root).
# CPUS (default 2) is the node's CPU count; its memory is this machine's, less 512 MB.
set -euo pipefail

DIR=${SLURM_LOCALHOST_DIR:-/tmp/catalyst-slurm}
CPUS=${CPUS:-2}
NODE=$(hostname -s)
CONF=$DIR/slurm.conf
SOCKET=$DIR/munge/munge.socket.2

usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }

alive() { [[ -f $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

install() {
    if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y slurm-wlm munge
    fi
}

configure() {
    mkdir -p "$DIR"/{munge,state,spool,log,run}
    chmod 711 "$DIR/munge"  # munged: the socket folder must be searchable by all
    if [[ ! -f $DIR/munge/munge.key ]]; then
        dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
        chmod 400 "$DIR/munge/munge.key"
    fi
    local mem_mb
    mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 - 512 ))
    cat > "$CONF" <<EOF
# written by tests/slurm-localhost.sh: one node, $NODE, with $CPUS CPUs
ClusterName=catalyst-localhost
SlurmctldHost=$NODE
SlurmUser=$(id -un)
SlurmdUser=$(id -un)
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCKET
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool/%n
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldPort=${SLURMCTLD_PORT:-6817}
SlurmdPort=${SLURMD_PORT:-6818}
# no cgroups: a container has no writable cgroup tree
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
ReturnToService=2
# a cancelled or finished job's processes get this long to exit before SIGKILL
KillWait=5
MinJobAge=60
NodeName=$NODE CPUs=$CPUS RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
    [[ ${1:-} == --install ]] && install
    command -v slurmctld >/dev/null || {
        echo "slurm-wlm is not installed: run '$0 start --install' (as root)" >&2; exit 1; }
    configure
    export SLURM_CONF=$CONF
    if ! alive "$DIR/run/munged.pid"; then
        munged --force --socket="$SOCKET" --key-file="$DIR/munge/munge.key" \
            --pid-file="$DIR/run/munged.pid" --log-file="$DIR/log/munged.log" \
            --seed-file="$DIR/munge/munged.seed"
    fi
    alive "$DIR/run/slurmctld.pid" || slurmctld
    alive "$DIR/run/slurmd.pid" || slurmd
    local deadline=$((SECONDS + 60))
    until sinfo -h -N -o '%t' 2>/dev/null | grep -qx 'idle'; do
        if (( SECONDS > deadline )); then
            echo "the node did not become idle in 60 s; logs in $DIR/log:" >&2
            sinfo -N -l >&2 || true
            tail -n 20 "$DIR"/log/*.log >&2
            exit 1
        fi
        sleep 0.5
    done
    sinfo -N
    echo "export SLURM_CONF=$CONF"
}

stop() {
    local name pid
    for name in slurmd slurmctld munged; do
        if alive "$DIR/run/$name.pid"; then
            pid=$(cat "$DIR/run/$name.pid")
            kill "$pid"
            for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
            echo "stopped $name ($pid)"
        fi
    done
}

status() {
    alive "$DIR/run/slurmctld.pid" && alive "$DIR/run/slurmd.pid" || {
        echo "not running (state folder $DIR)" >&2; exit 1; }
    export SLURM_CONF=$CONF
    sinfo -N
    squeue
}

case ${1:-} in
    start) start "${2:-}" ;;
    stop) stop ;;
    status) status ;;
    env) echo "export SLURM_CONF=$CONF" ;;
    *) usage ;;
esac
