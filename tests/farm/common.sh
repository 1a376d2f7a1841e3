# Shared by the farm scripts: the kinetrace binary, tiny jobs, checks on outputs.
# Sourced, not run. Needs: cargo (or KINETRACE=/path/to/kinetrace), python3.

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)

say() { printf '[%s %5ss] %s\n' "$(basename "$0")" "$SECONDS" "$*"; }
die() { say "FAILED: $*" >&2; exit 1; }

# The kinetrace binary: $KINETRACE, else built here (the test profile's optimised deps).
kinetrace_binary() {
    if [ -n "${KINETRACE:-}" ]; then
        [ -x "$KINETRACE" ] || die "KINETRACE=$KINETRACE is not executable"
    else
        (cd "$ROOT" && cargo build -q --bin kinetrace) || die "cargo build failed"
        KINETRACE=$ROOT/target/debug/kinetrace
    fi
    export KINETRACE
}

# write_job FILE NAME FRAMES WIDTH HEIGHT SPP [RIG_DIR]: a job of the bundled leg walk, output
# in out/. RIG_DIR is the folder of leg.rig.json and walk.clip.json as the job names it
# (default: the bundled example's absolute path; `.` for files copied beside the job).
write_job() {
    local file=$1 name=$2 frames=$3 w=$4 h=$5 spp=$6 ex=${7:-$ROOT/examples/leg_walk}
    cat > "$file" <<EOJ
{
  "version": 1,
  "name": "$name",
  "rig": { "path": "$ex/leg.rig.json" },
  "clip": { "kind": "keyframes", "path": "$ex/walk.clip.json" },
  "frames": "$frames",
  "render": { "width": $w, "height": $h, "spp": $spp, "max_depth": 3, "seed": 11 },
  "output": { "dir": "out" }
}
EOJ
}

# same_frames A B NAME FRAMES...: the EXRs and PNGs of NAME in folders A and B are equal bytes.
same_frames() {
    local a=$1 b=$2 name=$3 f ext
    shift 3
    for f in "$@"; do
        for ext in exr png; do
            local p; p=$(printf '%s.%04d.%s' "$name" "$f" "$ext")
            cmp -s "$a/$p" "$b/$p" || die "$p differs between $a and $b (or is missing)"
        done
    done
}

# report_check REPORT FRAMES...: the merged report lists exactly these frames and none missing.
report_check() {
    python3 - "$@" <<'EOPY' || die "merged report $1 is not complete"
import json, sys
path, frames = sys.argv[1], [int(f) for f in sys.argv[2:]]
r = json.load(open(path))
got = [f["frame"] for f in r["frames"]]
missing = r["summary"].get("frames_missing") or []
if got != frames or missing:
    sys.exit(f"{path}: frames {got}, missing {missing}; expected {frames}")
EOPY
}

# json_get FILE EXPR: prints a value of a JSON file (EXPR in Python, the document is `r`).
json_get() { python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print($2)" "$1"; }

# start_slurm_cluster: installs slurm-wlm and munge if missing (root), writes a one-node
# cluster's slurm.conf under $DIR, starts munged (when none runs: STARTED_MUNGE=1), slurmctld
# and slurmd, and waits for the node to be idle. Exports SLURM_CONF. The caller's trap stops
# the daemons (see slurm.sh).
start_slurm_cluster() {
    if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
        say "installing slurm-wlm and munge"
        [ "$(id -u)" = 0 ] || die "installing Slurm needs root"
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
    fi
    say "$(dpkg-query -W -f='${Package} ${Version}  ' slurm-wlm munge)"
    mkdir -p "$DIR"/{state,spool,log}
    cat > "$DIR/slurm.conf" <<EOC
ClusterName=kinetrace-test
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerParameters=batch_sched_delay=0
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
KillWait=10
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 Sockets=1 CoresPerSocket=2 ThreadsPerCore=1 RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOC
    export SLURM_CONF=$DIR/slurm.conf
    if (echo > /dev/tcp/127.0.0.1/6817) 2>/dev/null; then die "port 6817 is taken: another slurmctld runs here"; fi
    [ -s /etc/munge/munge.key ] || { mungekey -c; chown munge:munge /etc/munge/munge.key; }
    install -d -o munge -g munge -m 0755 /run/munge
    if ! munge -n >/dev/null 2>&1; then runuser -u munge -- /usr/sbin/munged; STARTED_MUNGE=1; fi
    slurmctld -f "$SLURM_CONF"
    slurmd -f "$SLURM_CONF" -N localhost
    node_idle() { [ "$(sinfo -h -o %T 2>/dev/null)" = idle ]; }
    until_true 30 "the node to be idle" node_idle
    say "cluster up: $(sinfo -h -o '%P %a %D %T %N')"
}

# until_true SECONDS WHAT COMMAND...: polls COMMAND every 0.25 s.
until_true() {
    local limit=$1 what=$2 start=$SECONDS
    shift 2
    until "$@"; do
        (( SECONDS - start < limit )) || die "timed out after ${limit}s waiting for $what"
        sleep 0.25
    done
}

# stop_slurm_cluster: cancels the user's jobs and stops the daemons start_slurm_cluster
# started (munged only if it started it). For the callers' EXIT traps.
stop_slurm_cluster() {
    if [ -f "$DIR/slurmctld.pid" ]; then
        scancel --user="$(id -un)" 2>/dev/null; sleep 1
        local p pids=()
        for p in "$DIR/slurmd.pid" "$DIR/slurmctld.pid"; do [ -f "$p" ] && pids+=("$(cat "$p")"); done
        kill "${pids[@]}" 2>/dev/null
        # slurmctld saves its state as it exits: wait (10 s at most) before the folder goes.
        for _ in $(seq 40); do kill -0 "${pids[@]}" 2>/dev/null || break; sleep 0.25; done
    fi
    [ "${STARTED_MUNGE:-0}" = 1 ] && [ -f /run/munge/munged.pid ] && kill "$(cat /run/munge/munged.pid)" 2>/dev/null
    return 0
}
