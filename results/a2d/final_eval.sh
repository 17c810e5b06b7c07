#!/usr/bin/env bash
# BC on the final A2D dataset only, each encoder, then `pomdp eval` on 500 seeded episodes per start.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/a2d/store}
DATASET=${DATASET:-memory-s11-a2d-default@r2}
OUT=${OUT:-outputs/a2d/final}
EPOCHS=${EPOCHS:-40}
SEED=${SEED:-0}
for policy in ${POLICIES:-lstm transformer framestack}; do
  run="$OUT/$policy-s$SEED"
  [ -d "$run/final" ] || .venv/bin/pomdp train --policy "$policy" --dataset "$DATASET" --store "$STORE" \
    --epochs "$EPOCHS" --seed "$SEED" --eval-every 0 --save-every 0 --out "$run" --quiet
  for start in default aisle; do
    .venv/bin/pomdp eval --policy "$run/final" --env memory-s11 --start "$start" --episodes 500 \
      --json "$run/eval-$start.json" > "$run/eval-$start.txt"
  done
done
