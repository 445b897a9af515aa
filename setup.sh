#!/usr/bin/env bash
# One-time (and idempotent) set-up of the workspace on a Debian 12 / Python 3.11 machine:
#   1. a virtual environment in ./.venv
#   2. pinned ROS 2 Jazzy wheels + every other dependency from requirements.txt
#   3. repairs of the two known wheel defects (see README, "How the environment is made")
#   4. a `ros2 run` shim inside the venv when no real ros2cli exists
#   5. colcon build of ros2_ws (incremental on a second run); vendor/tf2_msgs is added to the
#      build only when tf2_msgs is not importable without this workspace (no PyPI wheel for it)
# `./setup.sh --if-needed` (what ./main_job.sh and ./run_tests.sh call) first compares a
# fingerprint of the set-up's inputs (requirements.txt, this script, tools/, the packages'
# build files, interface definitions and file names) with the one of the last successful
# set-up, and returns at once when nothing changed. Plain `./setup.sh` always runs every step.
# On Ubuntu 24.04 with ROS 2 Jazzy from apt do not use this script: see README.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="$ROOT/.venv"
PY="${PYTHON:-python3}"
STAMP_FILE="$ROOT/ros2_ws/install/.setup_inputs.sha256"   # removed with the build it describes
IF_NEEDED=0
case "${1:-}" in
  --if-needed) IF_NEEDED=1 ;;
  "") ;;
  -h|--help) sed -n 2,13p "$0"; exit 0 ;;
  *) echo "setup.sh: unknown option $1 (use --if-needed or nothing)" >&2; exit 2 ;;
esac

# Fingerprint of everything a set-up depends on (not the Python sources' contents: the build is
# a symlink install, so edits to existing modules need no set-up; new files do).
inputs_fingerprint() {
  (
    cd "$ROOT"
    "$PY" --version 2>&1
    find requirements.txt setup.sh tools src vendor -type f \
        \( -name requirements.txt -o -name setup.sh -o -path 'tools/*' -o -name package.xml \
           -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt -o -path '*/msg/*' -o -path '*/srv/*' \
           -o -path '*/action/*' -o -path '*/resource/*' \) -not -path '*/__pycache__/*' -print0 \
      | LC_ALL=C sort -z | xargs -0 sha256sum
    find src vendor -type f -not -path '*/__pycache__/*' -not -name '*.pyc' -not -path '*.egg-info/*' \
        -not -path 'src/*/test/*' -not -path 'src/*/doc/*' | LC_ALL=C sort
  ) | sha256sum | cut -d' ' -f1
}
is_set_up() {
  [ -x "$VENV/bin/python" ] && [ -f "$ROOT/ros2_ws/install/setup.sh" ] && [ -f "$STAMP_FILE" ] \
    && [ "$(cat "$STAMP_FILE")" = "$1" ]
}

if [ "$IF_NEEDED" = 1 ]; then
  FINGERPRINT="$(inputs_fingerprint)"
  if is_set_up "$FINGERPRINT"; then
    echo "[setup] up to date (nothing changed since the last set-up; ./setup.sh runs it anyway)"
    exit 0
  fi
  echo "[setup] first use or changed inputs: setting up (./setup.sh)"
fi
# One set-up at a time per checkout (main job and tests may start together); the second waits,
# then finds the work done.
mkdir -p "$VENV"
if command -v flock >/dev/null; then
  exec 9>"$VENV/.setup.lock"
  flock 9
  if [ "$IF_NEEDED" = 1 ] && is_set_up "$(inputs_fingerprint)"; then
    echo "[setup] up to date (set up by a concurrent run)"; exit 0
  fi
fi
FINGERPRINT="$(inputs_fingerprint)"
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

step "tf2_msgs: installed, or built from vendor/tf2_msgs"
# tf2_msgs (the /tf message) has no PyPI wheel. Where it is importable without this workspace
# (a full ROS 2 install), that one is used; else the vendored copy joins the colcon build.
BASE_PATHS=(../src)
OUTSIDE_PYTHONPATH="$(printf '%s' "${PYTHONPATH:-}" | tr ':' '\n' | grep -v -F "$ROOT/ros2_ws/" | paste -sd: - || true)"
TF2_FILE="$(PYTHONPATH="$OUTSIDE_PYTHONPATH" "$VENV/bin/python" -c 'import tf2_msgs, os; print(os.path.dirname(tf2_msgs.__file__))' 2>/dev/null || true)"
case "$TF2_FILE" in
  ""|"$ROOT"/ros2_ws/*) BASE_PATHS+=(../vendor); echo "not installed: building vendor/tf2_msgs" ;;
  *) echo "installed ($TF2_FILE): vendor/tf2_msgs not built" ;;
esac

step "colcon build (ros2_ws)"
export CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV"
export PATH="$VENV/bin:$PATH"
unset PYTHONPATH
cd "$ROOT/ros2_ws"
"$VENV/bin/colcon" --log-base log build --symlink-install --base-paths "${BASE_PATHS[@]}" \
  --event-handlers console_direct- \
  --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF

step "check: every package in src/ is an installed ROS package"
for pkg_xml in "$ROOT"/src/*/package.xml; do
  pkg="$(basename "$(dirname "$pkg_xml")")"
  [ -f "$ROOT/ros2_ws/install/$pkg/share/ament_index/resource_index/packages/$pkg" ] \
    || { echo "package $pkg is not in the ament index (malformed package.xml?)" >&2; exit 1; }
done
echo "all $(ls "$ROOT"/src/*/package.xml | wc -l) packages installed"
(set +u; COLCON_CURRENT_PREFIX="$ROOT/ros2_ws/install" . "$ROOT/ros2_ws/install/setup.sh" \
  && "$VENV/bin/python" -c 'from tf2_msgs.msg import TFMessage') \
  || { echo "tf2_msgs.msg.TFMessage is not importable after the build" >&2; exit 1; }
echo "tf2_msgs importable"

echo "$FINGERPRINT" > "$STAMP_FILE"
CURRENT_STEP=done
printf '\n==> [setup] done in %ss. Enter the environment with:  . ./env.sh\n' "$(( $(date +%s) - t0 ))"
