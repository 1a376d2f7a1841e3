#!/usr/bin/env bash
# kinetrace's LDR-FLIP (jobs/src/golden/flip.rs) against NVIDIA's own implementation (PyPI
# `flip-evaluator`, the C++ FLIP through Python bindings) on kinetrace frames: pairs of
# golden-suite renders (a different pose, a different seed, an identical pair). kinetrace
# computes FLIP in `kinetrace diff` and writes the two images it compared as 8-bit sRGB PNGs;
# flip-evaluator reads those PNGs. Exits 1 when a mean differs by more than TOL (0.002
# absolute; the PNGs round kinetrace's sRGB values to 8 bits, which moves the mean a little).
#
#   tests/peers/flip/run.sh        Env: KINETRACE_BIN (default: a release build), TOL
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
peer_venv_at "$peers_dir/.venv-flip" "$here/requirements.txt"
peer_kinetrace
work="${WORK_DIR:-$(mktemp -d)}"
"$peers_dir/.venv-flip/bin/python" "$here/compare.py" --kinetrace "$KINETRACE_BIN" --root "$root" --work "$work" \
    --tol "${TOL:-0.002}"
