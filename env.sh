# Source me:  . ./env.sh   — puts this shell into the project's environment:
# the virtual environment (.venv) and the built workspace (ros2_ws/install).
# With a system ROS 2 (Ubuntu + apt) source /opt/ros/jazzy/setup.bash first; then only the
# workspace overlay is added.
_gait_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ -z "${ROS_DISTRO:-}" ] || [ ! -d "/opt/ros/${ROS_DISTRO:-none}" ]; then
  if [ ! -x "$_gait_root/.venv/bin/python" ]; then
    echo "env.sh: no .venv here: run ./setup.sh first" >&2; return 1 2>/dev/null || exit 1
  fi
  VIRTUAL_ENV="$_gait_root/.venv"; export VIRTUAL_ENV
  PATH="$VIRTUAL_ENV/bin:$PATH"; export PATH
  AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"; export AMENT_PREFIX_PATH
  CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"; export CMAKE_PREFIX_PATH
fi
if [ -f "$_gait_root/ros2_ws/install/setup.sh" ]; then
  COLCON_CURRENT_PREFIX="$_gait_root/ros2_ws/install" . "$_gait_root/ros2_ws/install/setup.sh"
else
  echo "env.sh: ros2_ws/install missing: run ./setup.sh (or colcon build in ros2_ws)" >&2
fi
GAIT_PROJECT_ROOT="$_gait_root"; export GAIT_PROJECT_ROOT
unset _gait_root
# Keep DDS discovery on this machine (no multicast to the network): Jazzy's discovery range.
ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"; export ROS_AUTOMATIC_DISCOVERY_RANGE
