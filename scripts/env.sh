# Enter the project's environment: `source scripts/env.sh` (bash or zsh).
# Afterwards the console scripts of every package are on PATH (e.g. `simulator_node`), and
# ROS 2 Python packages, the custom interfaces and MuJoCo import from the venv.
# colcon's setup scripts read unset variables: relax nounset while sourcing them
case $- in *u*) _gesture_nounset=1; set +u ;; esac
_gesture_root="$(cd "$(dirname "${BASH_SOURCE[0]:-${(%):-%x}}")/.." && pwd)"
# shellcheck disable=SC1091
. "${GESTURE_VENV:-$_gesture_root/.venv}/bin/activate"
export AMENT_PREFIX_PATH="${VIRTUAL_ENV}${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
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
