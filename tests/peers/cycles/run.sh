#!/usr/bin/env bash
# kinetrace vs Blender Cycles (PyPI bpy) on the reference scene of ../reference_scene.py:
# the time kinetrace needs to reach the FLIP error Cycles reaches at SPP (ground truth: the
# high-spp Mitsuba reference of ../mitsuba, rendered and cached in WORK_DIR on first use).
#
#   tests/peers/cycles/run.sh      Env: KINETRACE_BIN, SPP (64), CYCLES_REF_SPP (4096),
#                                  REF_SPP (4096, Mitsuba), THREADS (2), WORK_DIR (temp),
#                                  REPEATS (3: timings are the best of N runs), VARIANT (Mitsuba
#                                  variant of the reference: llvm_ad_rgb, as ../mitsuba)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
# Cycles gets its own venv: bpy pins numpy and the CPython version independently of Mitsuba.
peer_venv_at "$peers_dir/.venv-cycles" "$here/requirements.txt"
peer_venv "$here/../mitsuba/requirements.txt"
variant="${VARIANT:-llvm_ad_rgb}"
peer_mitsuba_llvm "$variant"
peer_kinetrace
work="${WORK_DIR:-$(mktemp -d)}"
spp="${SPP:-64}"
cref="${CYCLES_REF_SPP:-4096}"
"$peers_dir/.venv-cycles/bin/python" "$here/render_cycles.py" --spp "$spp" "$cref" \
    --threads "${THREADS:-2}" --work "$work" --repeats "${REPEATS:-3}"
"$venv/bin/python" "$here/compare.py" --kinetrace "$KINETRACE_BIN" --work "$work" --spp "$spp" \
    --cycles-ref-spp "$cref" --ref-spp "${REF_SPP:-4096}" --threads "${THREADS:-2}" --variant "$variant"
