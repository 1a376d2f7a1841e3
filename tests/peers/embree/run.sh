#!/usr/bin/env bash
# Closest-hit throughput of `kinetrace bench rays` against Embree (PyPI `embreex`) on the same
# incoherent rays and the same ~80k-triangle mesh. Prints both rates and their ratio.
#
#   tests/peers/embree/run.sh [RAYS]        (default 1048576 rays)
#
# Env: KINETRACE_BIN (a built kinetrace; default: cargo build --release into $CARGO_TARGET_DIR
# or target/), REPEATS (best of N runs, default 5).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../.." && pwd)"
venv="$root/tests/peers/.venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt"

if [ -z "${KINETRACE_BIN:-}" ]; then
    (cd "$root" && cargo build --quiet --release -p kinetrace-server)
    KINETRACE_BIN="${CARGO_TARGET_DIR:-$root/target}/release/kinetrace"
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$venv/bin/python" "$here/bench.py" --kinetrace "$KINETRACE_BIN" --work "$work" --rays "${1:-1048576}" \
    --repeats "${REPEATS:-5}"
