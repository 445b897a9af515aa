#!/usr/bin/env bash
# The main job: start the whole graph (sim workers, preprocessor with the built-in or a given
# human reference, stability monitor, recorder, optimizer), run a hill-climbing optimisation
# with a budget that finishes in minutes on 2 cores, shut the graph down gracefully, and leave
#   bags/<run>/            the rosbag2 recording (metadata.yaml + <run>.mcap; --bag-format sqlite3: .db3)
#   bags/<run>/trajectories.png, alpha.png, summary.txt, initial_gait.csv, optimized_gait.csv
#   bags/<run>/render/compare.gif, compare_snapshot_*.png, compare_filmstrip_side.png (Fig. 7:
#                          the initial and the optimised gait walking side by side, front and side)
# On first use (or when the set-up's inputs changed) it sets the workspace up itself
# (./setup.sh --if-needed: a fast no-op when nothing changed).
# Usage: ./main_job.sh [--reference FILE.bvh ...] [--workers N] [--max-iterations N] [--seed S] [--method M]
#                      [--candidates D] [--repetitions R] [--balance none|com] [--stabilizer none|ankle]
#                      [--confirmations K] [--bag-format mcap|sqlite3]
#        (default: the server's, com + ankle + 1 confirmation;
#         --balance none --stabilizer none --confirmations -1 is the paper's method exactly)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"

# ---- arguments: all checked before anything starts ----------------------------------------
METHODS="single_component correlation hill_climbing policy_gradient cma_es"
WORKERS=2; ITERATIONS=0; SEED=1; METHOD=hill_climbing; CANDIDATES=0; REPETITIONS=0; REFERENCE=()
BALANCE=""; STABILIZER=""; CONFIRMATIONS=0; BAG_FORMAT=mcap
die() { echo "main_job.sh: $*" >&2; exit 2; }
value() { [ $# -ge 2 ] && [ "${2#--}" = "$2" ] || die "$1 needs a value"; }
uint() { [[ "$2" =~ ^[0-9]+$ ]] || die "$1 must be a whole number >= 0, got '$2'"; }
oneof() { local opt="$1" val="$2"; shift 2; for c in "$@"; do [ "$val" = "$c" ] && return 0; done
          die "$opt must be one of: $*; got '$val'"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --workers|--max-iterations|--seed|--method|--candidates|--repetitions|--balance|--stabilizer|--confirmations|--bag-format)
      value "$@" ;;&
    --workers) uint "$1" "$2"; [ "$2" -ge 1 ] || die "--workers must be >= 1, got $2"; WORKERS="$2"; shift 2 ;;
    --max-iterations) uint "$1" "$2"; ITERATIONS="$2"; shift 2 ;;
    --seed) uint "$1" "$2"; SEED="$2"; shift 2 ;;
    --method) oneof "$1" "$2" $METHODS; METHOD="$2"; shift 2 ;;
    --candidates) uint "$1" "$2"; CANDIDATES="$2"; shift 2 ;;
    --repetitions) uint "$1" "$2"; REPETITIONS="$2"; shift 2 ;;
    --balance) oneof "$1" "$2" none com; BALANCE="$2"; shift 2 ;;
    --stabilizer) oneof "$1" "$2" none ankle; STABILIZER="$2"; shift 2 ;;
    --confirmations) [[ "$2" =~ ^(-1|[0-9]+)$ ]] || die "--confirmations must be -1 or a whole number >= 0, got '$2'"
                     CONFIRMATIONS="$2"; shift 2 ;;
    --bag-format) oneof "$1" "$2" mcap sqlite3; BAG_FORMAT="$2"; shift 2 ;;
    --reference) shift; while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do REFERENCE+=("$1"); shift; done
                 [ ${#REFERENCE[@]} -gt 0 ] || die "--reference needs at least one file" ;;
    -h|--help) sed -n 2,15p "$0"; exit 0 ;;
    *) die "unknown option $1 (--help lists them)" ;;
  esac
done
for f in ${REFERENCE[@]+"${REFERENCE[@]}"}; do [ -r "$f" ] || die "--reference: cannot read '$f'"; done

# ---- environment: set up on first use --------------------------------------------------------
./setup.sh --if-needed
set +u  # the colcon setup scripts read unset variables
. ./env.sh
set -u

RUN="main_${METHOD}_s${SEED}_$(date +%Y%m%d_%H%M%S)"
LOG="$ROOT/bags/$RUN.graph.log"
mkdir -p "$ROOT/bags"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 100 + $$ % 100 ))}"   # a domain of our own
GRAPH_ARGS=(--workers "$WORKERS" --seed "$SEED")
[ ${#REFERENCE[@]} -gt 0 ] && GRAPH_ARGS+=(--reference "${REFERENCE[@]}")
GRAPH_ARGS+=(--bag-format "$BAG_FORMAT")
echo "[main_job] starting the graph (${WORKERS} sim workers, ${BAG_FORMAT} bags), log: $LOG"
ros2 run gait_optimizer_node graph "${GRAPH_ARGS[@]}" >"$LOG" 2>&1 &
GRAPH_PID=$!
CLIENT_PIDFILE="$(mktemp)"
WATCH_PID=""
stop_graph() {
  [ -n "$WATCH_PID" ] && kill "$WATCH_PID" 2>/dev/null || true
  rm -f "$CLIENT_PIDFILE"
  if kill -0 "$GRAPH_PID" 2>/dev/null; then
    kill -INT "$GRAPH_PID" 2>/dev/null || true
    for _ in $(seq 1 100); do kill -0 "$GRAPH_PID" 2>/dev/null || break; sleep 0.1; done
    kill -TERM "$GRAPH_PID" 2>/dev/null || true
    wait "$GRAPH_PID" 2>/dev/null || true
  fi
}
trap stop_graph EXIT
# The client waits for the server and then for the result; should the graph exit meanwhile
# (a start-up error, a crash), stop the client at once instead of waiting for a dead server.
# There is no goal left to cancel, so the client (`ros2 run`'s child, then `ros2 run`) is
# killed outright: it holds no data, and a SIGINT would only print rclpy's shutdown traceback.
watch_graph() {
  while kill -0 "$GRAPH_PID" 2>/dev/null; do sleep 0.5; done
  local pid=""
  for _ in $(seq 1 20); do pid="$(cat "$CLIENT_PIDFILE" 2>/dev/null || true)"; [ -n "$pid" ] && break; sleep 0.25; done
  [ -n "$pid" ] || exit 0
  for child in $(pgrep -P "$pid" || true); do kill -KILL "$child" 2>/dev/null || true; done
  kill -KILL "$pid" 2>/dev/null || true
}
watch_graph &
WATCH_PID=$!
set +e
# (bash -c records the client's pid for the watcher, then becomes the client)
bash -c 'echo $$ > "$1"; shift; exec "$@"' client "$CLIENT_PIDFILE" \
  ros2 run gait_optimizer_node optimize --method "$METHOD" --max-iterations "$ITERATIONS" --seed "$SEED" \
  --candidates "$CANDIDATES" --repetitions "$REPETITIONS" --run-name "$RUN" --server-timeout 120 \
  --balance "$BALANCE" --stabilizer "$STABILIZER" --confirmations "$CONFIRMATIONS"
RC=$?
set -e
if ! kill -0 "$GRAPH_PID" 2>/dev/null; then
  GRC=0; wait "$GRAPH_PID" 2>/dev/null || GRC=$?
  case "$GRC" in 137|247) HOW="was killed (SIGKILL)" ;; 143|241) HOW="was terminated (SIGTERM)" ;; *) HOW="exited (code $GRC)" ;; esac
  LAST="$(grep -v '^[[:space:]]*$' "$LOG" | tail -n 1 || true)"
  echo "[main_job] FAILED: the graph $HOW before the optimisation finished; its last line: ${LAST:-none} (log: $LOG)" >&2
  exit 1
fi
stop_graph
trap - EXIT
if [ -f "$ROOT/bags/$RUN/summary.txt" ]; then
  echo; echo "[main_job] bag and report in bags/$RUN/:"; ls "$ROOT/bags/$RUN"
  echo; ros2 run gait_optimizer_node bag_info "$ROOT/bags/$RUN"
  # Fig. 7: both gaits walked in the simulator, side by side (the stabiliser the run used)
  USED_STAB="$(sed -n 's/^balance, stabilizer: *[a-z]*, *//p' "$ROOT/bags/$RUN/summary.txt")"
  echo; echo "[main_job] rendering the initial and the optimised gait side by side (stabilizer ${USED_STAB:-none})"
  ros2 run gait_sim_node render --gait cpg --compare "$ROOT/bags/$RUN/optimized_gait.csv" \
    --stabilizer "${USED_STAB:-none}" --out "$ROOT/bags/$RUN/render" || echo "[main_job] render failed" >&2
else
  echo "[main_job] no report written; graph log follows" >&2; tail -40 "$LOG" >&2
fi
exit $RC
