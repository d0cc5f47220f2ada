#!/usr/bin/env bash
# Builds msgs/ — the ament package baryon_msgs — with colcon, as any ROS 2
# message package: with a sourced ROS 2 install if there is one (ROS_DISTRO
# set, colcon on PATH), else with the ROS 2 Jazzy build tools from PyPI in
# .venv (scripts/venv.sh installs them). Then
#   source WORKSPACE/install/setup.bash
# and rclpy, ros2 topic echo, rosbag2 or foxglove_bridge decode
# baryon_msgs/msg/GalaxyStats, BranchComparison and baryon_msgs/srv/Branch.
# usage: scripts/build_msgs.sh [WORKSPACE]   (default out/msgs_ws)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WS="$(mkdir -p "${1:-$ROOT/out/msgs_ws}" && cd "${1:-$ROOT/out/msgs_ws}" && pwd)"
mkdir -p "$WS/src"
ln -sfn "$ROOT/msgs" "$WS/src/baryon_msgs"
if [ -z "${ROS_DISTRO:-}" ] || ! command -v colcon >/dev/null; then
  PY="${PYTHON:-$ROOT/.venv/bin/python}"
  [ -x "$PY" ] || bash "$ROOT/scripts/venv.sh"
  PREFIX="$("$PY" -c 'import sys; print(sys.prefix)')"
  # The wheels' CMake exports name the include directories of the manylinux
  # host that built them (/opt/python/cp3XX-cp3XX/...): point them at this
  # Python's, once (the edit is idempotent).
  INC="$("$PY" -c "import sysconfig; print(sysconfig.get_paths()['include'])")"
  NP="$("$PY" -c 'import numpy; print(numpy.get_include())')"
  { grep -rlE '/opt/python/cp3[0-9]+-cp3[0-9]+' "$PREFIX"/share/*/cmake/ 2>/dev/null || true; } | xargs -r sed -i -E \
    -e "s|/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+|$INC|g" \
    -e "s|/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include|$NP|g"
  export PATH="$PREFIX/bin:$PATH"
  export AMENT_PREFIX_PATH="$PREFIX${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$PREFIX${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
cd "$WS"
colcon build --packages-select baryon_msgs --event-handlers console_cohesion- \
  --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$(command -v python3)"
echo "built baryon_msgs in $WS/install: source $WS/install/setup.bash"
