#!/usr/bin/env bash
# A learner trained on S13Random (train layouts, run_a2d.sh) evaluated on S17Random: 500 episodes of its
# test layouts, from the env's own start. No target: every S17Random layout is new to it (a longer hallway
# for 5 of its 11 lengths, a 17x17 grid).
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/memory-held-out/store-memory-s13-random}
for run in ${RUNS:-memory-s13-random-lstm-s0}; do
  last=$(tail -n 1 "outputs/memory-held-out/$run/rounds.jsonl" | .venv/bin/python -c 'import json, sys; print(json.load(sys.stdin)["policy"])')
  keep=results/memory-held-out/runs/transfer-$run-to-memory-s17-random
  mkdir -p "$keep"
  .venv/bin/pomdp eval --policy "$last" --env memory-s17-random --episodes 500 --layouts test --store "$STORE" \
    --quiet --json "$keep/eval.json" > "$keep/eval.txt"
done
