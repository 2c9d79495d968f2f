#!/usr/bin/env bash
# A throwaway single-node Slurm cluster (munged + slurmctld + slurmd) for CI, so the Slurm
# path can be tested for real rather than against a mock.
#
# Usage (as root; expects the Debian packages slurm-wlm and munge to be installed):
#   tools/slurm_local.sh start DIR   # config, state, logs, munge key and pid files all in DIR;
#                                    # prints `export SLURM_CONF=DIR/slurm.conf` on stdout,
#                                    # so `eval "$(tools/slurm_local.sh start DIR)"` works
#   tools/slurm_local.sh stop DIR    # stops only the daemons whose pid files are in DIR
#
# Optional environment: SLURM_LOCAL_TIMEOUT (seconds for start to get the node idle, 60),
# SLURM_LOCAL_CTLD_PORT (6817) and SLURM_LOCAL_SLURMD_PORT (6818), for when a system Slurm
# already holds the default ports.
set -euo pipefail

usage() { echo "usage: $0 start|stop DIR" >&2; exit 2; }
[[ $# -eq 2 ]] || usage
cmd=$1
# Slurm and munged refuse relative paths in their configuration.
dir=$(realpath -m -- "$2")

timeout_s=${SLURM_LOCAL_TIMEOUT:-60}
ctld_port=${SLURM_LOCAL_CTLD_PORT:-6817}
slurmd_port=${SLURM_LOCAL_SLURMD_PORT:-6818}

conf=$dir/slurm.conf
mdir=$dir/munge
msock=$mdir/run/munge.socket.2
# Progress and errors go to stderr: stdout carries only what the caller should eval.
log() { echo "slurm_local: $*" >&2; }

# Print the last lines of each named log so a CI failure says why without a rerun.
show_logs() {
    local f
    for f in "$@"; do
        [[ -s $f ]] || continue
        echo "----- tail of $f -----" >&2
        tail -n 40 "$f" >&2 || true
    done
}

die() { log "error: $*"; exit 1; }

# The pid in FILE if that process is alive and is the NAME daemon started with this DIR in its
# command line: a stale pid file must never lead us to signal an unrelated process.
live_pid() {
    local file=$1 name=$2 pid
    [[ -s $file ]] || return 1
    pid=$(tr -dc 0-9 <"$file")
    [[ -n $pid && -d /proc/$pid ]] || return 1
    [[ $(cat "/proc/$pid/comm" 2>/dev/null) == "$name" ]] || return 1
    tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -qF -- "$dir/" || return 1
    echo "$pid"
}

stop_daemon() {
    local file=$1 name=$2 pid i
    if ! pid=$(live_pid "$file" "$name"); then
        rm -f -- "$file"
        return 0
    fi
    log "stopping $name (pid $pid)"
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < 150; i++)); do
        [[ -d /proc/$pid ]] || break
        sleep 0.1
    done
    if [[ -d /proc/$pid ]]; then
        log "$name (pid $pid) ignored SIGTERM for 15 s; sending SIGKILL"
        kill -KILL "$pid" 2>/dev/null || true
        sleep 0.5
    fi
    rm -f -- "$file"
}

do_stop() {
    [[ -d $dir ]] || { log "nothing to stop in $dir"; return 0; }
    # Cancel leftover jobs first so no job processes outlive the slurmd that ran them.
    if live_pid "$dir/run/slurmctld.pid" slurmctld >/dev/null && [[ -f $conf ]]; then
        local jobs i
        jobs=$(SLURM_CONF=$conf squeue -h -o %A 2>/dev/null || true)
        if [[ -n $jobs ]]; then
            log "cancelling jobs: ${jobs//$'\n'/ }"
            # shellcheck disable=SC2086
            SLURM_CONF=$conf scancel $jobs 2>/dev/null || true
            for ((i = 0; i < 20; i++)); do
                [[ -z $(SLURM_CONF=$conf squeue -h -o %A 2>/dev/null || true) ]] && break
                sleep 0.5
            done
        fi
    fi
    # Reverse start order: slurmd and slurmctld still need munged while they shut down.
    stop_daemon "$dir/run/slurmd.pid" slurmd
    stop_daemon "$dir/run/slurmctld.pid" slurmctld
    stop_daemon "$mdir/run/munged.pid" munged
    log "stopped"
}

# Wait until the start's deadline for the function CHECK to succeed, failing early if the
# daemon behind PIDFILE dies.
wait_for() {
    local what=$1 pidfile=$2 name=$3 check=$4
    shift 4
    until "$check" >/dev/null 2>&1; do
        if ! live_pid "$pidfile" "$name" >/dev/null || died_fatally "$@"; then
            log "error: $name exited before $what"
            show_logs "$@"
            exit 1
        fi
        if ((SECONDS >= deadline)); then
            log "error: timed out after ${timeout_s} s waiting for $what"
            [[ $name == slurmd ]] && { SLURM_CONF=$conf sinfo -N -l >&2 || true; SLURM_CONF=$conf sinfo -R >&2 || true; }
            show_logs "$@"
            exit 1
        fi
        sleep 0.5
    done
}

# These lines mean the daemon is exiting; saying so now beats waiting out the timeout.
died_fatally() { grep -qsE "fatal:|Unable to bind listen port" "$@"; }

# The daemons fork and return before the child writes its pid file, and a child that dies
# early (bad config, port in use) leaves none; so wait for a live pid, bounded.
wait_pidfile() {
    local file=$1 name=$2
    shift 2
    local until_s=$((SECONDS + 15))
    ((until_s < deadline)) || until_s=$deadline
    until live_pid "$file" "$name" >/dev/null; do
        if ((SECONDS >= until_s)) || died_fatally "$@"; then
            log "error: $name did not stay up (no live pid in $file)"
            show_logs "$@"
            exit 1
        fi
        sleep 0.2
    done
}

munge_ok() { munge -n -S "$msock" | unmunge -S "$msock"; }
ctld_ok() { SLURM_CONF=$conf scontrol ping | grep -q UP; }
node_idle() { [[ $(SLURM_CONF=$conf sinfo -h -N -n "$host" -o %T) == idle ]]; }

do_start() {
    [[ $EUID -eq 0 ]] || die "must run as root (slurmd and SlurmUser=root need it)"
    local c
    for c in munged mungekey munge unmunge setpriv slurmctld slurmd sinfo squeue scontrol; do
        command -v "$c" >/dev/null || die "$c not found; install the Debian packages slurm-wlm and munge"
    done
    getent passwd munge >/dev/null || die "no 'munge' user; install the Debian package munge"
    for c in "$dir/run/slurmd.pid:slurmd" "$dir/run/slurmctld.pid:slurmctld" "$mdir/run/munged.pid:munged"; do
        if live_pid "${c%%:*}" "${c##*:}" >/dev/null; then
            die "${c##*:} from $dir is already running; run '$0 stop $dir' first"
        fi
    done

    # Anything that fails from here on must not leave half a cluster running.
    trap 'rc=$?; if ((rc != 0)); then log "start failed; stopping what was started"; do_stop || true; fi' EXIT

    # One budget for the whole start, as a CI step's timeout would see it.
    deadline=$((SECONDS + timeout_s))
    host=$(hostname -s)
    local cpus mem_mib
    # nproc obeys OMP_NUM_THREADS, which a CI job may set for its own reasons.
    cpus=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)
    # slurmd drains a node that reports less memory than configured; leave a 10% margin.
    mem_mib=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)

    mkdir -p -- "$dir"/{state,spool,log,run}
    # Fresh logs per start, so a failure report shows this run and not an older one.
    : >"$dir/log/slurmctld.log"
    : >"$dir/log/slurmd.log"
    rm -f -- "$dir"/log/*.stderr
    # munged checks that its key, socket, log and seed live in directories that only its
    # own user can write, so each is a munge-owned directory inside a root-owned one.
    install -d -m 0755 -o root -g root -- "$mdir"
    install -d -m 0755 -o munge -g munge -- "$mdir/run"
    install -d -m 0700 -o munge -g munge -- "$mdir/etc" "$mdir/log" "$mdir/lib"
    rm -f -- "$mdir/log/munged.log" "$mdir/log/munged.stderr"
    # A private key keeps /etc/munge untouched; the cluster is one host, so nobody else needs it.
    if [[ ! -s $mdir/etc/munge.key ]]; then
        setpriv --reuid=munge --regid=munge --init-groups \
            mungekey --create --keyfile="$mdir/etc/munge.key" >&2
    fi

    log "starting munged"
    setpriv --reuid=munge --regid=munge --init-groups \
        munged --socket="$msock" --key-file="$mdir/etc/munge.key" \
        --log-file="$mdir/log/munged.log" --pid-file="$mdir/run/munged.pid" \
        --seed-file="$mdir/lib/munged.seed" \
        </dev/null >>"$mdir/log/munged.stderr" 2>&1 ||
        { log "error: munged failed to start"; show_logs "$mdir/log/munged.stderr" "$mdir/log/munged.log"; exit 1; }
    wait_for "munged to answer" "$mdir/run/munged.pid" munged \
        munge_ok \
        "$mdir/log/munged.stderr" "$mdir/log/munged.log"

    # The node is reached over loopback so the cluster works even where the hostname does
    # not resolve; slurmctld still needs its short hostname to recognise itself.
    cat >"$conf" <<EOF
# Generated by tools/slurm_local.sh: a single-node cluster for tests.
ClusterName=local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$msock
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# slurmctld logs an error at every start when the default mail program is missing.
MailProg=$(type -P true)
# Short kill grace and job age keep test teardown and squeue listings quick.
KillWait=5
MinJobAge=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mib State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    export SLURM_CONF=$conf

    log "starting slurmctld"
    # -c: each start is a fresh cluster, never one replaying jobs or node states from a
    # previous run in the same DIR.
    slurmctld -c -f "$conf" </dev/null >>"$dir/log/slurmctld.stderr" 2>&1 ||
        { log "error: slurmctld failed to start"; show_logs "$dir/log/slurmctld.stderr" "$dir/log/slurmctld.log"; exit 1; }
    wait_pidfile "$dir/run/slurmctld.pid" slurmctld "$dir/log/slurmctld.stderr" "$dir/log/slurmctld.log"
    wait_for "slurmctld to answer" "$dir/run/slurmctld.pid" slurmctld \
        ctld_ok \
        "$dir/log/slurmctld.stderr" "$dir/log/slurmctld.log"

    log "starting slurmd"
    slurmd -f "$conf" -N "$host" </dev/null >>"$dir/log/slurmd.stderr" 2>&1 ||
        { log "error: slurmd failed to start"; show_logs "$dir/log/slurmd.stderr" "$dir/log/slurmd.log"; exit 1; }
    wait_pidfile "$dir/run/slurmd.pid" slurmd "$dir/log/slurmd.stderr" "$dir/log/slurmd.log"
    wait_for "node $host to be idle" "$dir/run/slurmd.pid" slurmd \
        node_idle \
        "$dir/log/slurmd.stderr" "$dir/log/slurmd.log" "$dir/log/slurmctld.log"

    trap - EXIT
    log "cluster up: node $host, $cpus CPUs, ${mem_mib} MiB, partition 'local' (took ${SECONDS} s)"
    echo "export SLURM_CONF=$conf"
}

case $cmd in
    start) do_start ;;
    stop) do_stop ;;
    *) usage ;;
esac
