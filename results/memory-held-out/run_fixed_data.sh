#!/usr/bin/env bash
# The learner apart from the loop: behaviour cloning (POLICY, lstm unless set; EPOCHS epochs, belief weight
# 2) on one A2D run's final dataset, with the belief targets of ENTRIES (objects, relations, types) and
# training seeds SEEDS, then `pomdp eval --layouts test` on 500 episodes. The datasets are the seed-0 runs of
# `BELIEF_ENTRIES=relations run_a2d.sh` (their last round's version, from rounds.jsonl). EPOCHS: 20 unless
# set. HEAD_INPUT: the learner's head_input (features unless set); SEEN_ONLY=1: its belief_seen_only=true;
# UNSEEN_CLASS=1: its belief_unseen_class=true as well.
# OUTROOT and DATA_SEEDS pick other runs' datasets: the seed-S run's for training seed S (DATA_SEEDS=same)
# instead of seed 0's. Records (the training config and the evaluation) go to runs-fixed-data/.
#   OUTROOT=outputs/memory-held-out-relations-e40-guess DATA_SEEDS=same EPOCHS=40 ENTRIES=relations \
#     HEAD_INPUT=belief run_fixed_data.sh
#   OUTROOT=outputs/memory-held-out-relations-e40-guess DATA_SEEDS=same EPOCHS=40 ENTRIES=types \
#     HEAD_INPUT=belief SEEN_ONLY=1 [POLICY=transformer] run_fixed_data.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
OUTROOT=${OUTROOT:-outputs/memory-held-out-relations}
KEEP=results/memory-held-out/runs-fixed-data
EPOCHS=${EPOCHS:-20}
HEAD_INPUT=${HEAD_INPUT:-features}
POLICY=${POLICY:-lstm}
SEEN_ONLY=${SEEN_ONLY:-0}
UNSEEN_CLASS=${UNSEEN_CLASS:-0}
DATA_SEEDS=${DATA_SEEDS:-0}
for task in ${TASKS:-memory-s13-random memory-s17-random}; do
  store=$OUTROOT/store-$task
  for entries in ${ENTRIES:-objects relations}; do
    for seed in ${SEEDS:-0 1 2}; do
      data_seed=$([ "$DATA_SEEDS" = same ] && echo "$seed" || echo "$DATA_SEEDS")
      dataset=$(tail -n 1 "$OUTROOT/$task-lstm-s$data_seed/rounds.jsonl" | .venv/bin/python -c 'import json, sys; print(json.load(sys.stdin)["dataset"])')
      run=$task-$entries
      if [ "$POLICY" != lstm ]; then run=$task-$POLICY-$entries; fi
      if [ "$EPOCHS" != 20 ]; then run=$run-e$EPOCHS; fi
      if [ "$HEAD_INPUT" != features ]; then run=$run-head-$HEAD_INPUT; fi
      if [ "$OUTROOT" != outputs/memory-held-out-relations ]; then run=$run-${OUTROOT#outputs/memory-held-out-}-d$data_seed; fi
      if [ "$SEEN_ONLY" != 0 ]; then run=$run-seen; fi
      if [ "$UNSEEN_CLASS" != 0 ]; then run=$run-unseen-class; fi
      run=$run-s$seed
      out=$OUTROOT/fixed-data/$run
      keep=$KEEP/$run
      head=()
      # The transformer attends to the whole episode: its max_len must cover the env's max_steps (5 * 17^2).
      if [ "$POLICY" = transformer ]; then head=(--policy-arg max_len=1536); fi
      if [ "$HEAD_INPUT" != features ]; then head+=(--policy-arg head_input="$HEAD_INPUT"); fi
      if [ "$SEEN_ONLY" != 0 ]; then head+=(--policy-arg belief_seen_only=true); fi
      if [ "$UNSEEN_CLASS" != 0 ]; then head+=(--policy-arg belief_unseen_class=true); fi
      if [ ! -f "$out/final/config.json" ]; then
        rm -rf "$out"
        .venv/bin/pomdp train --policy "$POLICY" --dataset "$dataset" --epochs "$EPOCHS" --belief-weight 2 \
          --policy-arg belief_entries="$entries" "${head[@]}" --seed "$seed" --eval-every 0 --save-every 0 \
          --out "$out" --store "$store" --quiet > /dev/null
      fi
      mkdir -p "$keep"
      cp "$out/train_config.json" "$keep/"
      .venv/bin/pomdp eval --policy "$out/final" --env "$task" --episodes 500 --layouts test --store "$store" \
        --quiet --json "$keep/eval-test.json" > "$keep/eval-test.txt"
    done
  done
done
