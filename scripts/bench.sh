#!/usr/bin/env bash
# `make bench`: run every benchmarks/bench_*.py in turn; each prints its own figures and ratios.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/ros_env.sh"
shopt -s nullglob
for bench in benchmarks/bench_*.py; do
  echo "== $bench"
  python "$bench"
done
