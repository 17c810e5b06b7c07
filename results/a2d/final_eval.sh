#!/usr/bin/env bash
# BC on a final A2D dataset only, each encoder (pomdp train's defaults: the belief loss on), then
# `pomdp eval` on 500 seeded episodes per start. By default the final version of the main run, seed 0.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/a2d/store}
RUN=${RUN:-outputs/a2d/main-s0}
DATASET=${DATASET:-$(tail -n 1 "$RUN/rounds.jsonl" | .venv/bin/python -c 'import json, sys; print(json.load(sys.stdin)["dataset"])')}
OUT=${OUT:-outputs/a2d/final}
EPOCHS=${EPOCHS:-20}
SEED=${SEED:-0}
for policy in ${POLICIES:-lstm transformer framestack single}; do
  run="$OUT/$policy-s$SEED"
  [ -d "$run/final" ] || .venv/bin/pomdp train --policy "$policy" --dataset "$DATASET" --store "$STORE" \
    --epochs "$EPOCHS" --seed "$SEED" --eval-every 0 --save-every 0 --out "$run" --quiet ${TRAIN_ARGS:-}
  keep="results/a2d/runs/$(basename "$OUT")/$policy-s$SEED"
  mkdir -p "$keep"
  cp "$run/final/train_config.json" "$run/log.jsonl" "$keep/"
  for start in default aisle; do
    .venv/bin/pomdp eval --policy "$run/final" --env memory-s11 --start "$start" --episodes 500 \
      --json "$keep/eval-$start.json" > "$keep/eval-$start.txt"
  done
done
