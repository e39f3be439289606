#!/usr/bin/env bash
# Start sim_bridge, joint_executor and dqn_decision as three processes with the bundled parameter file.
# Usage: ros_ws/run_dog.sh [--lockstep|--realtime] [--params FILE] [--robot NAME|SPEC.yaml] [--policy trot|steering|steering_bound|shipped|robust|careful|command|PATH] [--namespace NS]
#                          [--command] [--patrol LAPS] [--terrain KIND[:DIFFICULTY]] [--respawn-delay S] [--max-restarts N] [--healthy-after S] [--no-respawn]
# --robot: the robot of all three nodes (default bionic_dog, the paper's dog; a policy for another robot is refused).
# --terrain: the sim's ground (flat, bumps, slope, steps, mixed; e.g. bumps:0.5), generated per episode seed.
# --command: the dog follows velocity commands on cmd_vel (the sim's reward tracks them; the decision node runs
# policy command, the shipped command-following DQN, unless --policy names another; 600 s episodes).
# --patrol LAPS: implies --command, and also starts dog-patrol (dqn_decision.patrol_node), which walks the dog LAPS
# times round a 4 m square from /dog/odom; when it is done, it stops the dog and all four processes end (exit 0).
# A node that dies is restarted after --respawn-delay seconds (default 0.2), at most --max-restarts times each (default 5);
# one that ran --healthy-after seconds (default 60) before it died has its restart count start again from 0.
# A node that exits with status 2 (bad parameter) is not restarted, and one that exits 0 (it was stopped) stops the others.
# Ctrl-C (or SIGTERM) stops them all; exit 0 when they stopped cleanly. Needs bash >= 5.1 (wait -n -p); exit 2 if older.

# Plain sh syntax up to the check, so that an older bash (or sh) gets to say why it cannot go on.
require_bash() {
  case "${1:-}" in
    5.[1-9]*|[6-9].*|[1-9][0-9]*) return 0 ;;
  esac
  echo "run_dog.sh: needs bash >= 5.1 (for wait -n -p); this is ${1:+bash }${1:-not bash}" >&2
  exit 2
}
require_bash "${BASH_VERSION:-}"
set -u
here="$(cd "$(dirname "$0")" && pwd)"
python="${DOG_PYTHON:-}"
if [ -z "$python" ]; then
  if [ -x "$here/../.venv/bin/python" ]; then python="$here/../.venv/bin/python"; else python="python3"; fi
fi
params="$here/config/dog.yaml"
mode_args=()
robot_args=()
policy_args=()
sim_args=()
command=0
ns_args=()
respawn_delay=0.2
max_restarts=5
healthy_after=60
patrol_laps=""
while [ $# -gt 0 ]; do
  case "$1" in
    --lockstep|--realtime) mode_args=(-p "mode:=${1#--}") ;;
    --params) params="$2"; shift ;;
    --robot) robot_args=(-p "robot:=$2"); shift ;;
    --policy) policy_args=(-p "policy:=$2"); shift ;;
    --namespace) ns_args=(-r "__ns:=/${2#/}"); shift ;;
    --command) if [ "$command" = 0 ]; then command=1; sim_args+=(-p "task:=command" -p "episode_s:=600.0"); fi ;;
    --terrain) terrain="${2%%:*}"; sim_args+=(-p "terrain:=$terrain")
               if [ "$2" != "$terrain" ]; then sim_args+=(-p "terrain_difficulty:=${2#*:}"); fi; shift ;;
    --respawn-delay) respawn_delay="$2"; shift ;;
    --max-restarts) max_restarts="$2"; shift ;;
    --no-respawn) max_restarts=0 ;;
    --patrol) patrol_laps="$2"; shift
              case "$patrol_laps" in ''|*[!0-9]*|0) echo "run_dog.sh: --patrol needs a whole number of laps > 0, got '$patrol_laps'" >&2; exit 2 ;; esac
              if [ "$command" = 0 ]; then command=1; sim_args+=(-p "task:=command" -p "episode_s:=600.0"); fi ;;
    --healthy-after) healthy_after="$2"; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "run_dog.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
if [ "$command" = 1 ] && [ ${#policy_args[@]} -eq 0 ]; then policy_args=(-p "policy:=command"); fi
case "$max_restarts" in ''|*[!0-9]*) echo "run_dog.sh: --max-restarts needs a whole number, got '$max_restarts'" >&2; exit 2 ;; esac
case "$respawn_delay" in ''|*[!0-9.]*) echo "run_dog.sh: --respawn-delay needs seconds, got '$respawn_delay'" >&2; exit 2 ;; esac
if ! [[ "$healthy_after" =~ ^[0-9]+(\.[0-9]{1,6})?$ ]] || [[ "$healthy_after" =~ ^[0.]+$ ]]; then
  echo "run_dog.sh: --healthy-after needs seconds > 0, got '$healthy_after'" >&2; exit 2
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export PYTHONUNBUFFERED=1

packages=(sim_bridge joint_executor dqn_decision)
[ -n "$patrol_laps" ] && packages+=(patrol)
declare -A pid_of=() restarts=() started_us=()

# Microseconds since the epoch (bash has no floating point; EPOCHREALTIME has the locale's decimal point).
now_us() { local t="$EPOCHREALTIME"; echo $(( 10#${t%[.,]*} * 1000000 + 10#${t#*[.,]} )); }
seconds_to_us() {
  local whole="${1%%.*}" frac=""
  [[ "$1" == *.* ]] && frac="${1#*.}"
  frac="${frac}000000"
  echo $(( 10#$whole * 1000000 + 10#${frac:0:6} ))
}
healthy_us=$(seconds_to_us "$healthy_after")

start() {
  local package="$1" module="$1.node" args=()
  case "$package" in
    dqn_decision) args=("${robot_args[@]}" "${policy_args[@]}") ;;
    sim_bridge) args=("${mode_args[@]}" "${robot_args[@]}" "${sim_args[@]}") ;;
    patrol) module="dqn_decision.patrol_node"; args=(-p "laps:=$patrol_laps") ;;
    *) args=("${mode_args[@]}" "${robot_args[@]}") ;;
  esac
  "$python" -m "$module" --ros-args --params-file "$params" "${ns_args[@]}" "${args[@]}" &
  pid_of[$package]=$!
  started_us[$package]=$(now_us)
}

stopping=0
stop_all() {
  stopping=1
  # Background children of a script may ignore SIGINT, so they are stopped with SIGTERM (rclpy exits 0 on it).
  local package pid code=0 status deadline=$((SECONDS + 5))
  for package in "${packages[@]}"; do kill -TERM "${pid_of[$package]}" 2>/dev/null; done
  for package in "${packages[@]}"; do
    pid="${pid_of[$package]}"
    while kill -0 "$pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do sleep 0.05; done
    kill -KILL "$pid" 2>/dev/null
    wait "$pid"; status=$?
    [ "$status" -eq 0 ] || [ "$status" -eq 143 ] || code=$status
  done
  return "$code"
}
trap 'stop_all; exit $?' INT TERM

for package in "${packages[@]}"; do restarts[$package]=0; start "$package"; done

while true; do
  wait -n -p dead "${pid_of[@]}"
  code=$?
  [ "$stopping" = 1 ] && exit 0
  [ -n "${dead:-}" ] || continue
  for package in "${packages[@]}"; do [ "${pid_of[$package]}" = "$dead" ] && break; done
  if [ "$code" -eq 0 ]; then
    # A clean exit is a stop, not a death: e.g. Ctrl-C reached the nodes but not this script (started in the
    # background by another script, bash ignores SIGINT here).
    echo "run_dog.sh: $package stopped (status 0); stopping the others" >&2
    stop_all
    exit $?
  fi
  ran_us=$(( $(now_us) - ${started_us[$package]} ))
  if [ "${restarts[$package]}" -gt 0 ] && [ "$ran_us" -ge "$healthy_us" ]; then
    # The restart limit is for a node that keeps dying, not for one that dies now and then after long healthy runs.
    restarts[$package]=0
    printf 'run_dog.sh: %s ran %d.%01d s (healthy after %s s): its restart count starts again\n' \
      "$package" $((ran_us / 1000000)) $((ran_us / 100000 % 10)) "$healthy_after" >&2
  fi
  if [ "$code" -eq 2 ] || [ "${restarts[$package]}" -ge "$max_restarts" ]; then
    why="exited with status $code"
    [ "$code" -ne 2 ] && [ "$max_restarts" -gt 0 ] && why="$why after $max_restarts restarts"
    echo "run_dog.sh: $package $why; stopping the others" >&2
    stop_all
    exit "$code"
  fi
  restarts[$package]=$((restarts[$package] + 1))
  echo "run_dog.sh: $package exited with status $code; restarting it in ${respawn_delay} s (restart ${restarts[$package]} of $max_restarts)" >&2
  # A background sleep, so that Ctrl-C is handled at once.
  sleep "$respawn_delay" & wait $!
  [ "$stopping" = 1 ] && exit 0
  start "$package"
  echo "run_dog.sh: $package restarted (pid ${pid_of[$package]})" >&2
done
