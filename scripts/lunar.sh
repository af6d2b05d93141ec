#!/usr/bin/env bash
# `make lunar`: a whole lunation (29.53 Earth days) at the lunar equator on the real nodes
# (profile lunar: the simulator leaps while the robot rests and plays every hop in full), then the
# energy ledger checked and the plots written (scripts/lunar_report.py: out/lunar/lunation.png).
# Usage: scripts/lunar.sh [WALL_CAP_S] [-p node.param:=value ...]   (the cap: 330 s of wall time)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/ros_env.sh"
cap_s="${1:-330}"
shift || true
cd "$ROOT"
out="out/lunar"
rm -f "$out"/world.jsonl "$out"/lunar-*.mcap "$out"/events.jsonl
mkdir -p "$out"
echo "lunar: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
echo "lunar: a lunation on the real nodes (profile lunar), at most $cap_s s of wall time"
# The nodes check and sign with the development keys, as in `make run` (docs/authorisation.md).
python -m hopper_tools.cli keys dev --dir "$HOPPER_AUTH_DIR" | sed 's/^/lunar: /'
start=$(date +%s.%N)
rc=0
python -m hopper_bringup.launcher --profile lunar --duration "$cap_s" "$@" || rc=$?
wall=$(python -c "import time; print(f'{time.time() - $start:.1f}')")
echo "lunar: the launcher exited with $rc after $wall s of wall time"
python scripts/lunar_report.py --dir "$out" --json "$out/summary.json" --min-days "${LUNAR_MIN_DAYS:-29.5}" || rc=$((rc ? rc : $?))
python - "$out/summary.json" "$wall" <<'PY'
import json, sys
path, wall = sys.argv[1], float(sys.argv[2])
s = json.load(open(path))
s["wall_s"] = wall
json.dump(s, open(path, "w"), indent=1)
PY
exit "$rc"
