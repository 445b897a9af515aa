#!/usr/bin/env bash
# One-time (and idempotent) set-up of the workspace on a Debian 12 / Python 3.11 machine:
#   1. a virtual environment in ./.venv
#   2. pinned ROS 2 Jazzy wheels + every other dependency from requirements.txt
#   3. repairs of the two known wheel defects (see README, "How the environment is made")
#   4. a `ros2 run` shim inside the venv when no real ros2cli exists
#   5. colcon build of ros2_ws (incremental on a second run)
# On Ubuntu 24.04 with ROS 2 Jazzy from apt do not use this script: see README.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="$ROOT/.venv"
PY="${PYTHON:-python3}"
step() { CURRENT_STEP="$1"; printf '\n==> [setup] %s\n' "$1"; }
trap 'rc=$?; [ $rc -ne 0 ] && printf "\n!!! [setup] FAILED at step: %s (exit %d)\n" "${CURRENT_STEP:-?}" "$rc" >&2' EXIT
t0=$(date +%s)

step "check Python 3.11"
"$PY" -c 'import sys; assert sys.version_info[:2] == (3, 11), "Python 3.11 is required by the cp311 ROS 2 Jazzy wheels, found " + sys.version' 

step "system library for offscreen rendering (libosmesa6)"
if ldconfig -p 2>/dev/null | grep -q libOSMesa; then
  echo "present"
elif [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null \
    || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null; }
else
  echo "warning: libosmesa6 missing and not root: 'render' needs it (sudo apt-get install libosmesa6)" >&2
fi

step "virtual environment $VENV"
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi

step "pinned dependencies (requirements.txt)"
REQ_HASH="$(sha256sum "$ROOT/requirements.txt" | cut -d' ' -f1)"
STAMP="$VENV/.requirements.sha256"
if [ "$(cat "$STAMP" 2>/dev/null || true)" != "$REQ_HASH" ]; then
  "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r "$ROOT/requirements.txt"
  echo "$REQ_HASH" > "$STAMP"
else
  echo "up to date"
fi

step "repair wheel CMake exports (builder include paths)"
"$VENV/bin/python" "$ROOT/tools/repair_wheel_cmake.py" "$VENV"

step "ros2 command"
"$VENV/bin/python" "$ROOT/tools/install_ros2_shim.py" "$VENV"

step "colcon build (ros2_ws)"
export CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV"
export PATH="$VENV/bin:$PATH"
unset PYTHONPATH
cd "$ROOT/ros2_ws"
"$VENV/bin/colcon" --log-base log build --symlink-install --base-paths ../src \
  --event-handlers console_direct- \
  --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF

step "check: every package in src/ is an installed ROS package"
for pkg_xml in "$ROOT"/src/*/package.xml; do
  pkg="$(basename "$(dirname "$pkg_xml")")"
  [ -f "$ROOT/ros2_ws/install/$pkg/share/ament_index/resource_index/packages/$pkg" ] \
    || { echo "package $pkg is not in the ament index (malformed package.xml?)" >&2; exit 1; }
done
echo "all $(ls "$ROOT"/src/*/package.xml | wc -l) packages installed"

CURRENT_STEP=done
printf '\n==> [setup] done in %ss. Enter the environment with:  . ./env.sh\n' "$(( $(date +%s) - t0 ))"
