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
if [ "${1:-}" = "--check" ]; then
  # `make check`: the tier that needs neither ROS processes nor DDS, plus the interface checks.
  shift
  echo "== pytest (core tier)"
  python -m pytest -n "${HOPPER_TEST_WORKERS:-2}" --dist loadgroup tests/core \
    tests/test_interface_constants.py tests/test_operator_cli_args.py tests/test_names.py \
    tests/test_bodies.py tests/test_keys_cli.py tests/test_xdist_sched.py "$@"
  exit
fi
echo "== hadolint";  hadolint docker/*.Dockerfile && echo "Dockerfiles lint clean"
# Two workers (this machine has two cores; most of the system tier waits on real time). Tests that
# share a module's stack carry an xdist_group mark and stay on one worker, in order.
# HOPPER_TEST_WORKERS=0 runs the suite in one process.
# (-m "not lunar": the lunar night on the real nodes is not a gate yet; issue 26's note)
echo "== pytest";    python -m pytest -n "${HOPPER_TEST_WORKERS:-2}" --dist loadgroup -m "not lunar" "$@"
