#!/usr/bin/env bash
# One-command setup: virtual environment with pinned dependencies (ROS 2 Kilted from PyPI wheels,
# MuJoCo, the scientific stack), the CMake path fix the wheels need, and a colcon build of src/.
# Idempotent: each stage is skipped when its inputs have not changed (a few seconds in all).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${GESTURE_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
cd "$ROOT"
mkdir -p log
# one setup at a time (parallel test runs or developers share the venv and the install tree)
exec 9>"$ROOT/log/.setup.lock"
flock 9

log() { printf '[setup] %s\n' "$*" >&2; }

hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -c1-16; }

# 1. virtual environment and pinned packages
if [ ! -x "$VENV/bin/python" ]; then
  log "creating virtual environment in $VENV"
  "$PY" -m venv "$VENV"
fi
req_hash="$(hash_of requirements.txt)"
if [ "$(cat "$VENV/.requirements.hash" 2>/dev/null)" != "$req_hash" ]; then
  log "installing pinned requirements (requirements.txt)"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements.txt
  echo "$req_hash" > "$VENV/.requirements.hash"
  rm -f "$VENV/.cmake-fix.done"
fi

# 2. the wheels' CMake files name the wheel builder's Python paths; point them at this Python.
if [ ! -f "$VENV/.cmake-fix.done" ]; then
  log "rewriting wheel CMake paths to this interpreter"
  "$VENV/bin/python" "$ROOT/scripts/fix_wheel_cmake_paths.py" "$VENV"
  touch "$VENV/.cmake-fix.done"
fi

# 3. colcon build of the workspace, skipped when no file under src/ changed.
# Python modules are symlinked into the install (--symlink-install), so only build inputs count:
# package manifests, setup files, CMake and interface files, configs, resources.
src_hash="$( { find src -type f -not -name '*.py' -not -name '*.pyc' -not -path '*/__pycache__/*'; \
  ls src/*/setup.py; } | LC_ALL=C sort | xargs sha256sum | sha256sum | cut -c1-16)"
if [ "$(cat install/.src.hash 2>/dev/null)" != "$src_hash" ] || [ ! -f install/setup.sh ]; then
  log "colcon build"
  export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export PATH="$VENV/bin:$PATH"
  # ament linters are not installed from wheels, hence BUILD_TESTING=OFF.
  "$VENV/bin/colcon" --log-base log build --base-paths src --build-base build --install-base install \
    --symlink-install \
    --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" \
    > log/colcon-build.out 2>&1 || { mkdir -p log; cat log/colcon-build.out >&2; log "colcon build failed"; exit 1; }
  echo "$src_hash" > install/.src.hash
fi
log "ready: source $ROOT/scripts/env.sh"
