#!/usr/bin/env bash
# `make run`: the main job on the simulator: the stack plus a mission of hops (profile "sim"),
# until the mission is done (or RUN_TIMEOUT wall seconds pass), then a clean stop.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/ros_env.sh"
timeout_s="${1:-300}"
echo "run: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
cd "$ROOT"
exec python -m hopper_bringup.launcher --profile sim --duration "$timeout_s"
