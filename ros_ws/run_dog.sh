#!/usr/bin/env bash
# Start sim_bridge, joint_executor and dqn_decision as three processes with the bundled parameter file.
# Usage: ros_ws/run_dog.sh [--lockstep|--realtime] [--params FILE] [--policy trot|shipped|PATH] [--namespace NS]
# Ctrl-C (or SIGTERM) stops all three; the script exits 0 when they stopped cleanly.
set -u
here="$(cd "$(dirname "$0")" && pwd)"
python="${DOG_PYTHON:-}"
if [ -z "$python" ]; then
  if [ -x "$here/../.venv/bin/python" ]; then python="$here/../.venv/bin/python"; else python="python3"; fi
fi
params="$here/config/dog.yaml"
mode_args=()
policy_args=()
ns_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --lockstep|--realtime) mode_args=(-p "mode:=${1#--}") ;;
    --params) params="$2"; shift ;;
    --policy) policy_args=(-p "policy:=$2"); shift ;;
    --namespace) ns_args=(-r "__ns:=/${2#/}"); shift ;;
    -h|--help) sed -n '2,4p' "$0"; exit 0 ;;
    *) echo "run_dog.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export PYTHONUNBUFFERED=1

pids=()
start() {
  local package="$1"; shift
  "$python" -m "$package.node" --ros-args --params-file "$params" "${ns_args[@]}" "$@" &
  pids+=("$!")
}

stopping=0
stop_all() {
  stopping=1
  # Background children of a script may ignore SIGINT, so they are stopped with SIGTERM (rclpy exits 0 on it).
  kill -TERM "${pids[@]}" 2>/dev/null
  local deadline=$((SECONDS + 5)) code=0 status
  for pid in "${pids[@]}"; do
    while kill -0 "$pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do sleep 0.05; done
    kill -KILL "$pid" 2>/dev/null
    wait "$pid"; status=$?
    [ "$status" -eq 0 ] || [ "$status" -eq 143 ] || code=$status
  done
  return "$code"
}
trap 'stop_all; exit $?' INT TERM

start sim_bridge "${mode_args[@]}"
start joint_executor "${mode_args[@]}"
start dqn_decision "${policy_args[@]}"

# A node that exits by itself (bad parameter, crash) stops the others; its status becomes the script's.
wait -n "${pids[@]}"
code=$?
[ "$stopping" = 1 ] && exit 0
echo "run_dog.sh: a node exited with status $code; stopping the others" >&2
stop_all
exit "$code"
