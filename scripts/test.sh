#!/usr/bin/env bash
# `make test`: every check the project has, stopping at the first that fails.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/ros_env.sh"
echo "test: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
echo "== ruff";      ruff check . && ruff format --check .
echo "== mypy";      mypy
echo "== hadolint";  hadolint docker/*.Dockerfile && echo "Dockerfiles lint clean"
echo "== pytest";    python -m pytest "$@"
