# Source this file (bash or zsh) to get the SeaFuse environment:
#   source ros_ws/env.sh
# It activates .venv (ROS 2 Jazzy from PyPI wheels, torch, open3d, ...) and overlays the
# colcon install space, which puts the `seafuse` CLI and the node executables on PATH.
if [ -n "${BASH_SOURCE[0]:-}" ]; then _sf_ws="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
else _sf_ws="$(cd "$(dirname "$0")" && pwd)"; fi
_sf_root="$(dirname "$_sf_ws")"
if [ ! -f "$_sf_ws/install/setup.bash" ]; then
  echo "SeaFuse is not built yet: run 'make setup' in $_sf_root" >&2
  return 1 2>/dev/null || exit 1
fi
. "$_sf_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_sf_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$_sf_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# colcon's setup scripts warn that .venv has no local_setup.*: harmless, silenced here.
. "$_sf_ws/install/setup.bash" 2>/dev/null
for _sf_pkg in seafuse_bags seafuse_recon seafuse_fusion; do
  export PATH="$_sf_ws/install/$_sf_pkg/lib/$_sf_pkg:$PATH"
done
export SEAFUSE_ROOT="$_sf_root"
unset _sf_ws _sf_root _sf_pkg
