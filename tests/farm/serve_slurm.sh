#!/usr/bin/env bash
# `kinetrace serve --executor slurm` on a real Slurm cluster: a one-node cluster on localhost
# (slurm-wlm + munge from Debian's packages, daemons started by hand, as tests/farm/slurm.sh
# does: ../shared/notes/farm.md 6.1), the service on loopback handing each job's chunks to
# it as an sbatch array.
#
#  1. `kinetrace submit --wait --download` of a small clip: the job completes through Slurm
#     (one array task per chunk), and the downloaded frames equal a local `kinetrace render`
#     bit for bit; the downloaded report is complete.
#  2. A second job is canceled while its tasks render: the service runs scancel, the job is
#     canceled, Slurm's queue is empty, and the frames finished before the cancel download.
#  3. kill -9 of the server while a job renders on Slurm; the restarted server re-attaches
#     to the array it recorded (no second submission) and the job completes, its frames equal
#     to a local render.
#
# Installs what it needs (as root), stops the cluster and the server it started on exit, and
# fails on any error or after FARM_TEST_LIMIT seconds (default 420). Not part of `cargo test`; tests/run runs it.
#   bash tests/farm/serve_slurm.sh            (KINETRACE=path to use a built binary)
set -euo pipefail
source "$(dirname "$0")/common.sh"

LIMIT=${FARM_TEST_LIMIT:-420}
DIR=$(mktemp -d /tmp/kinetrace-serve-slurm.XXXXXX)
STARTED_MUNGE=0
SERVER_PID=
cleanup() {
    local rc=$?
    set +e
    [ -n "${WATCHDOG:-}" ] && kill "$WATCHDOG" 2>/dev/null
    [ -n "$SERVER_PID" ] && kill "$SERVER_PID" 2>/dev/null && wait "$SERVER_PID" 2>/dev/null
    stop_slurm_cluster
    if [ "$rc" = 0 ]; then rm -rf "$DIR"; else say "left $DIR for inspection (server log $DIR/server.log, task logs in data/jobs/*/out/logs)"; fi
    exit "$rc"
}
trap cleanup EXIT
( sleep "$LIMIT"; echo "serve_slurm.sh: over ${LIMIT}s, stopping" >&2; kill -TERM $$ ) 2>/dev/null &
WATCHDOG=$!
trap 'exit 124' TERM


# ---- install and start the cluster (as tests/farm/slurm.sh)
command -v curl >/dev/null || die "curl is needed"
start_slurm_cluster
kinetrace_binary
say "kinetrace: $KINETRACE"

# ---- the service
DATA=$DIR/data
URL=
start_server() {
    : > "$DIR/server.out"
    KINETRACE_LOG=info "$KINETRACE" serve --executor slurm --slurm-chunk 3 --threads 1 \
        --addr 127.0.0.1:0 --data "$DATA" >"$DIR/server.out" 2>>"$DIR/server.log" &
    SERVER_PID=$!
    listening() { grep -q 'listening on' "$DIR/server.out"; }
    until_true 30 "the server to listen" listening
    URL=$(sed -n 's/^kinetrace: listening on //p' "$DIR/server.out" | head -1)
    say "server $SERVER_PID on $URL (--executor slurm)"
}
api() { curl -sS --fail-with-body --max-time 20 "$@"; }
job_field() { api "$URL/v1/jobs/$1" | jq -r "$2"; }
# Events of a job so far (the stream ends once the job has finished).
event_count() { curl -sS --max-time 20 "$URL/v1/jobs/$1/events" | grep -c "^event: $2\$" || true; }

# job_folder DIR NAME FRAMES W H SPP: a job of the bundled leg walk with its files beside it
# (the service takes only files in the job's folder or below it).
job_folder() {
    mkdir -p "$1"
    cp "$ROOT/examples/leg_walk/leg.rig.json" "$ROOT/examples/leg_walk/walk.clip.json" "$1/"
    write_job "$1/$2.job.json" "$2" "$3" "$4" "$5" "$6" .
}
local_render() { (cd "$1" && KINETRACE_LOG=warn "$KINETRACE" render "$2.job.json" --out "$1/local" --threads 2 >/dev/null); }

start_server

# ---- 1. submit --wait --download through Slurm equals a local render, bit for bit
A=$DIR/small
job_folder "$A" small_walk 1-10 32 24 2
t0=$SECONDS
ID_A=$("$KINETRACE" submit "$A/small_walk.job.json" --server "$URL" --wait --download "$A/dl" 2>"$A/submit.log" | head -1) \
    || { cat "$A/submit.log" >&2; die "kinetrace submit --wait failed"; }
say "job $ID_A completed through Slurm in $((SECONDS - t0)) s: $(tail -1 "$A/submit.log")"
[ "$(job_field "$ID_A" .state)" = completed ] || die "job $ID_A is $(job_field "$ID_A" .state)"
[ "$(job_field "$ID_A" .exit_code)" = 0 ] || die "job $ID_A exit code $(job_field "$ID_A" .exit_code)"
LOGS=$DATA/jobs/$ID_A/out/logs
ntasks=$(find "$LOGS" -name 'small_walk.render.*_*.log' | wc -l)
[ "$ntasks" = 4 ] || die "expected 4 Slurm array task logs (10 frames in chunks of 3), found $ntasks in $LOGS"
grep -q '^#SBATCH --array=0-3$' "$DATA/jobs/$ID_A/job.sbatch" || die "the job's sbatch script is not a 4-task array"
[ "$(event_count "$ID_A" farm_submitted)" = 1 ] || die "job $ID_A was not submitted to Slurm exactly once"
[ "$(event_count "$ID_A" frame_done)" = 10 ] || die "job $ID_A: expected 10 frame_done events"
local_render "$A" small_walk
same_frames "$A/dl" "$A/local" small_walk $(seq 1 10)
report_check "$A/dl/small_walk.report.json" $(seq 1 10)
say "OK 1: 10 frames from 4 Slurm array tasks, downloaded with submit --wait --download, equal a local render bit for bit"

# ---- 2. cancel a job while Slurm renders it
B=$DIR/cancel
# 480 spp: about a second a frame on a fast core, so the cancel lands while tasks render.
job_folder "$B" cancel_walk 1-9 96 72 480
ID_B=$("$KINETRACE" submit "$B/cancel_walk.job.json" --server "$URL")
ARRAY_B=
on_slurm() { ARRAY_B=$(job_field "$ID_B" '.farm.farm_id // empty'); [ -n "$ARRAY_B" ]; }
until_true 60 "job $ID_B to reach Slurm" on_slurm
one_done() { [ "$(job_field "$ID_B" .frames.done)" -ge 1 ]; }
until_true 180 "job $ID_B's first frame" one_done
t0=$SECONDS
api -X POST "$URL/v1/jobs/$ID_B/cancel" >/dev/null
canceled() { [ "$(job_field "$ID_B" .state)" = canceled ]; }
until_true 60 "job $ID_B to be canceled" canceled
say "job $ID_B (array $ARRAY_B) canceled $((SECONDS - t0)) s after the request"
queue_empty() { ! squeue -h -j "$ARRAY_B" 2>/dev/null | grep -q .; }
until_true 30 "array $ARRAY_B to leave the queue" queue_empty
done_b=$(job_field "$ID_B" .frames.done)
(( done_b >= 1 && done_b < 9 )) || die "job $ID_B finished $done_b of 9 frames; expected a cancel mid-job"
first=$(api "$URL/v1/jobs/$ID_B/frames?state=done&limit=1" | jq -r '.frames[0].frame')
code=$(curl -sS -o "$B/first.exr" -w '%{http_code}' "$URL/v1/jobs/$ID_B/frames/$first")
[ "$code" = 200 ] && [ -s "$B/first.exr" ] || die "frame $first of the canceled job does not download (HTTP $code)"
say "OK 2: cancel ran scancel on array $ARRAY_B; the job is canceled with $done_b finished frame(s), which download"

# ---- 3. kill -9 of the server mid-job; the restarted server re-attaches, no resubmission
C=$DIR/crash
job_folder "$C" crash_walk 1-6 64 48 16
ID_C=$("$KINETRACE" submit "$C/crash_walk.job.json" --server "$URL")
ARRAY_C=
on_slurm_c() { ARRAY_C=$(job_field "$ID_C" '.farm.farm_id // empty'); [ -n "$ARRAY_C" ]; }
until_true 60 "job $ID_C to reach Slurm" on_slurm_c
kill -9 "$SERVER_PID"; wait "$SERVER_PID" 2>/dev/null || true; SERVER_PID=
say "server killed (-9) while array $ARRAY_C runs: $(squeue -h -j "$ARRAY_C" -o '%i %T' | tr '\n' ' ')"
start_server
completed_c() { [ "$(job_field "$ID_C" .state)" = completed ]; }
until_true 180 "job $ID_C to complete after the restart" completed_c
[ "$(event_count "$ID_C" farm_submitted)" = 1 ] || die "job $ID_C was submitted to Slurm again after the restart"
grep -q "re-attached to Slurm array $ARRAY_C" "$DIR/server.log" || die "the restarted server did not say it re-attached to $ARRAY_C"
mkdir -p "$C/dl"
for f in 1 2 3 4 5 6; do
    for fmt in exr png; do
        curl -sS --fail -o "$(printf '%s/dl/crash_walk.%04d.%s' "$C" $f $fmt)" "$URL/v1/jobs/$ID_C/frames/$f?format=$fmt" \
            || die "frame $f ($fmt) of job $ID_C does not download"
    done
done
local_render "$C" crash_walk
same_frames "$C/dl" "$C/local" crash_walk 1 2 3 4 5 6
say "OK 3: after kill -9 the server re-attached to array $ARRAY_C (submitted once); the frames equal a local render"
say "PASSED in $SECONDS s"
