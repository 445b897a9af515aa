#!/usr/bin/env bash
# The main job: start the whole graph (sim workers, preprocessor with the built-in or a given
# human reference, stability monitor, optimizer), run a hill-climbing optimisation with a
# budget that finishes in minutes on 2 cores, shut the graph down gracefully, and leave
#   bags/<run>/            the rosbag2 recording (metadata.yaml + .db3)
#   bags/<run>/trajectories.png, alpha.png, summary.txt, initial_gait.csv, optimized_gait.csv
#   bags/<run>/render/compare.gif, compare_snapshot_*.png, compare_filmstrip_side.png (Fig. 7:
#                          the initial and the optimised gait walking side by side, front and side)
# Usage: ./main_job.sh [--reference FILE.bvh ...] [--workers N] [--max-iterations N] [--seed S] [--method M]
#                      [--balance none|com] [--stabilizer none|ankle]   (default: the server's, com + ankle;
#                       --balance none --stabilizer none is the paper's method exactly)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"
set +u  # the colcon setup scripts read unset variables
. ./env.sh
set -u
WORKERS=2; ITERATIONS=0; SEED=1; METHOD=hill_climbing; CANDIDATES=0; REPETITIONS=0; REFERENCE=()
BALANCE=""; STABILIZER=""
while [ $# -gt 0 ]; do
  case "$1" in
    --workers) WORKERS="$2"; shift 2 ;;
    --max-iterations) ITERATIONS="$2"; shift 2 ;;
    --seed) SEED="$2"; shift 2 ;;
    --method) METHOD="$2"; shift 2 ;;
    --candidates) CANDIDATES="$2"; shift 2 ;;
    --repetitions) REPETITIONS="$2"; shift 2 ;;
    --balance) BALANCE="$2"; shift 2 ;;
    --stabilizer) STABILIZER="$2"; shift 2 ;;
    --reference) shift; while [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; do REFERENCE+=("$1"); shift; done ;;
    -h|--help) sed -n 2,12p "$0"; exit 0 ;;
    *) echo "main_job.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
RUN="main_${METHOD}_s${SEED}_$(date +%Y%m%d_%H%M%S)"
LOG="$ROOT/bags/$RUN.graph.log"
mkdir -p "$ROOT/bags"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 100 + $$ % 100 ))}"   # a domain of our own
GRAPH_ARGS=(--workers "$WORKERS" --seed "$SEED")
[ ${#REFERENCE[@]} -gt 0 ] && GRAPH_ARGS+=(--reference "${REFERENCE[@]}")
echo "[main_job] starting the graph (${WORKERS} sim workers), log: $LOG"
ros2 run gait_optimizer_node graph "${GRAPH_ARGS[@]}" >"$LOG" 2>&1 &
GRAPH_PID=$!
stop_graph() {
  if kill -0 "$GRAPH_PID" 2>/dev/null; then
    kill -INT "$GRAPH_PID" 2>/dev/null || true
    for _ in $(seq 1 100); do kill -0 "$GRAPH_PID" 2>/dev/null || break; sleep 0.1; done
    kill -TERM "$GRAPH_PID" 2>/dev/null || true
    wait "$GRAPH_PID" 2>/dev/null || true
  fi
}
trap stop_graph EXIT
set +e
ros2 run gait_optimizer_node optimize --method "$METHOD" --max-iterations "$ITERATIONS" --seed "$SEED" \
  --candidates "$CANDIDATES" --repetitions "$REPETITIONS" --run-name "$RUN" --server-timeout 120 \
  --balance "$BALANCE" --stabilizer "$STABILIZER"
RC=$?
set -e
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
