#!/usr/bin/env bash
# Creates clients/python/.venv with the client installed (editable) and pytest, for
# `tests/run` (the test command, which `.ci/run` calls) and for anyone working on the client.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ ! -x "$here/.venv/bin/python" ]; then
    python3 -m venv "$here/.venv"
fi
"$here/.venv/bin/python" -m pip install --quiet --disable-pip-version-check -e "$here[test]"
"$here/.venv/bin/python" -c "import kinetrace_client, httpx; print('client venv ready: httpx', httpx.__version__)"
