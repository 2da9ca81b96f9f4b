#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for trying and testing
# `gauntlet campaign shard` under a real scheduler (issue #17): munge, one
# slurmctld and one slurmd, as root, without systemd, no accounting.
#
#   scripts/slurm-local.sh start [CPUS]   # CPUS the node advertises (default 8)
#   eval "$(scripts/slurm-local.sh env)"  # SLURM_CONF for sbatch, squeue, scancel...
#   scripts/slurm-local.sh stop
#
# Needs Debian's slurm-wlm and munge (`apt-get install slurm-wlm munge`;
# scripts/test installs them, as root). State, logs and the config live in
# $GAUNTLET_SLURM_DIR (default /tmp/gauntlet-slurm). The node may advertise
# more CPUs than the machine has (SlurmdParameters=config_overrides), so an
# array of several tasks runs at once on a 2-core machine.
set -euo pipefail
dir="${GAUNTLET_SLURM_DIR:-/tmp/gauntlet-slurm}"
conf="$dir/slurm.conf"
host="$(hostname -s)"

write_conf() {
    local cpus="$1"
    mkdir -p "$dir/state" "$dir/spool" "$dir/log"
    cat > "$conf" <<EOF
ClusterName=gauntlet
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SlurmdParameters=config_overrides
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
MaxArraySize=1001
KillWait=5
InactiveLimit=0
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
    local cpus="${1:-8}"
    command -v slurmctld >/dev/null || { echo "slurm-wlm is not installed (apt-get install slurm-wlm munge)" >&2; exit 1; }
    export SLURM_CONF="$conf"
    if [ -s "$conf" ] && sinfo -h -N -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed|allocated)'; then
        echo "slurm is already up; SLURM_CONF=$conf"
        return 0
    fi
    write_conf "$cpus"
    if ! pgrep -x munged >/dev/null; then
        mkdir -p /run/munge && chown munge:munge /run/munge
        [ -s /etc/munge/munge.key ] || { mungekey --create 2>/dev/null || create-munge-key -f; }
        chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
        su -s /bin/sh munge -c munged
    fi
    slurmctld
    slurmd
    # Up when the node answers idle (well under a minute).
    for _ in $(seq 1 120); do
        if sinfo -h -N -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed|allocated)'; then
            echo "slurm is up: node $host, $cpus CPUs; SLURM_CONF=$conf"
            return 0
        fi
        sleep 0.5
    done
    echo "slurm did not come up; logs in $dir/log" >&2
    tail -n 20 "$dir/log/"*.log >&2 || true
    exit 1
}

stop() {
    for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid"; do
        if [ -s "$pidfile" ]; then
            kill "$(cat "$pidfile")" 2>/dev/null || true
        fi
    done
    pkill -x slurmd 2>/dev/null || true
    pkill -x slurmctld 2>/dev/null || true
}

case "${1:-}" in
    start) start "${2:-8}" ;;
    stop) stop ;;
    env) echo "export SLURM_CONF=$conf" ;;
    *) echo "usage: $0 start [CPUS] | stop | env" >&2; exit 2 ;;
esac
