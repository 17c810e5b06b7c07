#!/usr/bin/env bash
# The learner apart from the loop: behaviour cloning (LSTM, EPOCHS epochs, belief weight 2) on one A2D run's
# final dataset, with the belief targets of ENTRIES (objects, relations) and training seeds SEEDS, then
# `pomdp eval --layouts test` on 500 episodes. The datasets are the seed-0 runs of
# `BELIEF_ENTRIES=relations run_a2d.sh` (their last round's version, from rounds.jsonl). EPOCHS: 20 unless
# set. Records (the training config and the evaluation) go to runs-fixed-data/.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
OUTROOT=${OUTROOT:-outputs/memory-held-out-relations}
KEEP=results/memory-held-out/runs-fixed-data
EPOCHS=${EPOCHS:-20}
for task in ${TASKS:-memory-s13-random memory-s17-random}; do
  store=$OUTROOT/store-$task
  dataset=$(tail -n 1 "$OUTROOT/$task-lstm-s0/rounds.jsonl" | .venv/bin/python -c 'import json, sys; print(json.load(sys.stdin)["dataset"])')
  for entries in ${ENTRIES:-objects relations}; do
    for seed in ${SEEDS:-0 1 2}; do
      run=$task-$entries-s$seed
      if [ "$EPOCHS" != 20 ]; then run=$task-$entries-e$EPOCHS-s$seed; fi
      out=$OUTROOT/fixed-data/$run
      keep=$KEEP/$run
      if [ ! -f "$out/final/config.json" ]; then
        rm -rf "$out"
        .venv/bin/pomdp train --policy lstm --dataset "$dataset" --epochs "$EPOCHS" --belief-weight 2 \
          --policy-arg belief_entries="$entries" --seed "$seed" --eval-every 0 --save-every 0 \
          --out "$out" --store "$store" --quiet > /dev/null
      fi
      mkdir -p "$keep"
      cp "$out/train_config.json" "$keep/"
      .venv/bin/pomdp eval --policy "$out/final" --env "$task" --episodes 500 --layouts test --store "$store" \
        --quiet --json "$keep/eval-test.json" > "$keep/eval-test.txt"
    done
  done
done
