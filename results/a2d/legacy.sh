#!/usr/bin/env bash
# The first A2D study's two headline runs, at HEAD: plain behaviour cloning (--belief-weight 0), PyTorch's
# forget-gate init (the LSTM's default then), 2,000 episodes and 40 epochs a round; once with the layouts
# skewed 3:1 (then the default) and once balanced. Then BC of an LSTM (40 epochs) on the skewed run's final
# version, `pomdp eval` on 500 episodes per start. Records go to runs/legacy-*.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/a2d/store}
plain=(--belief-weight 0 --episodes 2000 --epochs 40 --eval-episodes 200 --update-episodes 500
  --policy-arg lstm_forget_bias=null)
run() {
  local name=$1
  shift
  local out=outputs/a2d/legacy-$name
  [ -f "$out/rounds.jsonl" ] || .venv/bin/pomdp a2d --env memory-s11 --start default --store "$STORE" \
    --name "memory-s11-a2d-default-legacy-$name" --out "$out" --quiet "${plain[@]}" "$@"
  mkdir -p "results/a2d/runs/legacy-$name"
  cp "$out/rounds.jsonl" "$out/config.json" "results/a2d/runs/legacy-$name/"
}
run skewed --key-top-share 0.75 --rounds 3
run balanced --rounds 2
RUN=outputs/a2d/legacy-skewed OUT=outputs/a2d/legacy-final POLICIES=lstm EPOCHS=40 \
  TRAIN_ARGS="--belief-weight 0 --policy-arg lstm_forget_bias=null" results/a2d/final_eval.sh
