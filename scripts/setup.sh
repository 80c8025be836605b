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

# 0. Debian packages: espeak-ng (speech for the synthetic corpus and tests), PortAudio (microphone),
#    EGL/Mesa (offscreen MuJoCo rendering on CPU). Installed when missing and we may (root + apt).
SYSTEM_PACKAGES=(espeak-ng libportaudio2 libegl1 libegl-mesa0 libgl1-mesa-dri)
missing=()
for pkg in "${SYSTEM_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    log "installing Debian packages: ${missing[*]}"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"; } \
      > log/apt.out 2>&1 || { cat log/apt.out >&2; log "apt-get install failed"; exit 1; }
  else
    log "WARNING: missing Debian packages ${missing[*]} (install them with apt as root); dependent features will fail"
  fi
fi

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
# package manifests, setup files, CMake and interface files, C sources of extension modules (not the *.so
# they build in place), configs, resources, and which files the
# top-level launch/, config/ and urdf/ hold (gesture_bringup and gesture_motion install them from there).
src_hash="$( { { find src -type f -not -name '*.py' -not -name '*.pyc' -not -name '*.so' -not -path '*/__pycache__/*'; \
  ls src/*/setup.py; } | LC_ALL=C sort | xargs sha256sum; ls launch config urdf; } | sha256sum | cut -c1-16)"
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
# 3b. byte-code of the workspace's Python modules, so that runs with PYTHONDONTWRITEBYTECODE=1 do not compile
#     them on every start (a third of prosody-extract's start-up); compileall skips files that are current.
"$VENV/bin/python" -m compileall -q src > log/compileall.out 2>&1 || { cat log/compileall.out >&2; log "compileall failed"; exit 1; }
# 4. the default gesture model (remapped HMM trained on the SYNTHETIC corpus, seed 0), which the
#    pipeline uses when no model_path is given; deterministic, about 30-100 s, built once per checkout.
#    Rebuild after changing the generator or the models: python -m gesture_model.default_model --force
#    It is rebuilt when the code it comes from (gesture_model, prosody_audio) has changed.
model_hash="$(find src/gesture_model/gesture_model src/prosody_audio/prosody_audio -name '*.py' | LC_ALL=C sort \
  | xargs sha256sum | sha256sum | cut -c1-16)"
model_stamp="$ROOT/.cache/models/default.source-hash"
if [ -z "${GESTURE_SKIP_DEFAULT_MODEL:-}" ] && { [ ! -f "$ROOT/.cache/models/default.npz" ] \
     || [ "$(cat "$model_stamp" 2>/dev/null)" != "$model_hash" ]; }; then
  log "building the default model (synthetic corpus, seed 0)"
  ( set +u; . "$ROOT/scripts/env.sh"; python -m gesture_model.default_model --force ) > log/default-model.out 2>&1 \
    || { cat log/default-model.out >&2; log "default model build failed"; exit 1; }
  echo "$model_hash" > "$model_stamp"
fi
log "ready: source $ROOT/scripts/env.sh"
