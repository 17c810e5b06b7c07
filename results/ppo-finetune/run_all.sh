#!/usr/bin/env bash
# The runs behind README.md: BC checkpoints (left_room DP data), then PPO from BC vs from scratch,
# memory-s7 and memory-s11 from midpoint, 3 seeds each. STEPS=200000 is the full size; the table used 100000.
set -euo pipefail
cd "$(dirname "$0")/../.."
STEPS=${STEPS:-100000}
STORE=${STORE:-/tmp/ppo-store}
OUT=${OUT:-outputs/ppo-finetune}
for s in 7 11; do
  [ -d "$STORE/memory-s$s-dp-left_room" ] || \
    .venv/bin/collect --env memory-s$s --start left_room --episodes 500 --seed 0 --store "$STORE" --quiet
  [ -d "$OUT/bc/memory-s$s" ] || \
    .venv/bin/python results/ppo-finetune/train_bc.py memory-s$s-dp-left_room@r1 "$OUT/bc/memory-s$s" \
      --store "$STORE" --epochs 30
done
for s in 7 11; do
  .venv/bin/pomdp ppo --init "$OUT/bc/memory-s$s" --env memory-s$s --start midpoint --steps "$STEPS" --seeds 3 \
    --out "$OUT/memory-s$s-bc" --quiet
  .venv/bin/pomdp ppo --init none --env memory-s$s --start midpoint --steps "$STEPS" --seeds 3 \
    --out "$OUT/memory-s$s-scratch" --quiet
done
.venv/bin/python methods/ppo/plots.py "$OUT" results/ppo-finetune
