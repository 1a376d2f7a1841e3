#!/usr/bin/env bash
# Volumes against trimesh and self-intersecting faces against pymeshlab, on bent and twisted
# two-bone tubes skinned by kinetrace (LBS and DQS). Exits non-zero on disagreement.
#
#   tests/peers/deform/run.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
peer_venv "$here/requirements.txt"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
(cd "$root" && cargo run --quiet -p kinetrace-anim --example export_deformed -- "$work")
"$venv/bin/python" "$here/compare.py" "$work"
