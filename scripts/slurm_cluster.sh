#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, for running the workflow through the
# SLURM executor (profiles/slurm, docs/CLUSTER.md) without a site cluster.
#
#   scripts/slurm_cluster.sh start [--owner PID]   install slurm-wlm and munge if missing, start the cluster
#   scripts/slurm_cluster.sh status                say whether the cluster this script started is up
#   scripts/slurm_cluster.sh stop                  stop exactly the daemons this script started
#
# Everything it writes is in its own folder, .slurm/ in the project (gitignored; another
# with SLURM_CLUSTER_DIR=<absolute path>): slurm.conf, a munge key, state, spool, logs, the
# PIDs of the daemons it started, and bin/srun (below). Nothing goes into the system's folders:
# a slurm.conf at /etc/slurm/ whose controller is not running would make every later
# Snakemake start on the machine wait ~9 s (with the SLURM executor plugin installed, it asks
# `scontrol show config` when it is loaded). The daemons and the client commands read the
# cluster's slurm.conf through SLURM_CONF; `start` prints what to export, e.g.
#
#   export SLURM_CONF=$PWD/.slurm/slurm.conf PATH=$PWD/.slurm/bin:$PATH
#
# bin/srun: the SLURM executor's job step (snakemake-executor-plugin-slurm-jobstep) runs its
# srun with every SLURM_* variable but the job's identity removed, SLURM_CONF too, so inside a
# job a plain srun would look for the system's slurm.conf. The cluster's own srun, first on
# PATH, gives it this cluster's.
#
# --owner PID: a watchdog stops the cluster when process PID ends, whatever ends it (a test
# run killed with SIGKILL included). A start finds and stops daemons of an earlier start that
# were never stopped, and removes a /etc/slurm/slurm.conf left by an earlier version of this
# script (its first line says so; a site's is never touched).
#
# The daemons (munged, slurmctld, slurmd) run directly, without systemd, as the user who
# runs the script (root: slurmd starts jobs as their user). No accounting database: sacct
# does not work, squeue does (profiles/slurm says so to the executor).
set -euo pipefail

PROJECT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
STATE=${SLURM_CLUSTER_DIR:-$PROJECT/.slurm}
CONF=$STATE/slurm.conf
SYSTEM_CONF=/etc/slurm/slurm.conf # only to remove an earlier version's copy
MARK="# Written by scripts/slurm_cluster.sh"
SRUN=$STATE/bin/srun
SOCKET=$STATE/munge/munge.socket.2
TIMEOUT=${SLURM_CLUSTER_TIMEOUT:-60} # seconds for the node to become idle
CLUSTER=medrue-local
PARTITION=medrue
# the daemons this script starts, in start order (stopped in the reverse order)
DAEMONS=(munged slurmctld slurmd)
PACKAGES=(slurm-wlm munge)
COMMANDS=(munged mungekey slurmctld slurmd sinfo squeue sbatch scancel scontrol)

say() { echo "slurm_cluster: $*"; }
fail() {
	echo "slurm_cluster: $*" >&2
	exit 1
}

# --------------------------------------------------------------------------------------
# Install
# --------------------------------------------------------------------------------------

missing_commands() {
	local c
	for c in "${COMMANDS[@]}"; do
		PATH=$PATH:/usr/sbin:/sbin command -v "$c" >/dev/null || echo "$c"
	done
}

# apt-get, one at a time: CI installs Chromium beside the tests (scripts/browser_check.sh) while this
# installs SLURM, and a second apt-get fails at once on dpkg's lock. Both take the same lock file
# first, and wait for dpkg's lock besides (another apt-get, unattended upgrades).
apt_get() {
	flock -w 900 /var/lock/medrue-apt-get.lock apt-get -o DPkg::Lock::Timeout=600 "$@"
}

install_packages() {
	[[ -z $(missing_commands) ]] && return 0
	[[ $(id -u) -eq 0 ]] || fail "SLURM is not installed (missing: $(missing_commands | xargs)) and installing ${PACKAGES[*]} needs root"
	local start=$SECONDS log=$STATE/log/apt-get.log install=(apt_get install -y --no-install-recommends "${PACKAGES[@]}")
	# an install that fails for an old package list succeeds after an update
	if DEBIAN_FRONTEND=noninteractive "${install[@]}" >"$log" 2>&1; then
		say "installed ${PACKAGES[*]} with apt-get in $((SECONDS - start)) s"
	elif DEBIAN_FRONTEND=noninteractive apt_get update >>"$log" 2>&1 &&
		DEBIAN_FRONTEND=noninteractive "${install[@]}" >>"$log" 2>&1; then
		say "installed ${PACKAGES[*]} with apt-get (after apt-get update) in $((SECONDS - start)) s"
	else
		fail "apt-get could not install ${PACKAGES[*]}; see $log"
	fi
}

# --------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------

write_munge_key() {
	local key=$STATE/munge/munge.key
	[[ -s $key ]] && return 0
	# munged refuses a key that others can read
	(umask 077 && dd if=/dev/urandom of="$key" bs=1024 count=1 status=none)
}

write_conf() {
	local host node user
	host=$(hostname -s)
	# this machine's CPUs, sockets, cores and memory, as slurmd sees them (first line only:
	# the second is its uptime)
	node=$(slurmd -C | head -n1)
	[[ $node == NodeName=* ]] || fail "slurmd -C did not describe this machine: $node"
	user=$(id -un)
	cat >"$CONF" <<EOF
$MARK for a single-node test cluster; rewritten at each start.
ClusterName=$CLUSTER
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
# the munged this script starts, on a socket of its own (not the system's)
AuthInfo=socket=$SOCKET
# no cgroups needed: processes tracked by their parent, tasks not bound
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
# no accounting database (sacct does not work); job completions in a text file, for tests
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/linux
JobCompType=jobcomp/filetxt
JobCompLoc=$STATE/log/jobcomp.log
# finished jobs stay visible to squeue for 5 minutes (the executor's status checks)
MinJobAge=300
StateSaveLocation=$STATE/state
SlurmdSpoolDir=$STATE/spool
SlurmctldPidFile=$STATE/run/slurmctld.pid
SlurmdPidFile=$STATE/run/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=$PARTITION Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

# srun for the jobs: the executor's job step drops SLURM_CONF (see the top of this file).
write_srun() {
	local real
	real=$(PATH=/usr/bin:/bin:/usr/sbin:/sbin:$PATH command -v srun) || fail "srun not found"
	[[ $real == "$SRUN" ]] && fail "srun resolves to this cluster's own wrapper: remove $STATE/bin from PATH"
	mkdir -p "${SRUN%/*}"
	printf '%s\n' '#!/bin/sh' "# Written by scripts/slurm_cluster.sh: srun against this cluster's slurm.conf." \
		"SLURM_CONF='$CONF' exec '$real' \"\$@\"" >"$SRUN.tmp.$$"
	chmod +x "$SRUN.tmp.$$"
	mv -f "$SRUN.tmp.$$" "$SRUN"
}

# An earlier version of this script copied slurm.conf to the system's folder.
remove_old_system_conf() {
	if [[ -e $SYSTEM_CONF ]] && [[ $(head -n1 "$SYSTEM_CONF" 2>/dev/null) == "$MARK"* ]]; then
		rm -f "$SYSTEM_CONF" && say "removed $SYSTEM_CONF, left by an earlier version of this script"
	fi
	return 0
}

# --------------------------------------------------------------------------------------
# Daemons
# --------------------------------------------------------------------------------------

pid_file() { echo "$STATE/run/$1.started"; }

# The PID this script recorded for daemon $1, if that process is still that daemon.
running_pid() {
	local file pid
	file=$(pid_file "$1")
	[[ -s $file ]] || return 1
	pid=$(<"$file")
	[[ -r /proc/$pid/cmdline ]] || return 1
	# the same program, and one of ours (its command line names our state folder): a
	# recycled PID is never taken for it
	[[ $(cat /proc/"$pid"/comm 2>/dev/null) == "$1" ]] || return 1
	tr '\0' ' ' </proc/"$pid"/cmdline | grep -qF -- "$STATE/" || return 1
	echo "$pid"
}

launch() {
	local name=$1 pid
	shift
	# in a session of its own, so that the daemon outlives this script and its terminal
	setsid "$@" </dev/null >>"$STATE/log/$name.out" 2>&1 &
	pid=$!
	echo "$pid" >"$(pid_file "$name")"
	sleep 0.2
	running_pid "$name" >/dev/null || fail "$name did not start; see $STATE/log/$name.out and $STATE/log/$name.log"
}

wait_idle() {
	local deadline=$((SECONDS + TIMEOUT)) state=""
	while ((SECONDS < deadline)); do
		state=$(sinfo -h -N -o %T 2>/dev/null | head -n1 || true)
		[[ $state == idle ]] && return 0
		sleep 0.2
	done
	fail "the node did not become idle within ${TIMEOUT} s (sinfo says: ${state:-nothing}); see $STATE/log/slurmctld.log and $STATE/log/slurmd.log"
}

port_in_use() { ss -Hltn "sport = :$1" 2>/dev/null | grep -q .; }

start() {
	mkdir -p "$STATE"/{munge,state,spool,run,log}
	chmod 700 "$STATE/munge"
	remove_old_system_conf
	install_packages
	if cluster_up; then
		say "already running (PIDs $(pids | xargs)); export SLURM_CONF=$CONF PATH=$STATE/bin:\$PATH"
		return 0
	fi
	stop_daemons quiet # a partly started cluster of ours
	local port
	for port in 6817 6818; do
		port_in_use "$port" && fail "port $port is in use: another SLURM is running on this machine (not started by this script); stop it first"
	done
	write_munge_key
	write_conf
	write_srun
	export SLURM_CONF=$CONF
	local start=$SECONDS
	launch munged munged -F --force --socket="$SOCKET" --key-file="$STATE/munge/munge.key" \
		--pid-file="$STATE/run/munged.pid" --seed-file="$STATE/munge/munged.seed" \
		--log-file="$STATE/log/munged.log"
	# -c: a fresh cluster every start (no jobs or node state from the last one)
	launch slurmctld slurmctld -D -c -f "$CONF"
	launch slurmd slurmd -D -f "$CONF"
	wait_idle
	[[ -n $OWNER ]] && watch_owner "$OWNER"
	say "started in $((SECONDS - start)) s: node $(hostname -s), partition $PARTITION ($(sinfo -h -o '%c CPUs, %m MB')); PIDs $(pids | xargs)"
	say "export SLURM_CONF=$CONF PATH=$STATE/bin:\$PATH"
}

# Stop the cluster once process $1 has ended (checked every second), in a session of its own so
# that it outlives this script; it ends with the cluster (a stop by hand ends it too).
watch_owner() {
	local owner=$1
	[[ -d /proc/$owner ]] || fail "--owner $owner: no such process"
	setsid bash -c '
		while kill -0 "$1" 2>/dev/null && [[ -s "$2" ]]; do sleep 1; done
		[[ -s "$2" ]] && exec bash "$3" stop
	' watchdog "$owner" "$(pid_file slurmctld)" "${BASH_SOURCE[0]}" </dev/null >>"$STATE/log/watchdog.out" 2>&1 &
	say "watching process $owner: the cluster stops when it ends"
}

pids() {
	local d
	for d in "${DAEMONS[@]}"; do running_pid "$d" || true; done
}

cluster_up() {
	local d
	for d in "${DAEMONS[@]}"; do running_pid "$d" >/dev/null || return 1; done
}

stop_daemons() {
	local quiet=${1:-} d pid i stopped=()
	# jobs first (their processes are slurmd's children), then the daemons, newest first
	if running_pid slurmctld >/dev/null; then
		SLURM_CONF=$CONF scancel --quiet --user="$(id -un)" 2>/dev/null || true
	fi
	for ((i = ${#DAEMONS[@]} - 1; i >= 0; i--)); do
		d=${DAEMONS[i]}
		if pid=$(running_pid "$d"); then
			kill -TERM "$pid" 2>/dev/null || true
			for _ in $(seq 50); do
				[[ -d /proc/$pid ]] || break
				sleep 0.1
			done
			[[ -d /proc/$pid ]] && kill -KILL "$pid" 2>/dev/null
			stopped+=("$d ($pid)")
		fi
		rm -f "$(pid_file "$d")"
	done
	remove_old_system_conf
	[[ -n $quiet ]] && return 0
	if ((${#stopped[@]})); then say "stopped ${stopped[*]}"; else say "not running"; fi
}

status() {
	if cluster_up; then
		say "running (PIDs $(pids | xargs)); $(SLURM_CONF=$CONF sinfo -h -N -o '%N %T, %c CPUs, %m MB')"
		say "export SLURM_CONF=$CONF PATH=$STATE/bin:\$PATH"
	else
		local some
		some=$(pids | xargs)
		say "not running${some:+ (partly: PIDs $some; run stop)}"
		return 3
	fi
}

OWNER=""
if [[ ${1:-} == start && ${2:-} == --owner ]]; then
	[[ ${3:-} =~ ^[0-9]+$ ]] || fail "--owner needs a process id"
	OWNER=$3
fi
case ${1:-} in
start) start ;;
stop) stop_daemons ;;
status) status ;;
*)
	echo "usage: $0 {start [--owner PID]|stop|status}" >&2
	exit 2
	;;
esac
