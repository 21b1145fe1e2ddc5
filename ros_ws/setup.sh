#!/usr/bin/env bash
# One-command setup of SeaFuse on a fresh machine (called by `make setup`).
#  1. checks the interpreter (ROS 2 Jazzy wheels are CPython 3.11 only),
#  2. creates .venv and installs the pinned requirements (skipped when unchanged),
#  3. installs Debian libusb-1.0-0 for Open3D when missing,
#  4. rewrites the manylinux include paths in the ROS cmake exports (idempotent),
#  5. builds the colcon workspace ros_ws/ (skipped when no package file changed), with the vendored
#     interface packages of ros_ws/vendor/ (tf2_msgs, vision_msgs) only where ROS lacks them,
#  6. compiles the fused CPU hash encoding of the trainer (cached by torch; a no-op when built).
# Every step writes its stamp only after success, so a failed run is simply re-run.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
WS="$ROOT/ros_ws"
PYTHON="${SEAFUSE_PYTHON:-python3.11}"

fail() { echo "seafuse setup: ERROR: $*" >&2; exit 1; }
say() { echo "seafuse setup: $*"; }

hash_files() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }

check_python() {
  command -v "$PYTHON" >/dev/null 2>&1 || fail "$PYTHON not found. ROS 2 Jazzy wheels need CPython 3.11 (set SEAFUSE_PYTHON=/path/to/python3.11)."
  local ver
  ver="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
  [ "$ver" = "3.11" ] || fail "$PYTHON is Python $ver; ROS 2 Jazzy wheels need CPython 3.11."
}

install_venv() {
  local want have
  want="$(hash_files "$ROOT/requirements.txt" "$ROOT/requirements-build.txt" "$ROOT/requirements-ouster.txt")"
  have="$(cat "$VENV/.seafuse-stamp" 2>/dev/null || true)"
  if [ "$want" = "$have" ] && [ -x "$VENV/bin/python" ]; then
    say "venv up to date"; return
  fi
  if [ -d "$VENV" ] && ! "$VENV/bin/python" -c 'import sys' >/dev/null 2>&1; then
    say "removing broken venv"; rm -rf "$VENV"
  fi
  [ -d "$VENV" ] || "$PYTHON" -m venv "$VENV" || { rm -rf "$VENV"; fail "could not create $VENV"; }
  say "installing Python packages (first run: several minutes, ~7 GB)"
  local log="$VENV/pip-install.log"
  if ! { "$VENV/bin/pip" install --disable-pip-version-check -q -r "$ROOT/requirements.txt" -r "$ROOT/requirements-build.txt" \
         && "$VENV/bin/pip" install --disable-pip-version-check -q --no-deps -r "$ROOT/requirements-ouster.txt"; } >"$log" 2>&1; then
    tail -20 "$log" >&2
    if grep -qiE 'connection|network|resolve|timed out|Temporary failure' "$log"; then
      fail "pip could not reach the package registry (no network?). Full log: $log"
    fi
    fail "pip install failed (see above; full log: $log)"
  fi
  echo "$want" > "$VENV/.seafuse-stamp"
}

install_libusb() {
  # (no grep -q: with pipefail, an early exit of grep would fail the pipeline)
  if ldconfig -p 2>/dev/null | grep 'libusb-1.0.so.0' >/dev/null; then return; fi
  say "installing Debian package libusb-1.0-0 (needed by open3d)"
  local sudo=""
  [ "$(id -u)" = "0" ] || sudo="sudo"
  { $sudo apt-get update -qq && $sudo apt-get install -y -qq libusb-1.0-0; } >/dev/null 2>&1 \
    || fail "could not install libusb-1.0-0 (apt-get install libusb-1.0-0 as root)"
}

fix_cmake_paths() {
  # The ROS wheels were built in a manylinux container whose include paths are baked into
  # the exported CMake targets; point them at this interpreter and numpy.
  local py_inc np_inc
  py_inc="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_inc="$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')"
  local files
  files="$(grep -rlE '/opt/python/cp311-cp311' "$VENV/share" --include='*.cmake' 2>/dev/null || true)"
  [ -n "$files" ] || return 0
  echo "$files" | while read -r f; do
    sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" \
           -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" "$f"
  done
}

ros_has_package() {
  # A package installed in ROS outside this workspace (the venv's wheels or a system install).
  local prefix
  for prefix in $(echo "$VENV:${AMENT_PREFIX_PATH:-}" | tr ':' ' '); do
    case "$prefix" in "$WS"/install*) continue ;; esac
    [ -f "$prefix/share/$1/package.xml" ] && return 0
  done
  return 1
}

build_workspace() {
  local want have vendored="" pkg
  for pkg in tf2_msgs vision_msgs; do
    ros_has_package "$pkg" || vendored="$vendored $WS/vendor/$pkg"
  done
  want="$(cd "$ROOT" && hash_files requirements*.txt msgs/CMakeLists.txt msgs/package.xml msgs/msg/*.msg \
          */package.xml */setup.py */setup.cfg ros_ws/vendor/*/CMakeLists.txt ros_ws/vendor/*/package.xml \
          ros_ws/vendor/*/msg/*.msg; echo "$vendored")"
  have="$(cat "$WS/install/.seafuse-stamp" 2>/dev/null || true)"
  if [ "$want" = "$have" ]; then say "workspace up to date"; return; fi
  say "building colcon workspace${vendored:+ (with the vendored interfaces:$(for p in $vendored; do printf ' %s' "$(basename "$p")"; done))}"
  # A build dir made without --symlink-install cannot be switched; start clean on any failure.
  local log="$WS/colcon-build.log"
  if ! (cd "$WS" && export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH" \
        && "$VENV/bin/colcon" --log-base log build --symlink-install --base-paths src $vendored \
             --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF) >"$log" 2>&1; then
    tail -30 "$log" >&2
    rm -rf "$WS/build" "$WS/install"
    fail "colcon build failed (see above; full log: $log)"
  fi
  echo "$want" > "$WS/install/.seafuse-stamp"
}

build_kernels() {
  # Without a compiler the trainer warns and runs the PyTorch encoding; setup still succeeds.
  bash -c "source '$WS/env.sh' && python -c 'import sys; from seafuse_recon.fields.hash_native import kernel; sys.exit(kernel() is None)'" \
    || say "fused hash encoding not built (the trainer falls back to PyTorch)"
}

check_python
install_venv
install_libusb
fix_cmake_paths
build_workspace
build_kernels
say "ready. Run: source ros_ws/env.sh"
