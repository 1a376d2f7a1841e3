#!/usr/bin/env bash
# kinetrace vs Mitsuba 3 under an equirectangular environment map (see compare.py): checks
# that both renderers read the map in the same directions (y up, image centre +z, rotation
# about +y) and light a diffuse sphere alike; prints the error of kinetrace at SPP and of
# Mitsuba at SPP against a high-spp Mitsuba reference, and the time of both.
#
#   tests/peers/mitsuba_envmap/run.sh     Env: KINETRACE_BIN, SPP (64), REF_SPP (1024),
#                                         THREADS (2), VARIANT (scalar_rgb)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
peer_venv "$here/requirements.txt"
peer_kinetrace
work="${WORK_DIR:-$(mktemp -d)}"
"$venv/bin/python" "$here/compare.py" --kinetrace "$KINETRACE_BIN" --work "$work" \
    --spp "${SPP:-64}" --ref-spp "${REF_SPP:-1024}" --threads "${THREADS:-2}" --variant "${VARIANT:-scalar_rgb}"
