#!/usr/bin/env bash
# Creates tests/peers/blender/.venv with PyPI bpy (Blender as a Python module), which the FBX
# reference tests use to export the shared glTF samples to FBX (export_fbx.py). Once per
# machine: the venv is kept and pip does nothing when bpy is already there.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
peer_venv_at "$here/.venv" "$here/requirements.txt"
"$here/.venv/bin/python" -c "import bpy; print('blender venv ready: bpy', bpy.app.version_string)"
