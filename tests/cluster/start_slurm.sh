#!/usr/bin/env bash
# A real one-node SLURM on this machine, for the cluster integration test (CI runs it).
#
#   sudo tests/cluster/start_slurm.sh          # install if needed, configure, start, wait
#   sudo tests/cluster/start_slurm.sh stop     # stop every daemon this script started
#   tests/cluster/start_slurm.sh status        # what is running (no root needed)
#
# Installs Debian's slurm-wlm and munge (and, for job accounting, slurmdbd and MariaDB)
# through apt-get when they are missing, writes a one-node /etc/slurm/slurm.conf (this
# host, 2 CPUs, the memory slurmd reports), starts munged, [mariadbd, slurmdbd,]
# slurmctld and slurmd, and waits until `sinfo` shows the node idle.
#
# SLURM_ACCOUNTING=slurmdbd (default): slurmdbd on a local MariaDB, so `sacct` answers
#   as on a real cluster (the executor plugin's default job-status query).
# SLURM_ACCOUNTING=none: accounting_storage/none, no database; `sacct` has no data, so
#   snakemake needs `--slurm-status-command squeue` (see docs/notes/cluster.md).
#
# Idempotent: installed packages are not reinstalled, running daemons are kept when the
# configuration is unchanged (restarted when it changed), a drained node is resumed.
# A slurm.conf this script did not write is never overwritten.
set -euo pipefail

ACTION="${1:-start}"
ACCOUNTING="${SLURM_ACCOUNTING:-slurmdbd}"
CLUSTER=cavrheo
PARTITION=main
CPUS=2
MARKER="# written by cavrheo tests/cluster/start_slurm.sh"
CONF_DIR=/etc/slurm
CONF="$CONF_DIR/slurm.conf"
DBD_CONF="$CONF_DIR/slurmdbd.conf"
LOG_DIR=/var/log/slurm
STATE_DIR=/var/lib/slurm
RUN_DIR=/run/cavrheo-slurm
WAIT_S="${SLURM_START_TIMEOUT_S:-90}"

say() { echo "start_slurm: $*"; }
die() {
    echo "start_slurm: cannot start SLURM: $*" >&2
    exit 2
}

# ps, not kill -0, so that `status` also works for a user who may not signal root.
pid_alive() { [[ -s "$1" ]] && ps -p "$(cat "$1")" >/dev/null 2>&1; }

status() {
    local name pidfile
    for name in munged mariadbd slurmdbd slurmctld slurmd; do
        pidfile="$(pidfile_of "$name")"
        if pid_alive "$pidfile"; then
            say "$name running (pid $(cat "$pidfile"))"
        else
            say "$name not running"
        fi
    done
    if command -v sinfo >/dev/null; then
        timeout 10 sinfo -N -o "%N %P %t %c %m" || true
    fi
}

pidfile_of() {
    case "$1" in
    munged) echo /run/munge/munged.pid ;;
    mariadbd) echo /run/mysqld/mysqld.pid ;;
    *) echo "$RUN_DIR/$1.pid" ;;
    esac
}

stop_daemon() {
    local name="$1" pidfile pid
    pidfile="$(pidfile_of "$name")"
    if ! pid_alive "$pidfile"; then
        return 0
    fi
    pid="$(cat "$pidfile")"
    say "stopping $name (pid $pid)"
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 1 60); do
        kill -0 "$pid" 2>/dev/null || return 0
        sleep 0.5
    done
    say "$name (pid $pid) did not stop in 30 s, killing it"
    kill -KILL "$pid" 2>/dev/null || true
}

stop_all() {
    # Reverse start order; only processes recorded in this script's pid files.
    local name
    for name in slurmd slurmctld slurmdbd mariadbd munged; do
        stop_daemon "$name"
    done
}

need_root() {
    if [[ "$(id -u)" -ne 0 ]]; then
        die "must run as root (it installs packages with apt-get, writes /etc/slurm and" \
            "starts system daemons); you are $(id -un). Run: sudo $0 $ACTION"
    fi
}

install_packages() {
    local packages=(slurm-wlm munge) missing=() pkg
    if [[ "$ACCOUNTING" == slurmdbd ]]; then
        packages+=(slurmdbd mariadb-server)
    fi
    for pkg in "${packages[@]}"; do
        if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
            missing+=("$pkg")
        fi
    done
    if [[ ${#missing[@]} -eq 0 ]]; then
        say "packages present: ${packages[*]}"
        return 0
    fi
    if ! command -v apt-get >/dev/null; then
        die "packages ${missing[*]} are missing and there is no apt-get on this machine" \
            "(this script needs Debian or Ubuntu); install SLURM and munge by hand"
    fi
    say "installing ${missing[*]} with apt-get"
    local t0=$SECONDS
    apt-get update -qq || die "apt-get update failed (no network to the Debian mirror?)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null ||
        die "apt-get install ${missing[*]} failed"
    say "installed in $((SECONDS - t0)) s"
}

write_config() {
    local host memory tmp
    host="$(hostname -s)"
    # The memory the node reports, as slurmd itself measures it.
    memory="$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')"
    [[ -n "$memory" ]] || die "slurmd -C did not report RealMemory"
    if [[ -e "$CONF" ]] && ! grep -qF "$MARKER" "$CONF"; then
        die "$CONF exists and was not written by this script: refusing to overwrite" \
            "a real cluster configuration"
    fi
    mkdir -p "$CONF_DIR" "$RUN_DIR" "$LOG_DIR" "$STATE_DIR/slurmctld" "$STATE_DIR/slurmd"
    chown slurm:slurm "$LOG_DIR" "$STATE_DIR/slurmctld" "$RUN_DIR"
    tmp="$(mktemp)"
    cat >"$tmp" <<EOF
$MARKER
# One node ($host, $CPUS CPUs, ${memory} MB) for the cavrheo cluster test.
ClusterName=$CLUSTER
SlurmctldHost=$host(127.0.0.1)
SlurmUser=slurm
AuthType=auth/munge
StateSaveLocation=$STATE_DIR/slurmctld
SlurmdSpoolDir=$STATE_DIR/slurmd
SlurmctldPidFile=$RUN_DIR/slurmctld.pid
SlurmdPidFile=$RUN_DIR/slurmd.pid
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: this may run inside a container.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/linux
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
# Finished jobs stay visible to squeue/scontrol for 5 min (the plugin's squeue mode
# needs >= 120 s).
MinJobAge=300
EOF
    if [[ "$ACCOUNTING" == slurmdbd ]]; then
        cat >>"$tmp" <<EOF
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
JobCompType=jobcomp/none
EOF
    else
        cat >>"$tmp" <<EOF
AccountingStorageType=accounting_storage/none
# Without a database, every finished job is one line here (the test's proof).
JobCompType=jobcomp/filetxt
JobCompLoc=$LOG_DIR/jobcomp.log
EOF
    fi
    cat >>"$tmp" <<EOF
NodeName=$host NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$memory State=UNKNOWN
PartitionName=$PARTITION Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    CONFIG_CHANGED=0
    if ! cmp -s "$tmp" "$CONF"; then
        CONFIG_CHANGED=1
        install -m 0644 "$tmp" "$CONF"
        say "wrote $CONF ($host, $CPUS CPUs, ${memory} MB, accounting: $ACCOUNTING)"
    fi
    rm -f "$tmp"
    if [[ "$ACCOUNTING" == slurmdbd ]]; then
        tmp="$(mktemp)"
        cat >"$tmp" <<EOF
$MARKER
DbdHost=localhost
SlurmUser=slurm
StorageType=accounting_storage/mysql
StorageHost=localhost
StorageLoc=slurm_acct_db
# The database user authenticates through MariaDB's unix_socket plugin: no password.
StorageUser=slurm
PidFile=$RUN_DIR/slurmdbd.pid
LogFile=$LOG_DIR/slurmdbd.log
EOF
        if ! cmp -s "$tmp" "$DBD_CONF"; then
            CONFIG_CHANGED=1
            install -m 0600 -o slurm -g slurm "$tmp" "$DBD_CONF"
        fi
        rm -f "$tmp"
    fi
}

wait_for() {
    local what="$1" seconds="$2"
    shift 2
    local t0=$SECONDS
    until "$@" >/dev/null 2>&1; do
        if ((SECONDS - t0 > seconds)); then
            die "$what did not come up within $seconds s (see $LOG_DIR/)"
        fi
        sleep 1
    done
}

munge_ok() { munge -n | unmunge; }

start_munge() {
    if munge_ok >/dev/null 2>&1; then
        return 0
    fi
    install -d -o munge -g munge -m 0755 /run/munge
    if [[ ! -s /etc/munge/munge.key ]]; then
        runuser -u munge -- mungekey --create
    fi
    say "starting munged"
    runuser -u munge -- munged --force
    wait_for munged 20 munge_ok
}

mariadb_ok() { mariadb-admin --protocol=socket ping; }

start_mariadb() {
    if ! mariadb_ok >/dev/null 2>&1; then
        install -d -o mysql -g mysql -m 0755 /run/mysqld
        say "starting mariadbd"
        setsid mysqld_safe --pid-file=/run/mysqld/mysqld.pid \
            >"$LOG_DIR/mariadb-start.log" 2>&1 </dev/null &
        wait_for mariadbd 60 mariadb_ok
    fi
    mariadb --protocol=socket <<'EOF'
CREATE DATABASE IF NOT EXISTS slurm_acct_db;
CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED VIA unix_socket;
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';
EOF
}

dbd_ok() { sacctmgr -n list cluster; }

start_slurmdbd() {
    if ! pid_alive "$RUN_DIR/slurmdbd.pid"; then
        say "starting slurmdbd"
        slurmdbd
    fi
    wait_for slurmdbd 60 dbd_ok
    if ! sacctmgr -n -P list cluster format=cluster | grep -qx "$CLUSTER"; then
        sacctmgr -i add cluster "$CLUSTER" >/dev/null
    fi
}

node_state() { sinfo -h -N -o %t 2>/dev/null | head -1; }

node_idle() { [[ "$(node_state)" == idle ]]; }

start() {
    need_root
    local t0=$SECONDS
    install_packages
    write_config
    if [[ "$CONFIG_CHANGED" -eq 1 ]]; then
        # Daemons started on an older configuration (slurmctld, slurmd) restart.
        stop_daemon slurmd
        stop_daemon slurmctld
        stop_daemon slurmdbd
    fi
    start_munge
    if [[ "$ACCOUNTING" == slurmdbd ]]; then
        start_mariadb
        start_slurmdbd
    else
        stop_daemon slurmdbd
    fi
    if ! pid_alive "$RUN_DIR/slurmctld.pid"; then
        say "starting slurmctld"
        slurmctld
    fi
    if ! pid_alive "$RUN_DIR/slurmd.pid"; then
        say "starting slurmd"
        slurmd
    fi
    local t1=$SECONDS state
    until node_idle; do
        state="$(node_state)"
        case "$state" in
        drain* | down* | drng*)
            scontrol update nodename="$(hostname -s)" state=resume 2>/dev/null || true
            ;;
        esac
        if ((SECONDS - t1 > WAIT_S)); then
            status >&2 || true
            die "node not idle after $WAIT_S s (state: ${state:-unknown}); see $LOG_DIR/"
        fi
        sleep 1
    done
    sinfo
    say "SLURM ready in $((SECONDS - t0)) s (accounting: $ACCOUNTING)"
}

case "$ACTION" in
start) start ;;
stop)
    need_root
    stop_all
    say "stopped"
    ;;
status) status ;;
*)
    echo "usage: $0 [start|stop|status]" >&2
    exit 64
    ;;
esac
