#!/usr/bin/env bash
# kinetrace vs Mitsuba 3 on one scene (diffuse sphere on a ground plane, one rect light,
# perspective camera), built for both renderers from the description in compare.py:
#  1. correctness: mean FLIP of kinetrace at SPP against a high-spp Mitsuba reference must not
#     exceed Mitsuba's own mean FLIP at SPP (exit 1 otherwise);
#  2. equal-quality time: the time kinetrace needs to reach the FLIP error Mitsuba reaches at
#     SPP, against Mitsuba's warm render time for it (kernels compiled by an untimed render).
#
#   tests/peers/mitsuba/run.sh            Env: KINETRACE_BIN, SPP (64), REF_SPP (4096), REPEATS (3),
#                                         THREADS (2), VARIANT (llvm_ad_rgb: the variant Mitsuba
#                                         users render with; scalar_rgb also works)
#
# Mitsuba's LLVM variants JIT-compile through a shared libLLVM that the PyPI wheel does not
# ship; Dr.Jit looks for it by name, or at DRJIT_LIBLLVM_PATH. Dr.Jit 1.x aborted inside the
# older system libLLVM 14/15 of Debian 12, so without DRJIT_LIBLLVM_PATH this script installs
# Debian's libllvm19 (apt-get, as root or through sudo) and points Dr.Jit at it.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
variant="${VARIANT:-llvm_ad_rgb}"
if [[ "$variant" == llvm_* && -z "${DRJIT_LIBLLVM_PATH:-}" ]]; then
    find_llvm() {
        for f in /usr/lib/*-linux-gnu/libLLVM-19.so /usr/lib/llvm-19/lib/libLLVM.so; do
            if [ -e "$f" ]; then echo "$f"; return; fi
        done
    }
    lib="$(find_llvm)"
    if [ -z "$lib" ]; then
        sudo=""
        [ "$(id -u)" -eq 0 ] || sudo="sudo"
        echo "installing libllvm19 for Mitsuba's $variant (apt-get)" >&2
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq libllvm19 >/dev/null
        lib="$(find_llvm)"
    fi
    [ -n "$lib" ] || { echo "no libLLVM 19 found after installing libllvm19" >&2; exit 1; }
    export DRJIT_LIBLLVM_PATH="$lib"
fi
peer_venv "$here/requirements.txt"
peer_kinetrace
work="${WORK_DIR:-$(mktemp -d)}"
"$venv/bin/python" "$here/compare.py" --kinetrace "$KINETRACE_BIN" --work "$work" \
    --spp "${SPP:-64}" --ref-spp "${REF_SPP:-4096}" --threads "${THREADS:-2}" --variant "$variant"
