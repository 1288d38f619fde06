# Source me: the environment every build, test, benchmark and demo of this workspace runs in.
# Activates .venv, chains the ROS wheels' prefix under the colcon install space and keeps DDS on loopback.
_skin_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
# shellcheck disable=SC1091
. "${_skin_root}/.venv/bin/activate"
export AMENT_PREFIX_PATH="${VIRTUAL_ENV}"
export CMAKE_PREFIX_PATH="${VIRTUAL_ENV}"
if [ -f "${_skin_root}/install/setup.sh" ]; then
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="${_skin_root}/install" . "${_skin_root}/install/setup.sh"
fi
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export FASTRTPS_DEFAULT_PROFILES_FILE="${_skin_root}/skin_bringup/config/fastdds_loopback.xml"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
# numba's machine code for the rod plant (PyElastica and skin_sim.rod_kernels), which make setup
# warms: without it every process that builds a rod compiles for about 20 s.
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-${_skin_root}/build/numba}"
# The bridge firmware's ELFs and the simavr harness (make firmware), for skin_sim.avr_bridge.
export SKIN_FIRMWARE_BUILD="${SKIN_FIRMWARE_BUILD:-${_skin_root}/skin_firmware/build}"
unset _skin_root
