#!/usr/bin/env bash
# kinetrace vs Mitsuba 3 on one scene (diffuse sphere on a ground plane, one rect light,
# perspective camera), built for both renderers from the description in compare.py:
#  1. correctness: mean FLIP of kinetrace at SPP against a high-spp Mitsuba reference must not
#     exceed Mitsuba's own mean FLIP at SPP (exit 1 otherwise);
#  2. equal-quality time: the time kinetrace needs to reach the FLIP error Mitsuba reaches at
#     SPP, against Mitsuba's time for it.
#
#   tests/peers/mitsuba/run.sh            Env: KINETRACE_BIN, SPP (64), REF_SPP (4096), REPEATS (3),
#                                         THREADS (2), VARIANT (scalar_rgb; llvm_ad_rgb aborted in
#                                         LLVM with the system libLLVM here)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
peer_venv "$here/requirements.txt"
peer_kinetrace
work="${WORK_DIR:-$(mktemp -d)}"
"$venv/bin/python" "$here/compare.py" --kinetrace "$KINETRACE_BIN" --work "$work" \
    --spp "${SPP:-64}" --ref-spp "${REF_SPP:-4096}" --threads "${THREADS:-2}" --variant "${VARIANT:-scalar_rgb}"
