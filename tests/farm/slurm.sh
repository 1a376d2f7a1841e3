#!/usr/bin/env bash
# kinetrace on a real Slurm cluster: a one-node cluster on localhost (slurm-wlm + munge from
# Debian's packages, daemons started by hand: ../shared/notes/farm.md 6.1) runs jobs
# exported with `kinetrace farm export --engine slurm`.
#
#  1. A small clip in several chunks: the frames equal one local render bit for bit and the
#     merged report is complete.
#  2. One array task is cancelled (scancel) in the middle of a frame: the task keeps its
#     finished frames and leaves no partial file, the merge names the missing frames, and a
#     resubmission completes the job without rendering the finished frames again (their
#     files keep their mtimes; the chunk reports count them as skipped).
#
# Installs what it needs (as root), stops the cluster it started on exit, and fails on any
# error or after FARM_TEST_LIMIT seconds (default 600). Not part of `cargo test`; tests/run runs it.
#   bash tests/farm/slurm.sh            (KINETRACE=path to use a built binary)
set -euo pipefail
source "$(dirname "$0")/common.sh"

LIMIT=${FARM_TEST_LIMIT:-600}
DIR=$(mktemp -d /tmp/kinetrace-slurm.XXXXXX)
STARTED_MUNGE=0
cleanup() {
    local rc=$?
    set +e
    [ -n "${WATCHDOG:-}" ] && kill "$WATCHDOG" 2>/dev/null
    stop_slurm_cluster
    if [ "$rc" = 0 ]; then rm -rf "$DIR"; else say "left $DIR for inspection (logs in $DIR/log, job logs in */out/logs)"; fi
    exit "$rc"
}
trap cleanup EXIT
( sleep "$LIMIT"; echo "slurm.sh: over ${LIMIT}s, stopping" >&2; kill -TERM $$ ) 2>/dev/null &
WATCHDOG=$!
trap 'exit 124' TERM


# ---- install and start the cluster
start_slurm_cluster
kinetrace_binary
say "kinetrace: $KINETRACE"

# Waits for Slurm jobs (ids, comma-separated) to leave the queue.
gone() { ! squeue -h -j "$1" 2>/dev/null | grep -q .; }
job_state() { scontrol show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2; }
# submit SCRIPT [SBATCH_OPTION...]: sets ARRAY and MERGE from the script's last line.
submit() {
    local line
    line=$(bash "$@" | tail -1)
    say "$line"
    ARRAY=$(sed -n 's/.*render array \([0-9]*\).*/\1/p' <<<"$line")
    MERGE=$(sed -n 's/.*merge job \([0-9]*\).*/\1/p' <<<"$line")
    [ -n "$ARRAY" ] && [ -n "$MERGE" ] || die "cannot read the job ids from: $line"
}

# ---- 1. a small clip in chunks equals one local render, bit for bit
A_DIR=$DIR/small; mkdir -p "$A_DIR"
FRAMES=$(seq 1 10)
write_job "$A_DIR/small.job.json" small_walk 1-10 32 24 2
"$KINETRACE" farm export --engine slurm "$A_DIR/small.job.json" --chunk 3 --threads 1 --out "$A_DIR/small.sbatch"
grep '^#SBATCH' "$A_DIR/small.sbatch" | sed 's/^/    /'
t0=$SECONDS
submit "$A_DIR/small.sbatch"
until_true 180 "the small job (array $ARRAY, merge $MERGE)" gone "$ARRAY,$MERGE"
say "small job: 4 array tasks and the merge finished in $((SECONDS - t0)) s"
for t in 0 1 2 3; do
    s=$(job_state "${ARRAY}_$t"); [ "$s" = COMPLETED ] || die "array task ${ARRAY}_$t ended $s (log: $A_DIR/out/logs)"
done
[ "$(job_state "$MERGE")" = COMPLETED ] || die "merge job $MERGE ended $(job_state "$MERGE")"
t0=$SECONDS
(cd "$A_DIR" && KINETRACE_LOG=warn "$KINETRACE" render small.job.json --out "$A_DIR/local" --threads 1 >/dev/null)
say "the same job rendered locally in one run: $((SECONDS - t0)) s"
same_frames "$A_DIR/out" "$A_DIR/local" small_walk $FRAMES
report_check "$A_DIR/out/small_walk.report.json" $FRAMES
for c in 1-3 4-6 7-9 10; do [ -f "$A_DIR/out/small_walk.report.$c.json" ] || [ -f "$A_DIR/out/small_walk.report.$c-$c.json" ] || die "no chunk report for $c"; done
say "OK 1: 10 frames from 4 Slurm array tasks equal a local render bit for bit; merged report complete"

# ---- 2. scancel one array task in the middle of a frame, then resubmit
B_DIR=$DIR/cancel; mkdir -p "$B_DIR"
# 480 spp: about a second a frame on a fast core, so the cancel lands mid-chunk.
write_job "$B_DIR/cancel.job.json" cancel_walk 1-8 96 72 480
"$KINETRACE" farm export --engine slurm "$B_DIR/cancel.job.json" --chunk 4 --threads 1 --out "$B_DIR/cancel.sbatch"
submit "$B_DIR/cancel.sbatch"
LOG1=$B_DIR/out/logs/cancel_walk.render.${ARRAY}_1.log
first_frame_done() { [ -f "$LOG1" ] && grep -q 'frame [0-9]* done' "$LOG1"; }
until_true 180 "array task ${ARRAY}_1 to finish its first frame" first_frame_done
sleep 0.5   # now inside its second frame
scancel "${ARRAY}_1"
say "scancel ${ARRAY}_1 after: $(grep -o 'frame [0-9]* done ([0-9]*/[0-9]*)' "$LOG1" | tail -1)"
until_true 120 "the cancelled job (array $ARRAY, merge $MERGE)" gone "$ARRAY,$MERGE"
[ "$(job_state "${ARRAY}_1")" = CANCELLED ] || die "task ${ARRAY}_1 ended $(job_state "${ARRAY}_1"), not CANCELLED"
[ "$(job_state "${ARRAY}_0")" = COMPLETED ] || die "task ${ARRAY}_0 ended $(job_state "${ARRAY}_0")"
sed 's/^/    task 1: /' "$LOG1" | tail -4
done_frames=()
for f in 5 6 7 8; do [ -f "$(printf '%s/out/cancel_walk.%04d.frame.json' "$B_DIR" $f)" ] && done_frames+=("$f"); done
(( ${#done_frames[@]} >= 1 && ${#done_frames[@]} < 4 )) || die "the cancelled chunk finished ${#done_frames[@]} of 4 frames; expected it stopped mid-chunk"
leftovers=$(find "$B_DIR/out" -maxdepth 1 -type f \( -name '*tmp*' -o -name '.*' \) | head -5)
[ -z "$leftovers" ] || die "partial files left behind: $leftovers"
[ "$(job_state "$MERGE")" = FAILED ] || die "the merge after a cancelled task should fail naming missing frames, ended $(job_state "$MERGE")"
grep -h -i 'missing' "$B_DIR"/out/logs/cancel_walk.merge.*.log | head -2 | sed 's/^/    merge: /'
say "cancelled chunk kept frames ${done_frames[*]}; merge failed naming the missing ones"

# mtimes of every finished frame's files, to show the resubmission does not touch them
snapshot() { (cd "$B_DIR/out" && stat -c '%n %Y.%y' cancel_walk.*.exr cancel_walk.*.frame.json 2>/dev/null | sort); }
before=$(snapshot)
sleep 1.1
t0=$SECONDS
submit "$B_DIR/cancel.sbatch"
until_true 180 "the resubmitted job (array $ARRAY, merge $MERGE)" gone "$ARRAY,$MERGE"
say "resubmission finished in $((SECONDS - t0)) s"
for t in 0 1; do
    s=$(job_state "${ARRAY}_$t"); [ "$s" = COMPLETED ] || die "resubmitted task ${ARRAY}_$t ended $s"
done
[ "$(job_state "$MERGE")" = COMPLETED ] || die "merge after resubmission ended $(job_state "$MERGE")"
after=$(snapshot)
while read -r line; do
    grep -qxF "$line" <<<"$after" || die "a finished file was rewritten by the resubmission: ${line%% *}"
done <<<"$before"
skipped0=$(json_get "$B_DIR/out/cancel_walk.report.1-4.json" 'len(r["summary"]["frames_skipped"])')
skipped1=$(json_get "$B_DIR/out/cancel_walk.report.5-8.json" 'len(r["summary"]["frames_skipped"])')
[ "$skipped0" = 4 ] || die "chunk 1-4 should have skipped its 4 finished frames, report says $skipped0"
[ "$skipped1" = "${#done_frames[@]}" ] || die "chunk 5-8 should have skipped ${#done_frames[@]} frames, report says $skipped1"
report_check "$B_DIR/out/cancel_walk.report.json" 1 2 3 4 5 6 7 8
(cd "$B_DIR" && KINETRACE_LOG=warn "$KINETRACE" render cancel.job.json --out "$B_DIR/local" --threads 2 >/dev/null)
same_frames "$B_DIR/out" "$B_DIR/local" cancel_walk 1 2 3 4 5 6 7 8
say "OK 2: resubmission skipped $skipped0 + $skipped1 finished frames (mtimes unchanged), rendered the rest; frames equal a local render; merged report complete"
say "PASSED in $SECONDS s"
