#!/usr/bin/env bash
# Create .venv-blender with bpy (Blender as a Python module) for the Blender tests: `make blender-venv`.
# bpy 5.0.1 needs CPython 3.11 and numpy < 2 (blender/requirements.txt), ~1 GB on disk.
# Never fails the build: when bpy cannot be installed it prints ONE line and the tests in
# tests/blender skip.  The outcome is recorded in .venv-blender/.done (remove the folder to retry).
set -u
PY="${1:-python3.11}"
VENV="${2:-.venv-blender}"
log="$(mktemp)"
if ! command -v "$PY" >/dev/null 2>&1; then
  echo "blender tests will skip: $PY not found (bpy 5.0.1 needs CPython 3.11)"
elif ! { "$PY" -m venv "$VENV" && "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r blender/requirements.txt; } >"$log" 2>&1; then
  echo "blender tests will skip: installing bpy failed ($(grep -m1 -iE 'error' "$log" | cut -c1-150))"
else
  mkdir -p "$VENV" && echo ok >"$VENV/.done"
  rm -f "$log"
  exit 0
fi
mkdir -p "$VENV" && echo unavailable >"$VENV/.done"
rm -f "$log"
exit 0
