#!/usr/bin/env bash
# The robustness suite (cargo xtask evaluate --suite robust) for each policy
# directory given, under every condition; one JSON line per run appended to
# OUT (default docs/results/mes/robust.jsonl). Held-out seed 0, 100 episodes.
# Usage: docs/results/mes/robust_table.sh OUT DIR...
set -euo pipefail
out=$1; shift
xtask=${XTASK:-target/release/xtask}
threads=${THREADS:-1}
for dir in "$@"; do
  for cond in "--ranges training" "--ranges test" "--pushes" "--fault noise" "--fault zero" "--fault uniform" \
              "--scene planks" "--scene slippery"; do
    # shellcheck disable=SC2086
    "$xtask" evaluate --checkpoint "$dir" --suite robust --episodes 100 --threads "$threads" $cond >> "$out"
  done
done
