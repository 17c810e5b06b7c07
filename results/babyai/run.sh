#!/usr/bin/env bash
# BabyAI: does a full-state expert's data (dp) or an exploring expert's (bot) teach a partially observing
# learner, with plain BC or the default recipe's belief loss? Per level: EPISODES (1,000) demonstrations
# from each expert (the train layouts, seeds from 0), an LSTM trained on each for EPOCHS (10) with the
# default recipe and as plain BC (--belief-weight 0), every learner and both experts judged on the same
# EVAL_EPISODES (500) test-layout episodes (seeds from 100). The belief learners of every level run
# first, then the plain ones. Writes the runs under OUT (default outputs/babyai), the evaluations,
# manifests and logs under results/babyai/runs/EPISODES/, then table.md. Skips what is recorded there,
# so a stopped run goes on where it stopped, from any clone.
#   results/babyai/run.sh [OUT]
#   LEVELS="babyai-gotolocal babyai-pickuploc" EPISODES=10000 LOSSES=belief results/babyai/run.sh   # a subset, more data
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-outputs/babyai}
EPISODES=${EPISODES:-1000}
EPOCHS=${EPOCHS:-10}
EVAL_EPISODES=${EVAL_EPISODES:-500}
KEEP=results/babyai/runs/$EPISODES
STORE=$OUT/store
LOSSES=${LOSSES:-"belief bc"}
LEVELS=${LEVELS:-"babyai-gotoredball babyai-gotolocal babyai-pickuploc babyai-pickupdist babyai-gotodoor babyai-opendoor babyai-unlocklocal babyai-keycorridor-s3-r1"}
export OMP_NUM_THREADS=1
P=.venv/bin/pomdp
evaluate() {  # agent, level, file: EVAL_EPISODES test-layout episodes from seed 100
  [ -f "$3" ] || $P eval --policy "$1" --env "$2" --layouts test --episodes "$EVAL_EPISODES" --seed 100 \
    --store "$STORE" --quiet --json "$3" > /dev/null
}
for loss in $LOSSES; do
  for level in $LEVELS; do
    mkdir -p "$KEEP/$level"
    for expert in dp bot; do
      evaluate "$expert" "$level" "$KEEP/$level/eval-$expert.json"
      [ -f "$KEEP/$level/eval-$expert-$loss.json" ] && continue  # this learner is recorded already
      name=babyai-$EPISODES-$expert-$level
      $P datasets show "$name@r1" --store "$STORE" > /dev/null 2>&1 || $P collect --env "$level" \
        --expert "$expert" --episodes "$EPISODES" --seed 0 --layouts train --store "$STORE" --quiet --name "$name"
      $P datasets show "$name@r1" --store "$STORE" --json > "$KEEP/$level/dataset-$expert.json"
      run=$OUT/$EPISODES/$level-$expert-$loss
      flags=(--policy lstm)
      [ "$loss" = bc ] && flags+=(--belief-weight 0)
      [ -f "$run/final/train_config.json" ] || $P train "${flags[@]}" --dataset "$name@r1" --epochs "$EPOCHS" \
        --eval-every 0 --seed 0 --out "$run" --store "$STORE" --quiet
      cp "$run/log.jsonl" "$KEEP/$level/log-$expert-$loss.jsonl"
      evaluate "$run/final" "$level" "$KEEP/$level/eval-$expert-$loss.json"
    done
  done
done
.venv/bin/python results/babyai/table.py > results/babyai/table.md
