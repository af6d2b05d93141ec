#!/usr/bin/env bash
# Entry point of the robot image: ROS, the workspace, then the command (default: the robot profile).
set -e
# shellcheck disable=SC1091
source /opt/ros/kilted/setup.bash
# shellcheck disable=SC1091
source /opt/hopper/install/setup.bash
exec "$@"
