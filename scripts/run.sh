#!/usr/bin/env bash
# `make run`: the stack on the simulator for N seconds of simulated time, then a clean stop.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/ros_env.sh"
seconds="${1:-10}"
case "$seconds" in *.*) ;; *) seconds="$seconds.0" ;; esac  # a DOUBLE parameter refuses "10"
echo "run: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
exec python -m hopper_bringup.launcher --profile sim -p "sim_node.duration_s:=$seconds"
