#!/usr/bin/env bash
# `make run`: the main job on the simulator: the stack plus a mission of hops, until the mission
# is done (or RUN_TIMEOUT wall seconds pass), then a clean stop. FACE=sim (default: the topic
# face, faster than real time) or FACE=sim-wire (the real drivers over pseudo-terminals).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The checkout's own domain first (a shell that sourced env.sh earlier is on it), else a free one.
export HOPPER_PREFER_CHECKOUT=1
# shellcheck disable=SC1091
source "$ROOT/scripts/ros_env.sh"
unset HOPPER_PREFER_CHECKOUT
timeout_s="${1:-300}"
face="${2:-sim}"
hops="${3:-}"   # empty: the profile's mission; 0: operator mode (no mission, up until Ctrl-C)
case "$face" in sim|sim-wire|sim-wire-firmware) ;; *) echo "run: FACE must be sim, sim-wire or sim-wire-firmware, got $face" >&2; exit 2;; esac
echo "run: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
# Say where the stack is, for every shell of the checkout: env.sh reads the domain back while this
# run (and whatever it execs) holds the lock. A second stack of the same checkout cannot take the
# lock: it runs on its own domain, and its line names that domain.
stack_dir="${HOPPER_STACK_DIR:-$ROOT/.hopper-stack}"
mkdir -p "$stack_dir"
exec {stack_fd}>>"$stack_dir/lock"
if flock -n "$stack_fd"; then
  printf '%s\n' "$ROS_DOMAIN_ID" > "$stack_dir/domain.tmp"
  mv -f "$stack_dir/domain.tmp" "$stack_dir/domain"
  second="source $ROOT/env.sh && hopper status"
else
  exec {stack_fd}>&-
  second="export HOPPER_DOMAIN_ID=$ROS_DOMAIN_ID && source $ROOT/env.sh && hopper status"
  echo "run: another stack of this checkout is up (on domain $(cat "$stack_dir/domain" 2>/dev/null || echo '?')); this one is on $ROS_DOMAIN_ID"
fi
echo "run: in a second shell: $second"
# Development keys (docs/authorisation.md): the nodes check and sign with them and the hopper
# command of a second shell signs with its operator key (env.sh names the directory).
python -m hopper_tools.cli keys dev --dir "$HOPPER_AUTH_DIR" | sed 's/^/run: /'
cd "$ROOT"
echo "run: face $face"
if [ "$hops" = "0" ]; then
  echo "run: operator mode: no mission; the stack stays up until Ctrl-C"
  exec python -m hopper_bringup.launcher --profile "$face" --no-mission
fi
extra=()
if [ -n "$hops" ]; then
  case "$hops" in *[!0-9]*) echo "run: HOPS must be a number, got $hops" >&2; exit 2;; esac
  list="$(python -c "print([0.0] * $hops)")"
  extra=(-p "mission.headings:=$list" -p "mission.charge_levels:=$(python -c "print([1.0] * $hops)")")
fi
rc=0
python -m hopper_bringup.launcher --profile "$face" --duration "$timeout_s" "${extra[@]}" || rc=$?
bag="$(ls -t out/run-*.mcap 2>/dev/null | head -1 || true)"
if [ "$rc" -eq 0 ] && [ -n "$bag" ]; then
  python -m hopper_tools.cli bag plot "$bag" | sed 's/^/run: /' || echo "run: plots failed (the bag is $bag)"
fi
exit "$rc"
