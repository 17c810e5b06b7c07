#!/usr/bin/env bash
# Ablations of the main run (seed 0, same budget): plain behaviour cloning instead of the belief loss;
# the 5-frame stack as the learner the expert adapts to; the layouts skewed 3:1 (the first study's
# hand-made symmetry breaking) on top of the belief loss. Records go to runs/.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/a2d/store}
run() {
  local name=$1
  shift
  local out=outputs/a2d/$name
  [ -f "$out/rounds.jsonl" ] || .venv/bin/pomdp a2d --env memory-s11 --start default --seed 0 \
    --name "memory-s11-a2d-default-$name" --out "$out" --store "$STORE" --quiet "$@"
  mkdir -p "results/a2d/runs/$name"
  cp "$out/rounds.jsonl" "$out/config.json" "results/a2d/runs/$name/"
}
run plain --belief-weight 0
run framestack --policy framestack
run skewed --key-top-share 0.75
