# Enter the project's environment: `source scripts/env.sh` (bash or zsh).
# Afterwards the console scripts of every package are on PATH (e.g. `simulator_node`), and
# ROS 2 Python packages, the custom interfaces and MuJoCo import from the venv.
# colcon's setup scripts read unset variables: relax nounset while sourcing them
case $- in *u*) _gesture_nounset=1; set +u ;; esac
_gesture_root="$(cd "$(dirname "${BASH_SOURCE[0]:-${(%):-%x}}")/.." && pwd)"
# shellcheck disable=SC1091
. "${GESTURE_VENV:-$_gesture_root/.venv}/bin/activate"
export AMENT_PREFIX_PATH="${VIRTUAL_ENV}${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# The ROS 2 wheels' ros_wheels_bootstrapper.pth re-executes every Python process of the venv once, with
# LD_LIBRARY_PATH extended by the venv's lib and the wheels' ros_*.libs directories (the loader reads it only
# at process start): ~40 ms of CPU per start (prosody-extract, every node).  The same path and the
# bootstrapper's guard exported here let processes started from this shell skip the re-exec.
if [ -z "${_ROS_WHEELS_BOOTSTRAP_COMPLETE:-}" ]; then
  _gesture_libs="$VIRTUAL_ENV/lib"
  for _p in $(find "$VIRTUAL_ENV/lib" -mindepth 3 -maxdepth 3 -type d -name 'ros_*.libs' | LC_ALL=C sort); do
    _gesture_libs="$_gesture_libs:$(cd "$_p" && pwd -P)"
  done
  export LD_LIBRARY_PATH="$_gesture_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
  unset _gesture_libs
fi
# shellcheck disable=SC1091
. "$_gesture_root/install/setup.sh"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export GESTURE_ROOT="$_gesture_root"
for _p in "$_gesture_root"/install/*/lib/*; do
  [ -d "$_p" ] && case ":$PATH:" in *":$_p:"*) ;; *) PATH="$_p:$PATH" ;; esac
done
export PATH
unset _gesture_root _p
if [ -n "${_gesture_nounset:-}" ]; then unset _gesture_nounset; set -u; fi
