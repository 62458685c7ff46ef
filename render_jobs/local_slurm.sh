#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, for tests and for trying `scenegen submit`
# without a cluster. Needs root (Debian/Ubuntu packages; no systemd or cgroups needed).
#
#   render_jobs/local_slurm.sh install        apt-get install slurmctld slurmd slurm-client munge
#   render_jobs/local_slurm.sh start DIR      config, state and logs under DIR; waits until idle
#   render_jobs/local_slurm.sh stop DIR       stops the daemons it started, by PID
#
# Then: export SLURM_CONF=DIR/slurm.conf; sbatch / squeue / scontrol work.
set -euo pipefail
cmd=${1:?usage: local_slurm.sh install|start DIR|stop DIR}

do_install() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
        && command -v sbatch >/dev/null && command -v munged >/dev/null; then
        return 0
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
}

start() {
    local dir=${1:?start DIR}
    mkdir -p "$dir"/{state,spool,log}
    dir=$(cd "$dir" && pwd)
    # munge: a key, then the daemon (as the munge user) with its socket under /run/munge
    if [ ! -s /etc/munge/munge.key ]; then
        if command -v mungekey >/dev/null; then mungekey --create --force >/dev/null 2>&1 || true; fi
        if [ ! -s /etc/munge/munge.key ]; then
            dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
        fi
        chown munge:munge /etc/munge/munge.key; chmod 400 /etc/munge/munge.key
    fi
    install -d -o munge -g munge -m 0755 /run/munge
    if ! munge -n >/dev/null 2>&1; then
        runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid
        for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
        cp /run/munge/munged.pid "$dir/munged.pid" 2>/dev/null || true
    fi
    local host node
    host=$(hostname -s)
    node=$(slurmd -C | head -n1 | sed 's/ UpTime=.*//')
    cat > "$dir/slurm.conf" <<CONF
ClusterName=scenegen-local
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerParameters=batch_sched_delay=0
MailProg=/bin/true
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=local Nodes=${host} Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF=$dir/slurm.conf
    slurmctld -f "$SLURM_CONF"
    slurmd -f "$SLURM_CONF"
    for _ in $(seq 300); do  # slurmd writes its pid file only after it registers
        if [ -s "$dir/slurmd.pid" ] && sinfo -h -o %T 2>/dev/null | grep -q idle; then
            echo "SLURM_CONF=$SLURM_CONF"
            return 0
        fi
        sleep 0.1
    done
    echo "local SLURM did not come up; see $dir/log/" >&2
    tail -n 20 "$dir"/log/*.log >&2 || true
    return 1
}

stop() {
    local dir=${1:?stop DIR} pids=()
    for f in slurmd slurmctld munged; do
        if [ -s "$dir/$f.pid" ]; then pids+=("$(cat "$dir/$f.pid")"); fi
    done
    [ ${#pids[@]} = 0 ] && return 0
    kill "${pids[@]}" 2>/dev/null || true
    for _ in $(seq 100); do
        alive=0
        for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
        [ $alive = 0 ] && return 0
        sleep 0.1
    done
    kill -9 "${pids[@]}" 2>/dev/null || true
}

case $cmd in
    install) do_install ;;
    start) start "${2:-}" ;;
    stop) stop "${2:-}" ;;
    *) echo "unknown command $cmd" >&2; exit 2 ;;
esac
