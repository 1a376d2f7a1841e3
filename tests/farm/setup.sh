#!/usr/bin/env bash
# What tests/farm_export.rs needs beyond Rust: the openjd CLI (PyPI openjd-cli, in
# tests/peers/.venv-openjd) to check the Open Job Description export, and node to compile
# the Flamenco job type. tests/run runs this; so can you.
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV=tests/peers/.venv-openjd
if ! "$VENV/bin/openjd" --help >/dev/null 2>&1; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q openjd-cli
fi
if ! command -v node >/dev/null; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs >/dev/null
fi
echo "farm test tools: $("$VENV/bin/pip" list 2>/dev/null | grep -i '^openjd-cli' | tr -s ' '), node $(node --version)"
