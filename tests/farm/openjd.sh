#!/usr/bin/env bash
# kinetrace under Open Job Description: the template written by
# `kinetrace farm export --engine openjd` passes `openjd check` and runs to completion with
# `openjd run` (PyPI openjd-cli, installed here into tests/peers/.venv-openjd); its frames
# equal one local render bit for bit, the merged report is complete, the tasks printed
# openjd_progress lines, and a second run skips every frame.
#
# Fails on any error or after FARM_TEST_LIMIT seconds (default 300). Not part of `cargo test`; tests/run runs it.
#   bash tests/farm/openjd.sh            (KINETRACE=path to use a built binary)
set -euo pipefail
source "$(dirname "$0")/common.sh"

LIMIT=${FARM_TEST_LIMIT:-300}
DIR=$(mktemp -d /tmp/kinetrace-openjd.XXXXXX)
cleanup() {
    local rc=$?
    kill "$WATCHDOG" 2>/dev/null || true
    if [ "$rc" = 0 ]; then rm -rf "$DIR"; else say "left $DIR for inspection"; fi
    exit "$rc"
}
( sleep "$LIMIT"; echo "openjd.sh: over ${LIMIT}s, stopping" >&2; kill -TERM $$ ) 2>/dev/null &
WATCHDOG=$!
trap cleanup EXIT
trap 'exit 124' TERM

VENV=$ROOT/tests/peers/.venv-openjd
if [ ! -x "$VENV/bin/openjd" ]; then
    say "installing openjd-cli into $VENV"
    python3 -m venv "$VENV" && "$VENV/bin/pip" install -q openjd-cli || die "cannot install openjd-cli"
fi
OPENJD=$VENV/bin/openjd
say "$("$VENV/bin/pip" list 2>/dev/null | grep -i '^openjd' | tr -s ' ' | paste -sd, -)"

kinetrace_binary
FRAMES=$(seq 1 12)
write_job "$DIR/walk.job.json" ojd_walk 1-12 32 24 2
"$KINETRACE" farm export --engine openjd "$DIR/walk.job.json" --chunk 5 --threads 1 --out "$DIR/walk.template.yaml"

"$OPENJD" check "$DIR/walk.template.yaml" | tee "$DIR/check.log"
grep -q 'passes validation checks' "$DIR/check.log" || die "openjd check did not pass"

t0=$SECONDS
# JobFile and OutputDir are PATH parameters without defaults: passed here as a submitter would.
PARAMS=(-p "JobFile=$DIR/walk.job.json" -p "OutputDir=$DIR/out")
"$OPENJD" run "$DIR/walk.template.yaml" "${PARAMS[@]}" --timestamp-format relative > "$DIR/run.log" 2>&1 || {
    tail -30 "$DIR/run.log"; die "openjd run failed"; }
say "openjd run (Render + Merge) took $((SECONDS - t0)) s"
grep -E 'Frame\(CHUNK\[INT\]\) =|Session ended|Chunks run|openjd_progress: 100' "$DIR/run.log" | sed 's/^/    /' | head -12
grep -q 'Session ended successfully' "$DIR/run.log" || die "the session did not end successfully"
chunks=$(grep -c 'Frame(CHUNK\[INT\]) =' "$DIR/run.log")
(( chunks >= 3 )) || die "expected at least 3 chunks of at most 5 frames, saw $chunks"
grep -q 'openjd_progress: ' "$DIR/run.log" || die "no openjd_progress lines in the task logs"

(cd "$DIR" && KINETRACE_LOG=warn "$KINETRACE" render walk.job.json --out "$DIR/local" --threads 2 >/dev/null)
same_frames "$DIR/out" "$DIR/local" ojd_walk $FRAMES
report_check "$DIR/out/ojd_walk.report.json" $FRAMES
say "OK: $chunks chunks under openjd equal a local render bit for bit; merged report complete"

# A second run of the whole template renders nothing again.
t0=$SECONDS
"$OPENJD" run "$DIR/walk.template.yaml" "${PARAMS[@]}" > "$DIR/rerun.log" 2>&1 || { tail -30 "$DIR/rerun.log"; die "second openjd run failed"; }
skipped=$(python3 - "$DIR/out" <<'EOPY'
import glob, json, sys
print(sum(len(json.load(open(p))["summary"]["frames_skipped"]) for p in glob.glob(sys.argv[1] + "/ojd_walk.report.*-*.json")))
EOPY
)
[ "$skipped" = 12 ] || die "the second run should skip all 12 frames, the chunk reports say $skipped"
say "OK: a second openjd run skipped all 12 frames in $((SECONDS - t0)) s"
say "PASSED in $SECONDS s"
