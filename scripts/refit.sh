#!/usr/bin/env bash
# Regenerate the shipped parameter file with the fit and compare it byte for byte:
#   bash scripts/refit.sh            (about 15 min on 2 free cores; docs/dynamics.md, run 8)
# The command is the one the shipped file's header names: the paper's observations, started from
# fit_start.yaml (the issue-3 reconstruction fitted once, run 3), seed 0. Exit 0 = identical.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PARAMS="$ROOT/src/hopper_core/hopper_core/params"
set +u  # colcon's setup scripts read unset variables
# shellcheck disable=SC1091
source "$ROOT/env.sh"
set -u
OUT="$(mktemp -d)"
cd "$PARAMS"
# The shipped file's header names these (tests/core/test_fit.py holds them equal).
ARGS="--observations observations/paper.yaml --params fit_start.yaml --seed 0 --generations 30 --popsize 8"
# shellcheck disable=SC2086
# Exit 1 means a soft target is not met (the paper's slide at mu_s 1.1 is not: docs/dynamics.md);
# the file is written all the same and is what is compared. Only a missing file is an error.
hopper-model fit $ARGS --out "$OUT/hopper.yaml" --residuals "$OUT/residuals.md" || true
test -s "$OUT/hopper.yaml"
if cmp "$OUT/hopper.yaml" "$PARAMS/hopper.yaml"; then
  echo "refit: the fit regenerates the shipped hopper.yaml exactly ($OUT)"
else
  diff "$PARAMS/hopper.yaml" "$OUT/hopper.yaml" | head -40
  echo "refit: the fit's output differs from the shipped hopper.yaml ($OUT)" >&2
  exit 1
fi
