#!/usr/bin/env bash
# The main A2D run behind README.md: LSTM learner, collected from the env's own start, seed 0.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
.venv/bin/pomdp a2d --env memory-s11 --start default --out outputs/a2d/lstm --store outputs/a2d/store \
  --rounds 3 --episodes 2000 --epochs 40 --policy lstm --temperatures 1.0,0.0 \
  --eval-episodes 200 --update-episodes 500 --quiet
