# shellcheck shell=bash
# Source this in bash to use the project from your shell:
#
#   source scripts/env.sh
#
# It activates .venv, sources the colcon workspace (uav_msgs and our packages) and sets safe
# single-machine defaults: DDS discovery stays on this host unless you chose otherwise.
# To spread the graph over several hosts, export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or
# ROS_STATIC_PEERS) and one ROS_DOMAIN_ID on every host before sourcing (see README.md).

_uav_root=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)
if [ ! -f "$_uav_root/.venv/bin/activate" ] || [ ! -f "$_uav_root/ros_ws/install/setup.bash" ]; then
  echo "env.sh: no .venv or no build in $_uav_root: run scripts/setup.sh first" >&2
  unset _uav_root
  return 1 2>/dev/null || exit 1
fi

# shellcheck source=/dev/null
source "$_uav_root/.venv/bin/activate"
# colcon's setup.bash reads unset variables; keep a caller's `set -u` from tripping on them.
case $- in *u*) _uav_nounset=1; set +u ;; *) _uav_nounset=0 ;; esac
# shellcheck source=/dev/null
source "$_uav_root/ros_ws/install/setup.bash"
[ "$_uav_nounset" = 1 ] && set -u

# There is no `ros2 run` here: put each package's executables (lib/<pkg>) on PATH instead.
for _uav_bin in "$_uav_root"/ros_ws/install/*/lib/*/; do
  case ":$PATH:" in *":${_uav_bin%/}:"*) ;; *) PATH="${_uav_bin%/}:$PATH" ;; esac
done
export PATH
unset _uav_bin

export UAV_RELAY_MARL_ROOT="$_uav_root"
# The only middleware installed; say so, rather than leave rclpy to guess.
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Fast DDS writer defaults (a 100 ms heartbeat; why: the file's comment), unless set already.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_uav_root/ros_ws/src/uav_bringup/config/fastdds.xml}"
# Single-machine default: no DDS traffic leaves this host unless the user set otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset _uav_root _uav_nounset
