#!/usr/bin/env bash
# Creates tests/peers/.venv with the Python packages the end-to-end tests use as
# independent implementations (today: the official OpenEXR bindings, to read our EXRs).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/lib.sh"
peer_venv "$here/requirements.txt"
"$venv/bin/python" -c "import OpenEXR, numpy; print('peers venv ready: OpenEXR', OpenEXR.__version__ if hasattr(OpenEXR, '__version__') else '?')"
