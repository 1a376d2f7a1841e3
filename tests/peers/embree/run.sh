#!/usr/bin/env bash
# Closest-hit throughput of `kinetrace bench rays` against Embree (PyPI `embreex`) on the same
# rays and the same ~80k-triangle mesh, for incoherent rays and for coherent camera rays, on 1
# and 2 threads. Prints both rates and their ratio.
#
#   tests/peers/embree/run.sh [RAYS]        (default 1048576 rays)
#
# Env: KINETRACE_BIN (a built kinetrace; default: cargo build --release into $CARGO_TARGET_DIR
# or target/), REPEATS (best of N runs, default 5).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
peer_venv "$here/requirements.txt"

peer_kinetrace
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$venv/bin/python" "$here/bench.py" --kinetrace "$KINETRACE_BIN" --work "$work" --rays "${1:-1048576}" \
    --repeats "${REPEATS:-5}"
