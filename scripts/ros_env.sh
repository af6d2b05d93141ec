# Sourced by the project's scripts: the workspace plus loopback-only DDS and a domain of our own.
# shellcheck shell=bash
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# colcon's setup scripts read unset variables: source them without nounset.
case $- in *u*) _hopper_nounset=1; set +u ;; *) _hopper_nounset=0 ;; esac
# shellcheck disable=SC1091
source "$ROOT/env.sh"
[ "$_hopper_nounset" = 1 ] && set -u
unset _hopper_nounset
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_STATIC_PEERS
# A domain per run, so concurrent runs (and other checkouts) never hear each other.
if [ -z "${HOPPER_DOMAIN_ID:-}" ]; then
  export ROS_DOMAIN_ID=$(( ($$ % 100) + 1 ))
fi
