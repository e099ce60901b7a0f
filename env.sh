# Source this file to use robustness_ros from its project-local environment (.venv):
#   source env.sh
# It sets what ROS 2 needs to find the wheels' libraries and the ament index, and keeps
# DDS discovery on this machine (override ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_DOMAIN_ID
# to talk to other hosts).
_rr_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
_rr_venv="$_rr_root/.venv"
export VIRTUAL_ENV="$_rr_venv"
export PATH="$_rr_venv/bin:$_rr_venv/lib/robustness_ros:$PATH"
export AMENT_PREFIX_PATH="$_rr_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_rr_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
_rr_libs="$_rr_venv/lib"
for _d in "$_rr_venv"/lib/python3.11/site-packages/ros_*.libs; do
  [ -d "$_d" ] && _rr_libs="$_rr_libs:$_d"
done
export LD_LIBRARY_PATH="$_rr_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
# the wheels re-exec Python to set LD_LIBRARY_PATH unless told it is done
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
unset _rr_root _rr_venv _rr_libs _d
