#!/usr/bin/env bash
# The A2D loop's variants: seed 1; balanced layouts (no symmetry breaking); the study's fixed chooser;
# the 5-frame stack as the learner the expert adapts to. Same budget as the main run.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/a2d/store}
common=(--env memory-s11 --start default --store "$STORE" --episodes 2000 --epochs 40
        --eval-episodes 200 --update-episodes 500 --quiet)
run() { local out=$1; shift; [ -f "$out/rounds.jsonl" ] || .venv/bin/pomdp a2d "${common[@]}" --out "$out" "$@"; }
run outputs/a2d/lstm-seed1 --name memory-s11-a2d-default-seed1 --seed 1 --rounds 3
run outputs/a2d/balanced --name memory-s11-a2d-default-balanced --key-top-share 0.5 --rounds 2
run outputs/a2d/fixed --name memory-s11-a2d-default-fixed --chooser fixed --look-steps 8 --rounds 3
run outputs/a2d/framestack --name memory-s11-a2d-default-framestack --policy framestack --rounds 3
# The frame stack again, starting from the LSTM run's learned reward and exploring around it.
run outputs/a2d/framestack-warm --name memory-s11-a2d-default-framestack-warm --policy framestack --rounds 3 \
  --initial-reward results/a2d/reward-r2.json --temperatures 0.3,0.0 --update-temperature 0.3
