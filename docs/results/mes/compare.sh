#!/usr/bin/env bash
# The MELA-vs-MoE comparison of issue 15: each of configs/pipeline/compare/*.toml
# (MELA / MoE, with and without the diversity term) for seeds 0-2 from the
# shipped experts, the same stage-2 budget (20 epochs of 1000 steps), two runs
# at a time on one thread each. Runs go to runs/compare/<config>-s<seed>/
# (resumable: rerun the script), then `cargo xtask plot` draws the curves.
set -euo pipefail
xtask=${XTASK:-target/release/xtask}
jobs=${JOBS:-2}
for seed in 0 1 2; do
  for config in configs/pipeline/compare/*.toml; do
    echo "$config $seed"
  done
done | xargs -P "$jobs" -L 1 sh -c \
  "$xtask pipeline --config \$0 --experts assets/experts --profile full --seed \$1 --out runs/compare/\$(basename \$0 .toml)-s\$1 > runs/compare/\$(basename \$0 .toml)-s\$1.out 2>&1"
