#!/usr/bin/env bash
# Extra runs behind README.md (after run_all.sh): memory-s7 at the full 200k steps (seed 0, BC and scratch),
# and the shared-critic ablation of the BC fine-tune (memory-s7, 100k steps, seed 0).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${OUT:-outputs/ppo-finetune}
.venv/bin/pomdp ppo --init "$OUT/bc/memory-s7" --env memory-s7 --start midpoint --steps 200000 --seeds 1 \
  --out "$OUT/extra/memory-s7-bc200k" --quiet
.venv/bin/pomdp ppo --init none --env memory-s7 --start midpoint --steps 200000 --seeds 1 \
  --out "$OUT/extra/memory-s7-scratch200k" --quiet
.venv/bin/pomdp ppo --init "$OUT/bc/memory-s7" --env memory-s7 --start midpoint --steps 100000 --seeds 1 \
  --critic shared --out "$OUT/extra/memory-s7-bcshared" --quiet
