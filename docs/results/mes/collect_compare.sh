#!/usr/bin/env bash
# After compare.sh: copies each comparison run's stage-2 config, start.json
# and log into docs/results/mes/compare/<config>-s<seed>/, draws the curves
# (cargo xtask plot), evaluates every final policy on the robust suite (100
# held-out episodes, training ranges) into compare/robust.jsonl, and embeds
# the seed-0 policies' expert activations (cargo xtask tsne).
set -euo pipefail
xtask=${XTASK:-target/release/xtask}
dst=docs/results/mes/compare
mkdir -p "$dst"
: > "$dst/robust.jsonl"
for run in runs/compare/*-s[0-9]; do
  name=$(basename "$run")
  mkdir -p "$dst/$name"
  cp "$run/stage2/config.toml" "$run/stage2/log.csv" "$run/stage2/start.json" "$run/pipeline.json" "$dst/$name/"
  "$xtask" evaluate --checkpoint "$run/stage2" --suite robust --episodes 100 --threads "${THREADS:-2}" >> "$dst/robust.jsonl"
done
"$xtask" plot --runs "$dst" --out "$dst/curves" --title "stage-2 evaluation return (robust locomotion)"
"$xtask" tsne --out "$dst/tsne" \
  --checkpoint runs/compare/mela-nodiv-s0/stage2 --label "MELA" \
  --checkpoint runs/compare/moe-nodiv-s0/stage2 --label "MoE" \
  --checkpoint runs/compare/mela-div-s0/stage2 --label "MELA + diversity" \
  --checkpoint runs/compare/moe-div-s0/stage2 --label "MoE + diversity" > "$dst/tsne.json"
